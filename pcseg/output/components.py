"""Connected regions of a label map: 4-connected components of equal label.

The region ids of cloud.ply and of regions/*.ply (:mod:`pcseg.output.ply`), and the
patches whose planes :mod:`pcseg.structure.planes` fits.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from pcseg.output.checks import check_labels

__all__ = ["label_components"]


def label_components(labels: np.ndarray, min_pixels: int = 0) -> np.ndarray:
    """4-connected components of equal label.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid.
    min_pixels : int
        Components with fewer pixels are dropped (set to -1).

    Returns
    -------
    components : (H, W) int32
        Component id per pixel, numbered 0, 1, ... by decreasing size (ties in raster
        order of the component's first pixel); -1 on invalid pixels and dropped components.
    """
    labels = check_labels(labels)
    h, w = labels.shape
    valid = labels >= 0
    # int32 pixel indices: the edge lists are the largest arrays of a big frame.
    index = np.arange(h * w, dtype=np.int32 if h * w < 2**31 else np.int64).reshape(h, w)
    right = valid[:, :-1] & (labels[:, :-1] == labels[:, 1:])
    down = valid[:-1] & (labels[:-1] == labels[1:])
    src = np.concatenate([index[:, :-1][right], index[:-1][down]])
    dst = np.concatenate([index[:, 1:][right], index[1:][down]])
    graph = csr_matrix((np.ones(src.size, np.int8), (src, dst)), shape=(h * w, h * w))
    n, comp = connected_components(graph, directed=False)
    size = np.bincount(comp[valid.ravel()], minlength=n)
    first = np.unique(comp, return_index=True)[1]  # each component's first pixel
    order = np.lexsort((first, -size))
    order = order[size[order] >= max(int(min_pixels), 1)]
    rank = np.full(n, -1, np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    return rank[comp].reshape(h, w)
