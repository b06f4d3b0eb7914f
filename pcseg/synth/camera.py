"""Cameras of the synthetic data: intrinsics, poses and handheld trajectories.

Conventions
-----------
Camera frame
    OpenCV: x right, y down, z forward (optical axis), metres.
Pose
    ``pose`` is the (4, 4) camera-to-world transform: ``p_world = pose @ p_camera``; the
    world frame is z up (:mod:`pcseg.synth.room`).
Pixels
    Pixel ``(u, v)`` (column, row) has its centre at integer coordinates, so its ray is
    ``K^-1 (u, v, 1)``; this matches :meth:`pcseg.io.Intrinsics.scaled`.
"""

from __future__ import annotations

import math

import numpy as np

from pcseg.errors import InputError
from pcseg.io import Intrinsics
from pcseg.synth.checks import check_count, check_room
from pcseg.synth.room import Room
from pcseg.synth.seeds import generator


def kinect_intrinsics(width: int = 640, height: int = 480) -> Intrinsics:
    """Kinect v1 / PrimeSense default intrinsics (fx = fy = 525 at 640x480), scaled.

    Parameters
    ----------
    width, height : int
        Image size in pixels.

    Returns
    -------
    pcseg.io.Intrinsics
    """
    base = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    if (width, height) == (640, 480):
        return base
    if int(width) <= 0 or int(height) <= 0:
        raise InputError(f"image size is {width}x{height}; expected positive")
    return base.scaled(int(width), int(height))


def camera_pose(position_m: tuple[float, float, float] | np.ndarray, yaw_rad: float,
                pitch_down_rad: float = 0.0, roll_rad: float = 0.0) -> np.ndarray:
    """Camera-to-world pose of a camera at ``position_m`` (world, z up).

    Parameters
    ----------
    position_m : (3,) float
        Optical centre in world coordinates.
    yaw_rad : float
        Heading of the optical axis about world z, from world x towards world y.
    pitch_down_rad : float
        Tilt of the optical axis below the horizontal (positive looks down).
    roll_rad : float
        Rotation about the optical axis (positive turns the image clockwise as seen).

    Returns
    -------
    pose : (4, 4) float64
        Camera (x right, y down, z forward) to world.
    """
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    level = np.array([[sy, 0.0, cy], [-cy, 0.0, sy], [0.0, -1.0, 0.0]])  # columns r, d, f
    cp, sp = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    roll = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3] = level @ pitch @ roll
    pose[:3, 3] = np.asarray(position_m, dtype=np.float64)
    return pose


def look_at(eye_m: tuple[float, float, float] | np.ndarray,
            target_m: tuple[float, float, float] | np.ndarray,
            up: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose of a camera at ``eye_m`` looking at ``target_m``.

    Parameters
    ----------
    eye_m, target_m : (3,) float
        World coordinates.
    up : (3,) float
        World up; the image's y axis points away from it.

    Returns
    -------
    pose : (4, 4) float64
    """
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye_m, target_m, up))
    f = target - eye
    if np.linalg.norm(f) < 1e-9:
        raise InputError("look_at: eye and target coincide; expected distinct points")
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:
        raise InputError("look_at: viewing direction is parallel to up; expected a tilt "
                         "of less than 90 degrees")
    r /= np.linalg.norm(r)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([r, np.cross(f, r), f], axis=1)
    pose[:3, 3] = eye
    return pose


def make_trajectory(room: Room, n_frames: int, seed: int | np.random.Generator,
                    fps: float = 30.0, speed_m_s: float | None = None,
                    yaw_rate_rad_s: float | None = None,
                    pitch_down_deg: float | tuple[float, float] = (8.0, 30.0)) -> np.ndarray:
    """Smooth handheld-like camera poses inside the room's free disk.

    The camera wanders on a Lissajous curve at 1.2..1.6 m height, pitched 8..30 degrees
    down (+-5), panning steadily about the vertical, with a little band-limited hand shake
    (1-3 Hz) in position and angles. It starts looking towards a far corner of the room.

    Parameters
    ----------
    room : Room
    n_frames : int
    seed : int or numpy.random.Generator
    fps : float
        Frame rate the motion is sampled at.
    speed_m_s : float, optional
        Typical translation speed; default uniform in [0.1, 0.3].
    yaw_rate_rad_s : float, optional
        Panning rate (sign = direction); default 0.15..0.4 rad/s either way.
    pitch_down_deg : float or (2,) float
        Mean downward tilt, or the range it is drawn from (negative looks up, which
        brings the ceiling into view).

    Returns
    -------
    poses : (n_frames, 4, 4) float64
        Camera-to-world.
    """
    check_room(room)
    n_frames = check_count(n_frames, "n_frames")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise InputError(f"fps is {fps!r}; expected a positive number of frames per second")
    rng = generator(seed, 1)
    r_max = max(room.free_radius_m - 0.25, 0.05)
    amp = r_max / math.sqrt(2)
    speed = rng.uniform(0.1, 0.3) if speed_m_s is None else float(speed_m_s)
    w1 = speed / amp
    w2 = w1 * rng.uniform(0.6, 1.4)
    ph = rng.uniform(0, 2 * math.pi, 2)
    h0 = rng.uniform(1.25, 1.55)
    lo_hi = np.broadcast_to(np.asarray(pitch_down_deg, dtype=np.float64), (2,))
    if not np.all(np.isfinite(lo_hi)) or lo_hi[0] > lo_hi[1] or np.abs(lo_hi).max() > 80:
        raise InputError(f"pitch_down_deg is {pitch_down_deg!r}; expected a tilt or a "
                         "(low, high) range within -80..80 degrees")
    pitch0 = math.radians(rng.uniform(lo_hi[0], lo_hi[1]))
    if yaw_rate_rad_s is None:
        yaw_rate_rad_s = rng.uniform(0.15, 0.4) * rng.choice([-1.0, 1.0])
    # Start looking towards one of the two farthest room corners: a long view across the
    # room with floor, two walls and furniture in it.
    far = np.argsort(-np.linalg.norm(room.footprint_m - room.free_center_m, axis=1))[:2]
    d = room.footprint_m[far[int(rng.integers(2))]] - room.free_center_m
    yaw0 = math.atan2(d[1], d[0]) + rng.uniform(-0.3, 0.3)
    # Hand shake: three sinusoids per channel, 1-3 Hz.
    shake_f = rng.uniform(1.0, 3.0, (6, 3))
    shake_p = rng.uniform(0, 2 * math.pi, (6, 3))
    shake_a = np.array([0.002, 0.002, 0.002, math.radians(0.15), math.radians(0.15),
                        math.radians(0.1)])
    slow_p = rng.uniform(0, 2 * math.pi, 4)

    t = np.arange(n_frames) / float(fps)
    shake = (shake_a[:, None] / 3 * np.sin(2 * math.pi * shake_f[:, :, None] * t
                                            + shake_p[:, :, None]).sum(1))
    x = room.free_center_m[0] + amp * np.sin(w1 * t + ph[0]) + shake[0]
    y = room.free_center_m[1] + amp * np.sin(w2 * t + ph[1]) + shake[1]
    z = h0 + 0.04 * np.sin(0.7 * t + slow_p[0]) + shake[2]
    yaw = yaw0 + yaw_rate_rad_s * t + 0.15 * np.sin(0.4 * t + slow_p[1]) + shake[3]
    pitch = pitch0 + math.radians(5) * np.sin(0.5 * t + slow_p[2]) + shake[4]
    roll = math.radians(2) * np.sin(0.3 * t + slow_p[3]) + shake[5]
    return np.stack([camera_pose((x[i], y[i], z[i]), yaw[i], pitch[i], roll[i])
                     for i in range(n_frames)])
