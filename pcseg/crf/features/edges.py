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
    # it and keeps the loops free of branches, so that they vectorise. Every buffer is
    # indexed, never sliced: each row or slice view is lowered as an array of its own
    # (bounds, strides, reference counts), and the views were half of this kernel's
    # compile time (issue 14).
    for r in range(h):
        # planes[cur] holds row r, planes[below] row r + 1; horiz[c + 1] is the pair
        # (c, c + 1) of row r (horiz[0] and horiz[w] stay 0); vert[down] pairs row r
        # with row r + 1, vert[up] row r - 1 with row r.
        cur = r & 1
        below = 1 - cur
        if r == 0:
            for c in range(w):
                planes[cur, 0, c] = nf[0, 3 * c]
                planes[cur, 1, c] = nf[0, 3 * c + 1]
                planes[cur, 2, c] = nf[0, 3 * c + 2]
        if r < h - 1:
            for c in range(w):
                planes[below, 0, c] = nf[r + 1, 3 * c]
                planes[below, 1, c] = nf[r + 1, 3 * c + 1]
                planes[below, 2, c] = nf[r + 1, 3 * c + 2]
        for c in range(w - 1):
            ok = valid[r, c] & valid[r, c + 1]
            horiz[c + 1] = (1.0 - (planes[cur, 0, c] * planes[cur, 0, c + 1]
                                   + planes[cur, 1, c] * planes[cur, 1, c + 1]
                                   + planes[cur, 2, c] * planes[cur, 2, c + 1])) if ok else 0.0
            horiz_n[c + 1] = 1.0 if ok else 0.0
        up, down = below, cur
        if r == 0:
            for c in range(w):
                vert[up, c] = 0.0
                vert_n[up, c] = 0.0
        if r < h - 1:
            for c in range(w):
                ok = valid[r, c] & valid[r + 1, c]
                vert[down, c] = (1.0 - (planes[cur, 0, c] * planes[below, 0, c]
                                        + planes[cur, 1, c] * planes[below, 1, c]
                                        + planes[cur, 2, c] * planes[below, 2, c])) if ok \
                    else 0.0
                vert_n[down, c] = 1.0 if ok else 0.0
        else:
            for c in range(w):
                vert[down, c] = 0.0
                vert_n[down, c] = 0.0
        for c in range(w):
            acc = horiz[c] + horiz[c + 1] + vert[up, c] + vert[down, c]
            n = horiz_n[c] + horiz_n[c + 1] + vert_n[up, c] + vert_n[down, c]
            # np.divide: `/` would add numba's zero-divisor branch. No neighbour: 0 / 1.
            mean = np.divide(acc, n if n > 1.0 else 1.0)
            # Clamped as min(max(mean, 0), 2) would, NaN included.
            mean = 0.0 if 0.0 > mean else mean
            out[r, c] = 2.0 if mean > 2.0 else mean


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
