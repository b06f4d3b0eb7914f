"""Inter-frame cliques that follow the camera (the paper's C4 term, eq. 9-10).

The previous frame's labels P enter the current frame's energy as
``beta3 * sum_s [L_s != P_s]``. Where P comes from is the clique mode:

- ``"none"``: no inter-frame term;
- ``"same-pixel"``: P_s is the previous label at the same pixel (the paper);
- ``"warped"``: the previous frame's labeled points are moved by the camera motion
  (the layout's poses, or Open3D RGB-D odometry), projected into the current frame, and
  P_s is the label of the nearest projected point at s, kept only where its depth agrees
  with the current depth at s (occluded and newly seen pixels get no clique).

:func:`flicker` measures temporal consistency: the fraction of pixels whose label differs
from the warped previous label.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from pcseg import kernels
from pcseg.errors import check_choice

log = logging.getLogger(__name__)

CLIQUE_MODES = ("warped", "same-pixel", "none")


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


def _rgbd(frame):
    color = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(frame.color)))
    depth = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(frame.depth_m)))
    return o3d.t.geometry.RGBDImage(color, depth)


def estimate_motion(prev, cur, use_poses=True, depth_max_m=5.0, min_fitness=0.3):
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


def warp_labels(labels, points, transform, intrinsics, depth_m, depth_tol_m=0.05,
                depth_tol_rel=0.03):
    """Move the previous frame's labeled points into the current frame.

    Parameters
    ----------
    labels : (H, W) int32
        Previous labels, -1 where none.
    points : (H, W, 3) float32, metres
        Previous camera-frame points.
    transform : (4, 4) float64
        Previous-camera to current-camera coordinates.
    intrinsics : pcseg.io.Intrinsics
        Of the current frame.
    depth_m : (H2, W2) float32, metres
        Current depth (0 = none).
    depth_tol_m, depth_tol_rel : float
        A projected point ties its pixel only when ``|z - depth| <= max(depth_tol_m,
        depth_tol_rel * depth)``.

    Returns
    -------
    warped : (H2, W2) int32
        Previous label seen at each current pixel, -1 for no clique.
    """
    h2, w2 = depth_m.shape
    if kernels.AVAILABLE:
        out = np.empty((h2, w2), dtype=np.int32)
        kernels.warp_zbuffer(np.ascontiguousarray(labels, np.int32),
                             np.ascontiguousarray(points, np.float32),
                             np.ascontiguousarray(transform[:3, :3], np.float64),
                             np.ascontiguousarray(transform[:3, 3], np.float64),
                             float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
                             float(intrinsics.cy), np.ascontiguousarray(depth_m, np.float32),
                             float(depth_tol_m), float(depth_tol_rel), out)
        return out
    sel = labels >= 0
    p = points[sel].astype(np.float64) @ transform[:3, :3].T + transform[:3, 3]
    lab = labels[sel]
    z = p[:, 2]
    front = z > 1e-6
    p, lab, z = p[front], lab[front], z[front]
    u = np.rint(intrinsics.fx * p[:, 0] / z + intrinsics.cx).astype(np.int64)
    v = np.rint(intrinsics.fy * p[:, 1] / z + intrinsics.cy).astype(np.int64)
    inside = (u >= 0) & (u < w2) & (v >= 0) & (v < h2)
    idx, lab, z = v[inside] * w2 + u[inside], lab[inside], z[inside]
    # z-buffer: write far to near so that the nearest point at a pixel is the one kept.
    order = np.argsort(-z, kind="stable")
    warped = np.full(h2 * w2, -1, dtype=np.int32)
    zbuf = np.zeros(h2 * w2, dtype=np.float64)
    warped[idx[order]] = lab[order]
    zbuf[idx[order]] = z[order]
    d = depth_m.ravel().astype(np.float64)
    agree = (d > 0) & (warped >= 0) & (np.abs(zbuf - d) <= np.maximum(depth_tol_m,
                                                                       depth_tol_rel * d))
    warped[~agree] = -1
    return warped.reshape(h2, w2)


def previous_labels(mode, prev_labels, prev_points, motion, intrinsics, depth_m):
    """The reference labels P of the inter-frame term for a clique mode.

    Parameters
    ----------
    mode : {"warped", "same-pixel", "none"}
    prev_labels : (H, W) int32 or None
    prev_points : (H, W, 3) float32 or None
    motion : Motion or None
    intrinsics : pcseg.io.Intrinsics
    depth_m : (H, W) float32

    Returns
    -------
    (H, W) int32 or None
        None for no inter-frame term. ``warped`` with a failed motion falls back to
        same-pixel cliques.
    """
    check_choice("clique mode", mode, CLIQUE_MODES)
    if mode == "none" or prev_labels is None:
        return None
    if mode == "same-pixel" or motion is None or not motion.ok:
        return prev_labels if prev_labels.shape == depth_m.shape else None
    return warp_labels(prev_labels, prev_points, motion.transform, intrinsics, depth_m)


def flicker(labels, reference):
    """Fraction of pixels with a label in both maps whose labels differ.

    Parameters
    ----------
    labels : (H, W) int
    reference : (H, W) int
        -1 where there is nothing to compare with (e.g. the warped previous labels).

    Returns
    -------
    float
        NaN when no pixel can be compared.
    """
    both = (labels >= 0) & (reference >= 0)
    n = np.count_nonzero(both)
    return float(np.count_nonzero(both & (labels != reference)) / n) if n else float("nan")
