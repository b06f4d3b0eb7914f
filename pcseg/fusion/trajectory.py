"""The camera poses of a map: from the layout's poses or chained RGB-D odometry, and
their files (Open3D ``PinholeCameraTrajectory`` JSON, TUM ``poses.txt``).

:class:`PoseTracker` gives each frame its camera-to-world pose. When the first frame has
a pose (and poses are wanted), every frame takes its own pose from the layout and world
is the poses' frame; a frame without a (finite) pose is skipped. Otherwise the poses are
chained RGB-D odometry (:func:`pcseg.temporal.estimate_motion`) from the last tracked
frame, world is the first camera, and a frame whose odometry fails is skipped (the next
frame is tracked against the last good one).

Frame-to-frame odometry adds up every pair's error. With ``keyframe_every > 1`` each
frame's chained pose is refined by odometry against the current keyframe instead
(:func:`keyframe_odometry`, started from the chained pose), so the error grows only from
keyframe to keyframe; a new keyframe is taken every ``keyframe_every`` frames, or when the
refinement fails or disagrees with the chain (then the chained pose is kept).

Odometry drifts most visibly in roll and pitch: walls fused from late frames lean against
those from early ones. Gravity is fixed in the room and each frame sees it (floor, table
tops and walls, :func:`pcseg.cloud.gravity.estimate_gravity`): with ``level_gain > 0``
every keyframe's and every ``level_every``-th odometry pose is *levelled*, turned about a
horizontal axis through its camera centre so that the frame's own up, carried into the
world by the pose, moves ``level_gain`` of the way towards the world's up (the first
confident frame's). Yaw and translation are kept; only frames whose up is constrained by a
horizontal surface (``ok``, floor / ceiling / horizontal evidence, confidence at least
``level_min_confidence``) and lies within ``level_max_deg`` of the world's up take part.
The levelled pose is the base of the next frame's chain. Poses from the layout are never
changed.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pcseg.atomic import atomic_path, write_text
from pcseg.errors import InputError
from pcseg.temporal import Motion, estimate_motion

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.crf.features import Features
    from pcseg.io import Frame, Intrinsics

log = logging.getLogger(__name__)

__all__ = ["PoseTracker", "keyframe_odometry", "level_rotation", "write_trajectory_json",
           "write_tum_poses", "rotation_quaternion"]

#: Normals sampled for a frame's levelling up (a quarter of the cost of the 60 000 that
#: labeling uses, within 0.15 degrees of its up on 7-Scenes).
_LEVEL_SAMPLES = 8000


def _valid_pose(pose: np.ndarray | None) -> bool:
    if pose is None:
        return False
    p = np.asarray(pose, np.float64)
    if p.shape != (4, 4) or not np.isfinite(p).all():
        return False
    r = p[:3, :3]
    return bool(np.allclose(r.T @ r, np.eye(3), atol=1e-3) and np.linalg.det(r) > 0)


#: A keyframe refinement farther than this from the chained pose is a wrong convergence.
_KEY_MAX_DEG = 5.0
_KEY_MAX_M = 0.15


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    d = np.linalg.inv(a) @ b
    angle = math.degrees(math.acos(float(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))))
    return angle < _KEY_MAX_DEG and float(np.linalg.norm(d[:3, 3])) < _KEY_MAX_M


def keyframe_odometry(key: Frame, frame: Frame, init: np.ndarray, depth_max_m: float = 5.0,
                      min_fitness: float = 0.3) -> np.ndarray | None:
    """RGB-D odometry from a keyframe to a frame, started from a guess.

    Open3D's multi-scale hybrid (photometric + geometric) odometry, as
    :func:`pcseg.temporal.estimate_motion` runs it, but from ``init`` instead of the
    identity: a keyframe may be several frames back.

    Parameters
    ----------
    key, frame : pcseg.io.Frame
    init : (4, 4) float64
        Guess of the map from keyframe-camera to frame-camera coordinates.
    depth_max_m : float
    min_fitness : float

    Returns
    -------
    (4, 4) float64 or None
        Keyframe-camera to frame-camera; None when it failed (too few correspondences,
        fitness below ``min_fitness``, not finite, or the frames differ in size).
    """
    import open3d as o3d
    if key.shape != frame.shape or key.intrinsics != frame.intrinsics:
        return None
    odo = o3d.t.pipelines.odometry

    def rgbd(f: Frame) -> o3d.t.geometry.RGBDImage:
        return o3d.t.geometry.RGBDImage(
            o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(f.color))),
            o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(f.depth_m))))

    criteria = [odo.OdometryConvergenceCriteria(n) for n in (10, 5, 3)]
    try:
        res = odo.rgbd_odometry_multi_scale(
            rgbd(key), rgbd(frame),
            o3d.core.Tensor(frame.intrinsics.matrix, dtype=o3d.core.float64),
            o3d.core.Tensor(np.asarray(init, np.float64)), 1.0, depth_max_m, criteria,
            odo.Method.Hybrid)
    except RuntimeError:  # Open3D raises when too few correspondences are found
        return None
    t = res.transformation.numpy().astype(np.float64)
    if not (np.isfinite(t).all() and res.fitness >= min_fitness):
        return None
    return t


def level_rotation(up_from: np.ndarray, up_to: np.ndarray, fraction: float = 1.0
                   ) -> tuple[np.ndarray, float]:
    """The rotation about ``up_from x up_to`` that turns ``up_from`` ``fraction`` of the
    way towards ``up_to``.

    Parameters
    ----------
    up_from, up_to : (3,) float
        Directions (need not be unit).
    fraction : float
        0 (identity) .. 1 (``up_from`` onto ``up_to``).

    Returns
    -------
    rotation : (3, 3) float64
    angle_deg : float
        The full angle between the two directions (not scaled by ``fraction``).
    """
    a = np.asarray(up_from, np.float64)
    b = np.asarray(up_to, np.float64)
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(a @ b))
    if s < 1e-12:
        return np.eye(3), math.degrees(angle)
    k = axis / s
    th = angle * fraction
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rot = np.eye(3) + math.sin(th) * kx + (1.0 - math.cos(th)) * (kx @ kx)
    return rot, math.degrees(angle)


class PoseTracker:
    """Camera-to-world poses frame by frame (see the module docstring).

    Parameters
    ----------
    use_poses : bool
        Take the layout's poses when the first frame has one.
    depth_max_m : float
        Farther depths are ignored by odometry.
    min_fitness : float
        Odometry with a smaller inlier fraction counts as failed.
    level_gain : float
        0..1: share of a frame's roll/pitch disagreement with the world's up that its
        odometry pose is turned by; 0 keeps the chained odometry as it is.
    level_every : int
        Level every n-th odometry frame (each costs a gravity estimate).
    level_min_confidence : float
        Least :attr:`pcseg.cloud.gravity.GravityEstimate.confidence` of a frame that
        levels its pose.
    level_max_deg : float
        A frame whose up is farther than this from the world's up is not used (a wrong
        estimate: a wall taken for the floor, a slanted surface).
    keyframe_every : int
        Refine each odometry pose against a keyframe taken every this many frames; 1
        chains frame-to-frame odometry only (each refinement costs one more odometry).

    Attributes
    ----------
    source : str or None
        ``"poses"`` or ``"odometry"`` once the first frame is tracked.
    world_up : (3,) float64 or None
        Up in world coordinates that odometry poses are levelled towards (the first
        confident frame's).
    levelled : int
        Odometry poses levelled so far.
    level_deg : list of float
        Disagreement (degrees) of each frame that levelled its pose, before levelling.
    keyframe_refined : int
        Odometry poses refined against a keyframe so far.
    """

    def __init__(self, use_poses: bool = True, depth_max_m: float = 5.0,
                 min_fitness: float = 0.3, level_gain: float = 0.5, level_every: int = 3,
                 level_min_confidence: float = 0.3, level_max_deg: float = 10.0,
                 keyframe_every: int = 10):
        if not 0.0 <= level_gain <= 1.0:
            raise InputError(f"level_gain is {level_gain}; expected 0..1")
        if int(level_every) != level_every or level_every < 1:
            raise InputError(f"level_every is {level_every}; expected an integer >= 1")
        if int(keyframe_every) != keyframe_every or keyframe_every < 1:
            raise InputError(f"keyframe_every is {keyframe_every}; expected an integer >= 1")
        if not level_max_deg > 0:
            raise InputError(f"level_max_deg is {level_max_deg}; expected > 0")
        self.use_poses = use_poses
        self.depth_max_m = depth_max_m
        self.min_fitness = min_fitness
        self.level_gain = float(level_gain)
        self.level_every = int(level_every)
        self.level_min_confidence = float(level_min_confidence)
        self.level_max_deg = float(level_max_deg)
        self.source: str | None = None
        self.world_up: np.ndarray | None = None
        self.levelled = 0
        self.level_deg: list[float] = []
        self._last: tuple[int, Frame, np.ndarray] | None = None
        self._odometry_frames = 0
        self.keyframe_every = int(keyframe_every)
        self.keyframe_refined = 0
        self._key: tuple[int, Frame, np.ndarray] | None = None

    def track(self, index: int, frame: Frame, motion: Motion | None = None,
              cloud: Features | OrganizedCloud | None = None
              ) -> tuple[np.ndarray | None, str]:
        """The pose of one frame.

        Parameters
        ----------
        index : int
            Position of the frame in the stream (consecutive frames differ by 1).
        frame : pcseg.io.Frame
        motion : pcseg.temporal.Motion, optional
            Motion from the previous frame of the stream, already estimated (by the
            labeling); reused when it is odometry from the last tracked frame.
        cloud : pcseg.crf.features.Features or pcseg.cloud.organized.OrganizedCloud, optional
            The frame's camera-frame points and normals (the labeling's features), from
            which its up is estimated to level an odometry pose; without it the pose is
            not levelled.

        Returns
        -------
        pose : (4, 4) float64 or None
            Camera-to-world; None when the frame is to be skipped.
        reason : str
            Why it is None (``""`` otherwise).
        """
        if self.source is None:
            if self.use_poses and frame.pose is not None:
                if not _valid_pose(frame.pose):
                    return None, "its pose is not a finite rigid 4x4"
                self.source = "poses"
            else:
                self.source = "odometry"
                pose = self._level(np.eye(4), cloud)
                self._last = self._key = (index, frame, pose)
                return pose, ""
        if self.source == "poses":
            if not _valid_pose(frame.pose):
                return None, "no pose" if frame.pose is None else "pose not a finite rigid 4x4"
            pose = np.asarray(frame.pose, np.float64)
            self._last = (index, frame, pose)
            return pose, ""
        last_index, last_frame, last_pose = self._last
        if not (motion is not None and motion.method == "odometry" and motion.ok
                and last_index == index - 1):
            motion = estimate_motion(last_frame, frame, use_poses=False,
                                     depth_max_m=self.depth_max_m,
                                     min_fitness=self.min_fitness)
        if not motion.ok:
            return None, f"odometry failed (fitness {motion.fitness:.2f})"
        # motion.transform maps the previous camera to the current one.
        pose = last_pose @ np.linalg.inv(motion.transform)
        new_key = True
        if self.keyframe_every > 1 and self._key is not None and self._key[0] != last_index:
            key_index, key_frame, key_pose = self._key
            refined = keyframe_odometry(key_frame, frame, np.linalg.inv(pose) @ key_pose,
                                        self.depth_max_m, self.min_fitness)
            if refined is not None:
                candidate = key_pose @ np.linalg.inv(refined)
                if _close(candidate, pose):
                    pose = candidate
                    self.keyframe_refined += 1
                    new_key = index - key_index >= self.keyframe_every
                else:
                    log.debug("%s: keyframe odometry disagrees with the chain", frame.name)
        elif self.keyframe_every > 1 and self._key is not None:
            new_key = False  # the keyframe is the previous frame: the chain is the refinement
        # A keyframe is always levelled: the frames refined against it inherit its tilt.
        pose = self._level(pose, cloud, force=new_key and self.keyframe_every > 1)
        self._last = (index, frame, pose)
        if new_key or self._key is None:
            self._key = self._last
        return pose, ""

    def _level(self, pose: np.ndarray, cloud: Features | OrganizedCloud | None,
               force: bool = False) -> np.ndarray:
        """``pose`` levelled by the frame's own up (see the module docstring); every
        ``level_every``-th frame, or this one when ``force``."""
        k = self._odometry_frames
        self._odometry_frames += 1
        if cloud is None or self.level_gain <= 0.0 or (k % self.level_every and not force):
            return pose
        from pcseg.cloud.gravity import estimate_gravity
        rot = pose[:3, :3]
        # The predicted up as the prior keeps the estimate on the vertical axis of a
        # Manhattan room (any of its three axes fits the normals).
        prior = None if self.world_up is None else rot.T @ self.world_up
        # The labeling reports each frame's gravity already: a second warning about the
        # same frame would be noise.
        glog = logging.getLogger("pcseg.cloud.gravity")
        was_disabled, glog.disabled = glog.disabled, True
        try:
            g = estimate_gravity(cloud, prior=prior, max_samples=_LEVEL_SAMPLES)
        finally:
            glog.disabled = was_disabled
        horizontal = any(e in g.method.split("+") for e in ("floor", "ceiling", "horizontal"))
        if not (g.ok and horizontal and g.confidence >= self.level_min_confidence):
            return pose
        up_world = rot @ np.asarray(g.up, np.float64)
        if self.world_up is None:
            self.world_up = up_world / np.linalg.norm(up_world)
            return pose
        turn, angle = level_rotation(up_world, self.world_up, self.level_gain)
        if angle > self.level_max_deg:
            log.debug("up %.1f deg from the world's: not levelled", angle)
            return pose
        out = pose.copy()
        out[:3, :3] = turn @ rot
        self.levelled += 1
        self.level_deg.append(angle)
        return out


def rotation_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix ((3, 3) float), qw >= 0."""
    r = np.asarray(rotation, np.float64)
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-12)) * 2
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def write_tum_poses(path: str | Path, timestamps: Sequence[float],
                    poses: Sequence[np.ndarray]) -> None:
    """Write camera-to-map poses in the TUM format, atomically.

    One line per pose: ``timestamp tx ty tz qx qy qz qw`` (seconds, metres).

    Parameters
    ----------
    path : str or Path
    timestamps : sequence of float
    poses : sequence of (4, 4) float64
        Camera-to-map.
    """
    lines = ["# timestamp tx ty tz qx qy qz qw (camera-to-map; pcseg map)"]
    for t, p in zip(timestamps, poses):
        q = rotation_quaternion(p[:3, :3])
        lines.append(" ".join(f"{v:.6f}" for v in (t, *p[:3, 3], *q)))
    write_text(path, "\n".join(lines) + "\n")


def write_trajectory_json(path: str | Path, intrinsics: Intrinsics,
                          poses: Sequence[np.ndarray]) -> None:
    """Write poses as an Open3D ``PinholeCameraTrajectory`` JSON file, atomically.

    Parameters
    ----------
    path : str or Path
    intrinsics : pcseg.io.Intrinsics
    poses : sequence of (4, 4) float64
        Camera-to-map (the file holds their inverses, Open3D's extrinsics).
    """
    import open3d as o3d
    traj = o3d.camera.PinholeCameraTrajectory()
    params = []
    for p in poses:
        cam = o3d.camera.PinholeCameraParameters()
        cam.intrinsic = o3d.camera.PinholeCameraIntrinsic(
            intrinsics.width, intrinsics.height, intrinsics.fx, intrinsics.fy,
            intrinsics.cx, intrinsics.cy)
        cam.extrinsic = np.linalg.inv(np.asarray(p, np.float64))
        params.append(cam)
    traj.parameters = params
    with atomic_path(path, suffix=".json") as tmp:
        if not o3d.io.write_pinhole_camera_trajectory(str(tmp), traj):
            raise OSError(f"could not write {str(path)!r}")
