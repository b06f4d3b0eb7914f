"""Inter-frame cliques that follow the camera (the paper's C4 term, eq. 9-10).

The previous frame's labels P enter the current frame's energy as
``beta3 * sum_s [L_s != P_s]``. Where P comes from is the clique mode:

- ``"none"``: no inter-frame term;
- ``"same-pixel"``: P_s is the previous label at the same pixel (the paper);
- ``"warped"``: the previous frame's labeled points are moved by the camera motion
  (:mod:`pcseg.temporal.motion`), projected into the current frame, and P_s is the label
  of the nearest projected point at s, kept only where its depth agrees with the current
  depth at s (occluded and newly seen pixels get no clique).

The projection's z-buffer has a numba kernel beside its numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.errors import check_choice
from pcseg.temporal.motion import Motion

if TYPE_CHECKING:
    from pcseg.io import Intrinsics

#: Clique modes, for :func:`previous_labels` and the ``--clique`` option.
CLIQUE_MODES = ("warped", "same-pixel", "none")


@kernel
def _warp_zbuffer_kernel(labels, points, rot, trans, fx, fy, cx, cy, depth, tol_m, tol_rel, out,
                         zbuf):
    """Project labeled points into another camera, keep the nearest per pixel, and keep it
    only where its depth agrees with ``depth`` (see :func:`warp_labels`). ``out`` (H2, W2)
    int32 receives the labels and ``zbuf`` (H2, W2) float64 is scratch (taken from the
    caller: a numpy call inside a kernel is compiled on its own, which the first run pays
    for). ``zbuf`` needs no filling: a pixel's depth is read only once a point landed on
    it, and ``out`` < 0 says none did yet (labels of points are >= 0)."""
    h, w = labels.shape
    h2, w2 = depth.shape
    for v in range(h2):
        for u in range(w2):
            out[v, u] = -1
    # The motion in locals: read from its arrays in the loop, each element is loaded
    # again after every store to out / zbuf (they might alias): about half of the
    # kernel's time.
    r00, r01, r02, t0 = rot[0, 0], rot[0, 1], rot[0, 2], trans[0]
    r10, r11, r12, t1 = rot[1, 0], rot[1, 1], rot[1, 2], trans[1]
    r20, r21, r22, t2 = rot[2, 0], rot[2, 1], rot[2, 2], trans[2]
    for r in range(h):
        for c in range(w):
            lab = labels[r, c]
            if lab < 0:
                continue
            px, py, pz = points[r, c, 0], points[r, c, 1], points[r, c, 2]
            x = r00 * px + r01 * py + r02 * pz + t0
            y = r10 * px + r11 * py + r12 * pz + t1
            z = r20 * px + r21 * py + r22 * pz + t2
            if z <= 1e-6:
                continue
            u = int(np.rint(fx * x / z + cx))
            v = int(np.rint(fy * y / z + cy))
            if 0 <= u < w2 and 0 <= v < h2 and (out[v, u] < 0 or z < zbuf[v, u]):
                zbuf[v, u] = z
                out[v, u] = lab
    for v in range(h2):
        for u in range(w2):
            d = depth[v, u]
            tol = tol_m if tol_m > tol_rel * d else tol_rel * d
            if out[v, u] >= 0 and not (d > 0 and abs(zbuf[v, u] - d) <= tol):
                out[v, u] = -1


def _warp_labels_numba(labels: np.ndarray, points: np.ndarray, transform: np.ndarray,
                       intrinsics: Intrinsics, depth_m: np.ndarray, depth_tol_m: float = 0.05,
                       depth_tol_rel: float = 0.03) -> np.ndarray:
    h2, w2 = depth_m.shape
    out = np.empty((h2, w2), dtype=np.int32)
    _warp_zbuffer_kernel(np.ascontiguousarray(labels, np.int32),
                         np.ascontiguousarray(points, np.float32),
                         np.ascontiguousarray(transform[:3, :3], np.float64),
                         np.ascontiguousarray(transform[:3, 3], np.float64),
                         float(intrinsics.fx), float(intrinsics.fy), float(intrinsics.cx),
                         float(intrinsics.cy), np.ascontiguousarray(depth_m, np.float32),
                         float(depth_tol_m), float(depth_tol_rel), out,
                         np.empty((h2, w2), np.float64))
    return out


@dispatch(_warp_labels_numba)
def warp_labels(labels: np.ndarray, points: np.ndarray, transform: np.ndarray,
                intrinsics: Intrinsics, depth_m: np.ndarray, depth_tol_m: float = 0.05,
                depth_tol_rel: float = 0.03) -> np.ndarray:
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


def previous_labels(mode: str, prev_labels: np.ndarray | None, prev_points: np.ndarray | None,
                    motion: Motion | None, intrinsics: Intrinsics,
                    depth_m: np.ndarray) -> np.ndarray | None:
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
