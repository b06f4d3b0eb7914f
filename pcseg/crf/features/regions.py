"""Edge regions: connected components of the non-edge pixels; edge pixels then join the
nearest region, so that every valid pixel has a region id (the R of eq. 8).

The mapping of pixels to regions has numba kernels beside its numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

import cv2
import numpy as np

from pcseg.compiled import dispatch, kernel


@kernel
def _nearest_region_kernel(comp, nearest, valid, out, sizes, ids, rank):
    """Region of every valid pixel from its nearest inner pixel, and region sizes; or,
    given ``rank``, the regions renumbered.

    ``comp`` (H, W) int32: component ids (1..R) of the inner pixels, 0 elsewhere.
    ``nearest`` (H, W) int32: 1-based index, in raster order, of each pixel's nearest
    inner pixel (``cv2.distanceTransformWithLabels`` with ``DIST_LABEL_PIXEL`` on the
    non-inner mask). With an empty ``rank``, ``out`` (H, W) int32 receives ``comp - 1``
    of that pixel, -1 where not valid, and ``sizes`` (R,) int64 is incremented by the
    valid pixels of each region; ``ids`` (H * W + 1,) int32 is scratch. With ``rank``
    (R,) int32, only ``out = rank[out]`` where ``out >= 0``, in place: the caller's
    second call, so that one kernel is compiled for both passes (each kernel costs a
    first run about 0.1 s whatever its size, issue 14).
    """
    h, w = comp.shape
    if rank.shape[0] > 0:
        for r in range(h):
            for c in range(w):
                j = out[r, c]
                out[r, c] = rank[j] if j >= 0 else j
        return
    # ids[k] = component of the k-th inner pixel. Written for every pixel and advanced
    # only past inner ones: no branch.
    # Arrays are indexed, not taken a row at a time: a row view is lowered as an array
    # of its own (shape, strides, reference counts), compiled for every use (issue 14).
    k = 0
    for r in range(h):
        for c in range(w):
            ids[k] = comp[r, c] - 1
            k += comp[r, c] > 0
    if w == 0:
        return
    for r in range(h):
        for c in range(w):
            out[r, c] = ids[nearest[r, c] - 1] if valid[r, c] else -1
        # Sizes by runs: regions are contiguous, and one increment per pixel would chain
        # on the same counter.
        prev = out[r, 0]
        run = 0
        for c in range(w):
            j = out[r, c]
            if j != prev:
                if prev >= 0:
                    sizes[prev] += run
                prev = j
                run = 0
            run += 1
        if prev >= 0:
            sizes[prev] += run


def _nearest_regions_numba(comp: np.ndarray, inner: np.ndarray, nearest: np.ndarray,
                           valid: np.ndarray, n: int) -> np.ndarray:
    regions = np.empty(valid.shape, dtype=np.int32)
    sizes = np.zeros(n - 1, dtype=np.int64)
    ids = np.empty(valid.size + 1, np.int32)
    _nearest_region_kernel(comp, nearest, valid, regions, sizes, ids, ids[:0])
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty(order.size, dtype=np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    # The same kernel renumbers them (n > 1 here, so rank is not empty).
    _nearest_region_kernel(comp, nearest, valid, regions, sizes, ids, rank)
    return regions


@dispatch(_nearest_regions_numba)
def _nearest_regions(comp: np.ndarray, inner: np.ndarray, nearest: np.ndarray,
                     valid: np.ndarray, n: int) -> np.ndarray:
    """Every valid pixel's region from its nearest inner pixel, ids by decreasing size.

    ``comp`` (H, W) int32 holds the component ids 1..n-1 of the ``inner`` pixels (H, W)
    bool, ``nearest`` (H, W) int32 the 1-based raster index of each pixel's nearest
    inner pixel; returns (H, W) int32 region ids 0..n-2, -1 where not ``valid``.
    """
    regions = (comp[inner] - 1)[nearest - 1]
    sizes = np.bincount(regions[valid], minlength=n - 1)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.where(valid, rank[regions], -1).astype(np.int32)


def edge_regions(edges: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Connected components of the non-edge valid pixels; edge pixels join the nearest one.

    Parameters
    ----------
    edges : (H, W) bool
    valid : (H, W) bool

    Returns
    -------
    regions : (H, W) int32
        Region ids 0..R-1 (by decreasing size), -1 where invalid.
    """
    valid = np.ascontiguousarray(valid, dtype=bool)
    inner = valid & ~np.asarray(edges, dtype=bool)
    # Views, not copies: a bool array is already 0/1 bytes.
    n, comp = cv2.connectedComponents(inner.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    if n <= 1:
        return np.where(valid, 0, -1).astype(np.int32)
    # Edge pixels take the id of the nearest non-edge pixel (1-pixel-wide edge lines
    # would otherwise be regions of their own and cut every smoothing clique). With
    # DIST_LABEL_PIXEL every zero pixel of the source gets its own label, numbered in
    # raster order, and every other pixel the label of its nearest zero pixel.
    _, nearest = cv2.distanceTransformWithLabels((~inner).view(np.uint8), cv2.DIST_L2, 3,
                                                 labelType=cv2.DIST_LABEL_PIXEL)
    return _nearest_regions(comp, inner, nearest, valid, n)
