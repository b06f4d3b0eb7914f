"""Evaluation of a labelling against ground truth: pure functions on label maps.

Modules, in the order a score is computed: :mod:`~pcseg.evaluation.metrics.confusion`
(confusion counts, segment-to-class matching), :mod:`~pcseg.evaluation.metrics.overlap`
(pixel accuracy, IoU), :mod:`~pcseg.evaluation.metrics.boundary` (boundary maps,
boundary F, Hausdorff distances) and :mod:`~pcseg.evaluation.metrics.result` (all of them
for one frame, :func:`evaluate`).

Conventions shared by every function here:

* ``pred`` is an (H, W) integer map of predicted labels; ``-1`` means *no prediction*
  (typically a pixel without valid depth, hence without a 3D point). Labels below ``-1``
  are rejected.
* ``gt`` is an (H, W) integer map of ground-truth classes with an ``ignore`` value
  (default ``0``, "unlabeled" in NYU Depth v2). Pixels with ``gt == ignore`` are excluded
  from every metric: they are neither counted, nor boundaries, nor neighbours that create
  boundaries. The remaining pixels are the *labelled* pixels.
* A labelled pixel with ``pred == -1`` counts as a miss: it lowers accuracy and the IoU
  of its class, and a ground-truth boundary inside a hole has no predicted boundary to
  match it.
* Without matching, predicted labels are read as ground-truth class ids. Use
  :func:`match_segments` and :func:`apply_mapping` (or ``evaluate(..., match=True)``) to
  first map segment ids onto classes.
* Undefined values (an empty set of pixels) are ``nan``; a distance to an empty set is
  ``inf``. Each function says which applies; none of them raises on empty input.

Every input is validated once and bad input raises :class:`pcseg.errors.InputError`
naming what was observed and what was expected.
"""

from pcseg.evaluation.metrics.boundary import (
    BoundaryF,
    HausdorffResult,
    boundary_f_score,
    boundary_map,
    hausdorff,
)
from pcseg.evaluation.metrics.confusion import (
    SegmentMatching,
    apply_mapping,
    confusion_matrix,
    match_segments,
)
from pcseg.evaluation.metrics.overlap import mean_iou, per_class_iou, pixel_accuracy
from pcseg.evaluation.metrics.result import EvaluationResult, evaluate

__all__ = [
    "BoundaryF",
    "EvaluationResult",
    "HausdorffResult",
    "SegmentMatching",
    "apply_mapping",
    "boundary_f_score",
    "boundary_map",
    "confusion_matrix",
    "evaluate",
    "hausdorff",
    "match_segments",
    "mean_iou",
    "per_class_iou",
    "pixel_accuracy",
]
