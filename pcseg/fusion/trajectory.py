"""The camera poses of a map: from the layout's poses or chained RGB-D odometry, and
their files (Open3D ``PinholeCameraTrajectory`` JSON, TUM ``poses.txt``).

:class:`PoseTracker` gives each frame its camera-to-world pose. When the first frame has
a pose (and poses are wanted), every frame takes its own pose from the layout and world
is the poses' frame; a frame without a (finite) pose is skipped. Otherwise the poses are
chained RGB-D odometry (:func:`pcseg.temporal.estimate_motion`) from the last tracked
frame, world is the first camera, and a frame whose odometry fails is skipped (the next
frame is tracked against the last good one).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pcseg.atomic import atomic_path, write_text
from pcseg.temporal import Motion, estimate_motion

if TYPE_CHECKING:
    from pcseg.io import Frame, Intrinsics

log = logging.getLogger(__name__)

__all__ = ["PoseTracker", "write_trajectory_json", "write_tum_poses", "rotation_quaternion"]


def _valid_pose(pose: np.ndarray | None) -> bool:
    if pose is None:
        return False
    p = np.asarray(pose, np.float64)
    if p.shape != (4, 4) or not np.isfinite(p).all():
        return False
    r = p[:3, :3]
    return bool(np.allclose(r.T @ r, np.eye(3), atol=1e-3) and np.linalg.det(r) > 0)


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

    Attributes
    ----------
    source : str or None
        ``"poses"`` or ``"odometry"`` once the first frame is tracked.
    """

    def __init__(self, use_poses: bool = True, depth_max_m: float = 5.0,
                 min_fitness: float = 0.3):
        self.use_poses = use_poses
        self.depth_max_m = depth_max_m
        self.min_fitness = min_fitness
        self.source: str | None = None
        self._last: tuple[int, Frame, np.ndarray] | None = None

    def track(self, index: int, frame: Frame, motion: Motion | None = None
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
                pose = np.eye(4)
                self._last = (index, frame, pose)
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
        self._last = (index, frame, pose)
        return pose, ""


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
