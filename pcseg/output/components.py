"""Connected regions of a label map: 4-connected components of equal label.

The region ids of cloud.ply and of regions/*.ply (:mod:`pcseg.output.ply`), and the
patches whose planes :mod:`pcseg.structure.planes` fits.
"""

from __future__ import annotations

import cv2
import numpy as np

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
    # One OpenCV labeling per label value: a few frame-sized int32 maps at most, where a
    # pixel graph (scipy) took about 90 bytes a pixel (1.1 GB on a 12 MP frame).
    comp = np.full((h, w), -1, np.int32)
    n = 0
    mask = np.empty((h, w), np.uint8)
    for value in np.unique(labels[labels >= 0]):
        np.equal(labels, value, out=mask.view(bool))
        count, ids = cv2.connectedComponents(mask, connectivity=4, ltype=cv2.CV_32S)
        on = mask.view(bool)
        comp[on] = ids[on] + (n - 1)  # OpenCV's 0 is the background
        n += count - 1
    if n == 0:
        return comp
    flat = comp.ravel()
    on = flat >= 0
    size = np.bincount(flat[on], minlength=n)
    first = np.full(n, h * w, np.int64)
    where = np.flatnonzero(on)
    # Pixels in raster order: the last write per component wins, so write them reversed.
    first[flat[where[::-1]]] = where[::-1]
    order = np.lexsort((first, -size))
    order = order[size[order] >= max(int(min_pixels), 1)]
    rank = np.full(n + 1, -1, np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    # comp == -1 indexes rank[-1] == rank[n], which stays -1.
    return rank[comp]
