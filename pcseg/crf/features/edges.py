"""Edge maps that bound the edge regions: the normal-angle edge strength (mean of
``1 - cos`` of the angle to the 4 neighbours, in [0, 2]), which
:func:`pcseg.crf.features.frame.compute_features` thresholds by Otsu, and Canny on the
colour image's grey level.

The edge strength has a numba kernel beside its numpy reference; :mod:`pcseg.compiled`
chooses between them.
"""

from __future__ import annotations

import cv2
import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.crf.features.thresholds import median_u8


@kernel
def _edge_strength_kernel(nf, valid, planes, horiz, horiz_n, vert, vert_n, out):
    """Mean ``1 - n_s . n_q`` over the valid 4-neighbours q of each valid pixel s.

    ``nf`` is the (H, W, 3) float32 normals as (H, 3W) rows, a view the caller makes
    (``.reshape`` in a kernel compiles numba's reshape on its own on a first run). Summed
    in float64 in the order left, right, up, down. Scratch from the caller: ``planes``
    (2, 3, W) float32, ``horiz`` and ``horiz_n`` (W + 1,) float64 zeros, ``vert`` and
    ``vert_n`` (2, W) float64. The kernel calls no numpy allocation and no ``max``: each
    is compiled on its own on a first run (issue 14).
    """
    h, w = valid.shape
    # Rows are split into x, y, z planes once (a strided load would be a gather in every
    # loop below). Each neighbour pair's term is computed once for both pixels (the
    # products commute, so it is bit-identical either way). A missing or invalid
    # neighbour adds +0.0 and no count, which leaves the sum bit-identical to skipping
    # it and keeps the loops free of branches, so that they vectorise.
    left, right, pair = horiz[:w], horiz[1:], horiz[1:w]
    left_n, right_n, pair_n = horiz_n[:w], horiz_n[1:], horiz_n[1:w]
    for r in range(h):
        # planes[r % 2] holds row r, the other one row r + 1.
        cur, below = planes[r % 2], planes[(r + 1) % 2]
        if r == 0:
            row = nf[0]
            for c in range(w):
                cur[0, c] = row[3 * c]
                cur[1, c] = row[3 * c + 1]
                cur[2, c] = row[3 * c + 2]
        if r < h - 1:
            row = nf[r + 1]
            for c in range(w):
                below[0, c] = row[3 * c]
                below[1, c] = row[3 * c + 1]
                below[2, c] = row[3 * c + 2]
        ax, ay, az = cur[0], cur[1], cur[2]
        bx, by, bz = cur[0][1:], cur[1][1:], cur[2][1:]
        va, vb = valid[r], valid[r][1:]
        for c in range(w - 1):
            ok = va[c] & vb[c]
            pair[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
            pair_n[c] = 1.0 if ok else 0.0
        # vert[r % 2] pairs row r with row r + 1; the other one, row r - 1 with row r.
        up, up_n = vert[(r + 1) % 2], vert_n[(r + 1) % 2]
        down, down_n = vert[r % 2], vert_n[r % 2]
        if r == 0:
            for c in range(w):
                up[c] = 0.0
                up_n[c] = 0.0
        if r < h - 1:
            bx, by, bz = below[0], below[1], below[2]
            vb = valid[r + 1]
            for c in range(w):
                ok = va[c] & vb[c]
                down[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
                down_n[c] = 1.0 if ok else 0.0
        else:
            for c in range(w):
                down[c] = 0.0
                down_n[c] = 0.0
        o = out[r]
        for c in range(w):
            acc = left[c] + right[c] + up[c] + down[c]
            n = left_n[c] + right_n[c] + up_n[c] + down_n[c]
            # np.divide: `/` would add numba's zero-divisor branch. No neighbour: 0 / 1.
            mean = np.divide(acc, n if n > 1.0 else 1.0)
            # Clamped as min(max(mean, 0), 2) would, NaN included.
            mean = 0.0 if 0.0 > mean else mean
            o[c] = 2.0 if mean > 2.0 else mean


def _normal_edge_strength_numba(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    h, w = valid.shape
    out = np.empty((h, w), dtype=np.float32)
    _edge_strength_kernel(np.ascontiguousarray(normals, np.float32).reshape(h, 3 * w),
                          np.ascontiguousarray(valid, dtype=bool),
                          np.empty((2, 3, w), np.float32), np.zeros(w + 1), np.zeros(w + 1),
                          np.empty((2, w)), np.empty((2, w)), out)
    return out


@dispatch(_normal_edge_strength_numba)
def normal_edge_strength(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Mean ``1 - cos(angle)`` between a pixel's normal and its valid 4-neighbours' normals.

    Parameters
    ----------
    normals : (H, W, 3) float32, unit
    valid : (H, W) bool

    Returns
    -------
    strength : (H, W) float32
        In [0, 2]: 0 on a flat surface, 1 across a right-angle crease, 2 for opposite
        normals. 0 where the pixel or all its neighbours are invalid.
    """
    h, w = valid.shape
    total = np.zeros((h, w), dtype=np.float32)
    count = np.zeros((h, w), dtype=np.float32)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        cos = np.einsum("hwc,hwc->hw", normals[a], normals[b])
        both = valid[a] & valid[b]
        d = np.where(both, 1.0 - cos, 0.0).astype(np.float32)
        total[a] += d
        total[b] += d
        count[a] += both
        count[b] += both
    return np.clip(total / np.maximum(count, 1.0), 0.0, 2.0)


def color_edges(color: np.ndarray, low: float | None = None,
                high: float | None = None) -> np.ndarray:
    """Canny edges of the colour image's grey level.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB
    low, high : float, optional
        Hysteresis thresholds; by default 0.66 and 1.33 times the median grey level
        (clipped to [10, 250]), a usual automatic choice.

    Returns
    -------
    edges : (H, W) bool
    """
    return gray_edges(cv2.cvtColor(color, cv2.COLOR_RGB2GRAY), low, high)


def gray_edges(gray: np.ndarray, low: float | None = None,
               high: float | None = None) -> np.ndarray:
    """:func:`color_edges` from the grey image (for a caller that already has it).

    Parameters
    ----------
    gray : (H, W) uint8
    low, high : float, optional
        As for :func:`color_edges`.

    Returns
    -------
    edges : (H, W) bool
    """
    gray = cv2.GaussianBlur(gray, (5, 5), 1.0)
    med = median_u8(gray)
    low = float(np.clip(0.66 * med, 10, 250)) if low is None else low
    high = float(np.clip(1.33 * med, 20, 250)) if high is None else high
    return cv2.Canny(gray, low, high) > 0
