"""Scoring labelings against ground truth, training class models, and the Table I ablation.

Subpackages in data-flow order: :mod:`~pcseg.evaluation.metrics` (pure metrics on label
maps: confusion and segment matching, accuracy and IoU, boundary F and Hausdorff,
:func:`evaluate`), :mod:`~pcseg.evaluation.report` (one frame's scores as a row, tables
and charts of rows), :mod:`~pcseg.evaluation.training` (label kinds and maps, labeled
frames, per-class Gaussians, model files) and :mod:`~pcseg.evaluation.ablation` (the
seven configurations of the paper's Table I, run and tabulated). ``pcseg eval``,
``pcseg train`` and ``pcseg ablation`` are built on them.

The ablation is not imported here, since it loads the whole labeling pipeline: import
:mod:`pcseg.evaluation.ablation` for it.
"""

from pcseg.evaluation import metrics, report, training
from pcseg.evaluation.metrics import (
    BoundaryF,
    EvaluationResult,
    HausdorffResult,
    SegmentMatching,
    apply_mapping,
    boundary_f_score,
    boundary_map,
    confusion_matrix,
    evaluate,
    hausdorff,
    match_segments,
    mean_iou,
    per_class_iou,
    pixel_accuracy,
)
from pcseg.evaluation.report import mean_row, score_frame
from pcseg.evaluation.training import (
    BUILTIN_MAPS,
    LABEL_KINDS,
    LabeledFrame,
    LabelMap,
    TrainingSummary,
    class_ids,
    label_kind,
    labeled_frames,
    read_label_image,
    read_label_map,
    save_trained_model,
    train,
)

__all__ = [
    # subpackages
    "metrics",
    "report",
    "training",
    # metrics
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
    # report
    "mean_row",
    "score_frame",
    # training
    "BUILTIN_MAPS",
    "LABEL_KINDS",
    "LabelMap",
    "LabeledFrame",
    "TrainingSummary",
    "class_ids",
    "label_kind",
    "labeled_frames",
    "read_label_image",
    "read_label_map",
    "save_trained_model",
    "train",
]
