"""Region agreement of predicted and ground-truth classes: pixel accuracy and IoU.

``pred`` must hold ground-truth class ids (map segments first with
:func:`pcseg.evaluation.metrics.match_segments` / ``apply_mapping``). A labelled pixel
without prediction (``-1``) counts as a miss.
"""

from __future__ import annotations

import math

import numpy as np

from pcseg.evaluation.metrics._common import check_pair, mean_or_nan

__all__ = ["mean_iou", "per_class_iou", "pixel_accuracy"]


def accuracy_checked(pred: np.ndarray, gt: np.ndarray, labelled: np.ndarray) -> float:
    """:func:`pixel_accuracy` on maps already validated by ``check_pair``."""
    n = int(labelled.sum())
    if n == 0:
        return math.nan
    return float(((pred == gt) & labelled).sum() / n)


def iou_checked(pred: np.ndarray, gt: np.ndarray, labelled: np.ndarray,
                ignore: int) -> dict[int, float]:
    """:func:`per_class_iou` on maps already validated by ``check_pair``."""
    g = gt[labelled]
    p = pred[labelled]
    pv = p[(p >= 0) & (p != ignore)]
    classes = np.union1d(np.unique(g), np.unique(pv))
    if not classes.size:
        return {}
    k = len(classes)
    n_gt = np.bincount(np.searchsorted(classes, g), minlength=k)
    n_pred = np.bincount(np.searchsorted(classes, pv), minlength=k)
    tp = np.bincount(np.searchsorted(classes, g[p == g]), minlength=k)
    iou = tp / (n_gt + n_pred - tp)
    return {int(c): float(v) for c, v in zip(classes, iou)}


def pixel_accuracy(pred: np.ndarray, gt: np.ndarray, ignore: int = 0) -> float:
    """Fraction of labelled pixels whose prediction equals the ground truth.

    Parameters
    ----------
    pred : (H, W) int
        Predicted classes, ``-1`` for no prediction (counted as wrong).
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    float
        ``#(pred == gt, labelled) / #labelled``, in [0, 1]; ``nan`` if no pixel is
        labelled.
    """
    pred, gt, labelled = check_pair(pred, gt, ignore)
    return accuracy_checked(pred, gt, labelled)


def per_class_iou(pred: np.ndarray, gt: np.ndarray, ignore: int = 0) -> dict[int, float]:
    """Intersection over union of every class, over labelled pixels.

    ``IoU(c) = TP / (TP + FP + FN)`` with ``TP = #(pred == c, gt == c)``,
    ``FP = #(pred == c, gt != c)`` and ``FN = #(gt == c, pred != c)`` counted on
    labelled pixels; a pixel with no prediction is a false negative of its class.

    Parameters
    ----------
    pred : (H, W) int
        Predicted classes, ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    dict of int to float
        One entry per class present among labelled pixels in ``gt`` or in ``pred``
        (a predicted class absent from ``gt`` has IoU 0). Classes absent from both are
        skipped, as is the ``ignore`` value itself, so no value is ``nan``.
    """
    pred, gt, labelled = check_pair(pred, gt, ignore)
    return iou_checked(pred, gt, labelled, ignore)


def mean_iou(pred: np.ndarray, gt: np.ndarray, ignore: int = 0) -> float:
    """Mean of :func:`per_class_iou` over its classes; ``nan`` if there are none.

    Parameters
    ----------
    pred : (H, W) int
        Predicted classes, ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    float
    """
    return mean_or_nan(per_class_iou(pred, gt, ignore).values())
