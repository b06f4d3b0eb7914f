"""A small ray-cast room for the gravity and structure tests, in plain numpy.

World frame: z up, metres; the floor is ``z = 0``, the ceiling ``z = height``. The room is
a box ``|x| <= half_x``, ``|y| <= half_y``, optionally turned about z by ``room_yaw_deg``,
with an optional box of furniture standing on the floor. Every pixel sees exactly one
surface, so the ground truth is exact:

classes: 1 floor, 2 ceiling, 3 wall, 4 other (the furniture box)   (as in pcseg.synth)
walls:   0 = +x wall (normal -x), 1 = -x wall (normal +x), 2 = +y wall (normal -y),
         3 = -y wall (normal +y); -1 elsewhere
"""

from dataclasses import dataclass

import numpy as np

from pcseg.io.frames import Frame, Intrinsics

FLOOR, CEILING, WALL, OTHER = 1, 2, 3, 4


@dataclass
class Room:
    frame: Frame
    classes: np.ndarray        # (H, W) uint8
    walls: np.ndarray          # (H, W) int8, wall index or -1
    up_camera: np.ndarray      # (3,) gravity up in camera coordinates
    wall_normals_camera: np.ndarray  # (4, 3) into-room wall normals, camera coordinates
    camera_height_m: float


def camera_rotation(yaw_deg, pitch_down_deg, roll_deg):
    """Camera-to-world rotation (camera x right, y down, z forward; world z up)."""
    yaw, pitch, roll = np.radians([yaw_deg, pitch_down_deg, roll_deg])
    cy, sy = np.cos(yaw), np.sin(yaw)
    level = np.array([[sy, 0.0, cy], [-cy, 0.0, sy], [0.0, -1.0, 0.0]])  # columns r, d, f
    cp, sp = np.cos(pitch), np.sin(pitch)
    pitch_m = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])
    cr, sr = np.cos(roll), np.sin(roll)
    roll_m = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return level @ pitch_m @ roll_m


def make_room(width=320, height=240, half_x=2.0, half_y=2.5, room_height=2.6,
              camera_xy=(0.0, -1.2), camera_z=1.4, yaw_deg=90.0, pitch_down_deg=20.0,
              roll_deg=0.0, room_yaw_deg=0.0, box=((0.3, 1.0), (0.6, 0.5), 0.8),
              ceiling=True, floor=True, depth_noise=0.0, uniform_color=False, seed=0):
    """Render the room.

    ``yaw_deg`` is the heading of the optical axis from world x towards world y (90 looks
    along +y); ``box`` is ``((cx, cy), (half_x, half_y), height)`` in room coordinates or
    None. ``ceiling=False`` / ``floor=False`` move that plane out of sight (far away), so
    frames without a floor or a ceiling can be made. ``depth_noise`` is the relative
    standard deviation of multiplicative depth noise. ``uniform_color`` paints every
    surface the same grey, so that only geometry tells them apart.
    """
    rng = np.random.default_rng(seed)
    fx = fy = 525.0 * width / 640
    intr = Intrinsics(width, height, fx, fy, (width - 1) / 2, (height - 1) / 2)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays_cam = np.stack([(u - intr.cx) / fx, (v - intr.cy) / fy, np.ones_like(u)], -1)
    ry = np.radians(room_yaw_deg)
    room_rot = np.array([[np.cos(ry), -np.sin(ry), 0], [np.sin(ry), np.cos(ry), 0], [0, 0, 1]])
    r_cw = camera_rotation(yaw_deg, pitch_down_deg, roll_deg)
    # Work in room coordinates: camera-to-room rotation and camera centre.
    r_cr = room_rot.T @ r_cw
    c = np.array([*camera_xy, camera_z], dtype=np.float64)
    d = rays_cam @ r_cr.T
    depth = np.full(u.shape, np.inf)
    classes = np.zeros(u.shape, np.uint8)
    walls = np.full(u.shape, -1, np.int8)
    far = 1e3
    planes = [  # (normal into the room, offset: n.x + off = 0, class, wall index)
        (np.array([0, 0, 1.0]), 0.0 if floor else far, FLOOR, -1),
        (np.array([0, 0, -1.0]), room_height if ceiling else far, CEILING, -1),
        (np.array([-1.0, 0, 0]), half_x, WALL, 0),
        (np.array([1.0, 0, 0]), half_x, WALL, 1),
        (np.array([0, -1.0, 0]), half_y, WALL, 2),
        (np.array([0, 1.0, 0]), half_y, WALL, 3),
    ]
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, off, cls, wall in planes:
            dn = d @ n
            t = -(c @ n + off) / dn
            hit = (dn < 0) & (t > 0) & (t < depth)
            depth[hit], classes[hit], walls[hit] = t[hit], cls, wall
        if box is not None:
            (bx, by), (hx, hy), hz = box
            lo = np.array([bx - hx, by - hy, 0.0])
            hi = np.array([bx + hx, by + hy, hz])
            t1, t2 = (lo - c) / d, (hi - c) / d
            tnear = np.minimum(t1, t2).max(axis=-1)
            tfar = np.maximum(t1, t2).min(axis=-1)
            hit = (tnear <= tfar) & (tnear > 0) & (tnear < depth)
            depth[hit], classes[hit], walls[hit] = tnear[hit], OTHER, -1
    depth_m = depth.astype(np.float32)  # ray parameter t with z_cam = 1 is the z depth
    if depth_noise:
        depth_m *= (1 + depth_noise * rng.standard_normal(depth_m.shape)).astype(np.float32)
    base = {FLOOR: (150, 110, 70), CEILING: (235, 235, 230), OTHER: (40, 60, 160)}
    wall_rgb = [(200, 190, 160), (190, 200, 170), (210, 200, 180), (180, 190, 200)]
    color = np.zeros((height, width, 3), np.float64)
    for cls, rgb in base.items():
        color[classes == cls] = rgb
    for i, rgb in enumerate(wall_rgb):
        color[walls == i] = rgb
    if uniform_color:
        color[:] = 180
    color += rng.normal(0, 4.0, color.shape)
    color = np.clip(color, 0, 255).astype(np.uint8)
    up_cam = r_cw.T @ np.array([0, 0, 1.0])
    wall_normals = np.array([p[0] for p in planes[2:]]) @ room_rot.T @ r_cw  # room->world->cam
    return Room(Frame(color, depth_m, intr, name="room"), classes, walls, up_cam,
                wall_normals, camera_z)
