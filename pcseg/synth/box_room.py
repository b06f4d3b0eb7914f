"""A small analytic box room seen by one camera (:func:`box_room`), for exact tests.

Where :func:`pcseg.synth.make_room` builds a random furnished mesh and ray-casts it in
float32 with Open3D, :func:`box_room` intersects each pixel's ray with six planes and one
optional furniture box in float64 numpy. Every parameter of the view is a plain number
(camera yaw, pitch and roll, room size and turn, the furniture box), the floor or the
ceiling can be moved out of sight, and every pixel sees exactly one surface, so the
ground truth is exact and each wall has a fixed index. The gravity and structure tests
use it.

World frame: z up, metres (as in :mod:`pcseg.synth.room`); the floor is ``z = 0``, the
ceiling ``z = room_height``. The room is the box ``|x| <= half_x``, ``|y| <= half_y`` in
room coordinates, turned about z by ``room_yaw_deg`` in the world. Cameras follow
:func:`pcseg.synth.camera_pose` (OpenCV camera axes, pixel centres at integer
coordinates).

classes
    :data:`pcseg.synth.FLOOR`, :data:`~pcseg.synth.CEILING`, :data:`~pcseg.synth.WALL`,
    :data:`~pcseg.synth.OTHER` (the furniture box), as in :data:`pcseg.synth.CLASS_NAMES`.
walls
    0 = +x wall (normal -x), 1 = -x wall (normal +x), 2 = +y wall (normal -y),
    3 = -y wall (normal +y) in room coordinates; -1 elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcseg.io import Frame, Intrinsics
from pcseg.synth.camera import camera_pose
from pcseg.synth.classes import CEILING, FLOOR, OTHER, WALL


@dataclass
class BoxRoom:
    """One rendered view of a box room and its exact ground truth.

    Attributes
    ----------
    frame : pcseg.io.Frame
        ``color`` (H, W, 3) uint8 RGB, ``depth_m`` (H, W) float32 z depth, named
        ``"room"``, without a pose.
    classes : (H, W) uint8
        Class id per pixel (:data:`pcseg.synth.CLASS_NAMES`).
    walls : (H, W) int8
        Wall index per pixel (see the module docstring), -1 where no wall is seen.
    up_camera : (3,) float64
        Gravity-up unit vector in camera coordinates.
    wall_normals_camera : (4, 3) float64
        Into-room unit normals of walls 0..3 in camera coordinates.
    camera_height_m : float
        Height of the camera above the floor plane.
    """

    frame: Frame
    classes: np.ndarray
    walls: np.ndarray
    up_camera: np.ndarray
    wall_normals_camera: np.ndarray
    camera_height_m: float


def box_room(width: int = 320, height: int = 240, half_x: float = 2.0, half_y: float = 2.5,
             room_height: float = 2.6, camera_xy: tuple[float, float] = (0.0, -1.2),
             camera_z: float = 1.4, yaw_deg: float = 90.0, pitch_down_deg: float = 20.0,
             roll_deg: float = 0.0, room_yaw_deg: float = 0.0,
             box: tuple[tuple[float, float], tuple[float, float], float] | None = (
                 (0.3, 1.0), (0.6, 0.5), 0.8),
             ceiling: bool = True, floor: bool = True, depth_noise: float = 0.0,
             uniform_color: bool = False, seed: int = 0) -> BoxRoom:
    """Render one view of a box room.

    Parameters
    ----------
    width, height : int
        Image size; the Kinect focal length (525 px at 640 wide) is scaled to ``width``
        for both axes, with the principal point at the image centre.
    half_x, half_y : float
        Half extents of the room in metres, in room coordinates.
    room_height : float
        Floor-to-ceiling height in metres.
    camera_xy : (2,) float
        Camera position in room coordinates.
    camera_z : float
        Camera height above the floor.
    yaw_deg : float
        Heading of the optical axis from world x towards world y (90 looks along +y).
    pitch_down_deg : float
        Tilt of the optical axis below the horizontal.
    roll_deg : float
        Rotation about the optical axis (see :func:`pcseg.synth.camera_pose`).
    room_yaw_deg : float
        Turn of the room about world z.
    box : ((cx, cy), (half_x, half_y), height) or None
        A furniture box standing on the floor, in room coordinates; None for none.
    ceiling, floor : bool
        False moves that plane out of sight (1 km away), for frames without a floor or
        without a ceiling.
    depth_noise : float
        Relative standard deviation of multiplicative depth noise; 0 for exact depth.
    uniform_color : bool
        Paint every surface the same grey, so that only geometry tells them apart.
    seed : int
        Seeds the depth and colour noise (:func:`numpy.random.default_rng`).

    Returns
    -------
    BoxRoom
    """
    rng = np.random.default_rng(seed)
    fx = fy = 525.0 * width / 640
    intr = Intrinsics(width, height, fx, fy, (width - 1) / 2, (height - 1) / 2)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays_cam = np.stack([(u - intr.cx) / fx, (v - intr.cy) / fy, np.ones_like(u)], -1)
    ry = np.radians(room_yaw_deg)
    room_rot = np.array([[np.cos(ry), -np.sin(ry), 0], [np.sin(ry), np.cos(ry), 0], [0, 0, 1]])
    yaw, pitch, roll = np.radians([yaw_deg, pitch_down_deg, roll_deg])
    r_cw = camera_pose((0.0, 0.0, 0.0), yaw, pitch, roll)[:3, :3].copy()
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
    return BoxRoom(Frame(color, depth_m, intr, name="room"), classes, walls, up_cam,
                   wall_normals, camera_z)
