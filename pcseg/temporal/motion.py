"""Camera motion between consecutive frames: from the layout's poses, or Open3D RGB-D
odometry when there are none."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import open3d as o3d

if TYPE_CHECKING:
    from pcseg.io import Frame

log = logging.getLogger(__name__)


@dataclass
class Motion:
    """Camera motion from the previous frame to the current one.

    Attributes
    ----------
    transform : (4, 4) float64
        Maps previous-camera coordinates to current-camera coordinates.
    method : str
        ``"poses"``, ``"odometry"`` or ``"identity"`` (odometry failed).
    ok : bool
        False when the motion could not be estimated (the caller falls back to
        same-pixel cliques for this frame).
    fitness : float
        Odometry inlier fraction (1 for poses).
    """

    transform: np.ndarray
    method: str
    ok: bool
    fitness: float = 1.0


def _rgbd(frame: Frame) -> o3d.t.geometry.RGBDImage:
    color = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(frame.color)))
    depth = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(frame.depth_m)))
    return o3d.t.geometry.RGBDImage(color, depth)


def estimate_motion(prev: Frame, cur: Frame, use_poses: bool = True, depth_max_m: float = 5.0,
                    min_fitness: float = 0.3) -> Motion:
    """Camera motion between two frames.

    Parameters
    ----------
    prev, cur : pcseg.io.Frame
    use_poses : bool
        Use the frames' camera-to-world poses when both have one.
    depth_max_m : float
        Farther depths are ignored by odometry.
    min_fitness : float
        Odometry with a smaller inlier fraction counts as failed.

    Returns
    -------
    Motion
    """
    if use_poses and prev.pose is not None and cur.pose is not None:
        return Motion(np.linalg.inv(cur.pose) @ prev.pose, "poses", True)
    if prev.shape != cur.shape or prev.intrinsics != cur.intrinsics:
        return Motion(np.eye(4), "identity", False, 0.0)
    odo = o3d.t.pipelines.odometry
    K = o3d.core.Tensor(cur.intrinsics.matrix, dtype=o3d.core.float64)
    criteria = [odo.OdometryConvergenceCriteria(n) for n in (10, 5, 3)]
    try:
        res = odo.rgbd_odometry_multi_scale(_rgbd(prev), _rgbd(cur), K,
                                            o3d.core.Tensor(np.eye(4)), 1.0, depth_max_m,
                                            criteria, odo.Method.Hybrid)
    except RuntimeError as exc:  # Open3D raises when too few correspondences are found
        log.warning("odometry %s -> %s failed: %s", prev.name, cur.name, exc)
        return Motion(np.eye(4), "identity", False, 0.0)
    T = res.transformation.numpy().astype(np.float64)
    ok = bool(np.isfinite(T).all() and res.fitness >= min_fitness)
    if not ok:
        log.warning("odometry %s -> %s did not converge (fitness %.2f); using same-pixel "
                    "cliques for this frame", prev.name, cur.name, res.fitness)
        T = np.eye(4)
    return Motion(T, "odometry" if ok else "identity", ok, float(res.fitness))
