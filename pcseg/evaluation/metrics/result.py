"""Every metric of one frame at once: :class:`EvaluationResult` and :func:`evaluate`.

The maps are validated once, segments optionally matched onto classes
(:mod:`pcseg.evaluation.metrics.confusion`), then accuracy and IoU
(:mod:`~pcseg.evaluation.metrics.overlap`), boundary F and Hausdorff distances
(:mod:`~pcseg.evaluation.metrics.boundary`) are computed on the same boundary maps.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from pcseg.evaluation.metrics._common import (
    check_pair,
    check_percentile,
    check_points,
    check_tolerance,
    mean_or_nan,
)
from pcseg.evaluation.metrics._json import jsonable
from pcseg.evaluation.metrics.boundary import (
    BoundaryF,
    HausdorffResult,
    boundaries_checked,
    boundary_f_of_maps,
    hausdorff_checked,
)
from pcseg.evaluation.metrics.confusion import SegmentMatching, apply_mapping, match_checked
from pcseg.evaluation.metrics.overlap import accuracy_checked, iou_checked

log = logging.getLogger(__name__)

__all__ = ["EvaluationResult", "evaluate"]


@dataclass
class EvaluationResult:
    """Every metric of one frame; see :func:`evaluate`.

    Attributes
    ----------
    ignore : int
        Ground-truth value of unlabeled pixels.
    n_labelled_px : int
        Pixels with ``gt != ignore``.
    n_predicted_px : int
        Labelled pixels with a prediction (``pred != -1`` after mapping).
    coverage : float
        ``n_predicted_px / n_labelled_px`` (``nan`` if nothing is labelled).
    pixel_accuracy : float
    per_class_iou : dict of int to float
    mean_iou : float
    tolerance_px : float
        Tolerance of the boundary score.
    boundary : BoundaryF
        Boundary ``(precision, recall, f)``.
    hausdorff : HausdorffResult
    matching : SegmentMatching or None
        The segment-to-class matching, when ``match=True``.
    """

    ignore: int
    n_labelled_px: int
    n_predicted_px: int
    coverage: float
    pixel_accuracy: float
    per_class_iou: dict[int, float]
    mean_iou: float
    tolerance_px: float
    boundary: BoundaryF
    hausdorff: HausdorffResult
    matching: SegmentMatching | None = None

    def to_dict(self, include_overlap: bool = True) -> dict:
        """Plain-Python nested dict for strict JSON.

        ``nan`` becomes ``None`` and ``inf`` becomes the string ``"inf"`` (so
        ``json.dumps(..., allow_nan=False)`` succeeds); the attributes keep the floats.
        ``include_overlap=False`` leaves the (segments x classes) overlap matrix out.
        """
        return {k: jsonable(v, include_overlap) for k, v in self.__dict__.items()}


def evaluate(pred: np.ndarray, gt: np.ndarray, points: np.ndarray | None = None,
             ignore: int = 0, match: bool = True, tolerance_px: float = 2,
             percentile: float = 95) -> EvaluationResult:
    """All metrics of one labelled frame against its ground truth.

    With ``match=True`` the predicted labels are first mapped onto ground-truth classes
    with :func:`match_segments` and :func:`apply_mapping`, and every metric is computed
    on the mapped prediction (so boundaries between two segments mapped to one class
    disappear). With ``match=False`` the predicted labels are taken as class ids.

    Parameters
    ----------
    pred : (H, W) int
        Predicted labels (segments or classes), ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded everywhere.
    points : (H, W, 3) float, optional
        3D point of every pixel in metres, for the metric Hausdorff distances.
    ignore : int
        Ground-truth value of unlabeled pixels.
    match : bool
        Map segments onto classes first.
    tolerance_px : float
        Tolerance of :func:`boundary_f_score`.
    percentile : float
        ``p`` of the percentile Hausdorff distances, in [0, 100].

    Returns
    -------
    EvaluationResult
        Accuracy, IoU, boundary F, Hausdorff and the matching; ``to_dict()`` for JSON.
    """
    t0 = time.perf_counter()
    tol = check_tolerance(tolerance_px)
    p = check_percentile(percentile)
    pred, gt, labelled = check_pair(pred, gt, ignore)
    ignore = int(ignore)
    pts = valid = None
    if points is not None:
        pts, valid = check_points(points, pred.shape)
    matching = None
    if match:
        matching = match_checked(pred, gt, labelled)
        pred = apply_mapping(pred, matching)
    n_lab = int(labelled.sum())
    n_pred = int((labelled & (pred >= 0)).sum())
    ious = iou_checked(pred, gt, labelled, ignore)
    bp, bg = boundaries_checked(pred, gt, labelled)
    res = EvaluationResult(
        ignore=ignore, n_labelled_px=n_lab, n_predicted_px=n_pred,
        coverage=n_pred / n_lab if n_lab else math.nan,
        pixel_accuracy=accuracy_checked(pred, gt, labelled),
        per_class_iou=ious, mean_iou=mean_or_nan(ious.values()),
        tolerance_px=tol, boundary=boundary_f_of_maps(bp, bg, tol),
        hausdorff=hausdorff_checked(pred, gt, labelled, pts, valid, p, bp, bg),
        matching=matching)
    log.debug("evaluated %dx%d frame in %.3f s: accuracy %.4f, mIoU %.4f",
              pred.shape[1], pred.shape[0], time.perf_counter() - t0,
              res.pixel_accuracy, res.mean_iou)
    return res
