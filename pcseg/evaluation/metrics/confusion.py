"""Predicted labels against ground-truth classes: confusion counts and segment matching.

:func:`confusion_matrix` counts every (predicted label, ground-truth class) pair;
:func:`match_segments` maps unsupervised segment ids onto classes by maximum overlap
(Hungarian, then majority for the segments left over) and :func:`apply_mapping` relabels
a prediction through that mapping, so that the other metrics can read it as classes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from pcseg.errors import InputError
from pcseg.evaluation.metrics._common import NO_PREDICTION, as_labels, check_int, check_pair

log = logging.getLogger(__name__)

__all__ = ["SegmentMatching", "apply_mapping", "confusion_matrix", "match_segments"]


def confusion_matrix(pred: np.ndarray, gt: np.ndarray, n_pred: int | None = None,
                     n_gt: int | None = None, ignore: int = 0) -> np.ndarray:
    """Pixel counts of every (predicted label, ground-truth class) pair.

    Parameters
    ----------
    pred : (H, W) int
        Predicted labels, ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` marks unlabeled pixels.
    n_pred : int, optional
        Number of rows; default ``max(pred) + 1`` (0 if ``pred`` has no label >= 0).
    n_gt : int, optional
        Number of columns; default ``max(gt[gt != ignore]) + 1``.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    counts : (n_pred, n_gt) int64
        ``counts[i, j]`` is the number of labelled pixels with ``pred == i`` and
        ``gt == j``. Pixels with ``gt == ignore`` or ``pred == -1`` are not counted, so
        ``counts.sum()`` is the number of labelled pixels that have a prediction. The
        column ``ignore`` (when inside the matrix) is all zero.

    Raises
    ------
    InputError
        Shapes differ, labels out of range, or ``n_pred``/``n_gt`` too small.
    """
    pred, gt, labelled = check_pair(pred, gt, ignore)
    max_pred = int(pred.max()) if pred.size else -1
    gt_lab = gt[labelled]
    max_gt = int(gt_lab.max()) if gt_lab.size else -1
    if n_pred is None:
        n_pred = max_pred + 1
    n_pred = check_int("n_pred", n_pred)
    if n_pred <= max_pred:
        raise InputError(f"pred has label {max_pred}; expected labels < n_pred = {n_pred}")
    if n_gt is None:
        n_gt = max_gt + 1
    n_gt = check_int("n_gt", n_gt)
    if n_gt <= max_gt:
        raise InputError(f"gt has class {max_gt}; expected classes < n_gt = {n_gt}")
    m = labelled & (pred >= 0)
    idx = pred[m] * n_gt + gt[m]
    return np.bincount(idx, minlength=n_pred * n_gt).reshape(n_pred, n_gt)


@dataclass
class SegmentMatching:
    """How predicted segments were mapped onto ground-truth classes.

    Attributes
    ----------
    mapping : dict of int to int
        Predicted label -> ground-truth class, for every label that covers at least one
        labelled pixel.
    segments : (S,) int64
        Predicted labels that cover labelled pixels, sorted; the rows of ``overlap``.
    classes : (C,) int64
        Ground-truth classes present among labelled pixels, sorted; the columns.
    overlap : (S, C) int64
        Pixel counts: ``overlap[i, j]`` is the number of labelled pixels with
        ``pred == segments[i]`` and ``gt == classes[j]``.
    hungarian : list of int
        Labels assigned one-to-one by the Hungarian algorithm (maximum total overlap).
    majority : list of int
        Labels assigned to the class they overlap most (ties: the smallest class id):
        segments left over when there are more segments than classes, and segments whose
        Hungarian partner had zero overlap. Several labels may map to one class.
    unmapped : list of int
        Labels (>= 0) present in ``pred`` only on ignored pixels; not in ``mapping``, and
        :func:`apply_mapping` turns them into ``-1``.
    """

    mapping: dict[int, int]
    segments: np.ndarray
    classes: np.ndarray
    overlap: np.ndarray
    hungarian: list[int]
    majority: list[int]
    unmapped: list[int] = field(default_factory=list)

    def to_dict(self, include_overlap: bool = True) -> dict:
        """Plain-Python dict for JSON (``overlap`` as nested lists unless excluded)."""
        d = {"mapping": {int(k): int(v) for k, v in self.mapping.items()},
             "segments": self.segments.tolist(), "classes": self.classes.tolist(),
             "hungarian": [int(v) for v in self.hungarian],
             "majority": [int(v) for v in self.majority],
             "unmapped": [int(v) for v in self.unmapped]}
        if include_overlap:
            d["overlap"] = self.overlap.tolist()
        return d


def match_checked(pred: np.ndarray, gt: np.ndarray, labelled: np.ndarray) -> SegmentMatching:
    """:func:`match_segments` on maps already validated by ``check_pair``."""
    m = labelled & (pred >= 0)
    segments, si = np.unique(pred[m], return_inverse=True)
    classes, ci = np.unique(gt[m], return_inverse=True)
    n_s, n_c = len(segments), len(classes)
    overlap = np.bincount(si.ravel() * n_c + ci.ravel(),
                          minlength=n_s * n_c).reshape(n_s, n_c).astype(np.int64)
    mapping, hungarian, majority = {}, [], []
    if n_s and n_c:
        rows, cols = linear_sum_assignment(overlap, maximize=True)
        assigned = np.zeros(n_s, bool)
        for r, c in zip(rows, cols):
            if overlap[r, c] > 0:
                assigned[r] = True
                mapping[int(segments[r])] = int(classes[c])
                hungarian.append(int(segments[r]))
        best = overlap.argmax(axis=1)
        for r in np.flatnonzero(~assigned):
            mapping[int(segments[r])] = int(classes[best[r]])
            majority.append(int(segments[r]))
    present = np.unique(pred[pred >= 0])
    unmapped = [int(v) for v in np.setdiff1d(present, segments)]
    log.debug("matched %d segments onto %d classes: %d Hungarian, %d majority, %d unmapped",
              n_s, n_c, len(hungarian), len(majority), len(unmapped))
    return SegmentMatching(mapping, segments, classes, overlap,
                           sorted(hungarian), sorted(majority), unmapped)


def match_segments(pred: np.ndarray, gt: np.ndarray, ignore: int = 0) -> SegmentMatching:
    """Map predicted segment labels onto ground-truth classes by maximum overlap.

    The overlap matrix (pixel counts of each segment against each class, labelled pixels
    only) is solved with the Hungarian algorithm
    (:func:`scipy.optimize.linear_sum_assignment`, maximising total overlap), which pairs
    ``min(S, C)`` segments with distinct classes. A pair with zero overlap is dropped.
    Every segment left without a partner (more segments than classes, or a dropped pair)
    is mapped to its majority class instead, so the mapping is many-to-one.

    Parameters
    ----------
    pred : (H, W) int
        Predicted segment labels, ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` marks unlabeled pixels.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    SegmentMatching
        ``mapping``, ``overlap`` (with its ``segments`` rows and ``classes`` columns),
        and which labels were assigned by ``hungarian`` vs ``majority``.
    """
    pred, gt, labelled = check_pair(pred, gt, ignore)
    return match_checked(pred, gt, labelled)


def apply_mapping(pred: np.ndarray, mapping: dict[int, int] | SegmentMatching) -> np.ndarray:
    """Relabel a prediction through a mapping.

    Parameters
    ----------
    pred : (H, W) int
        Predicted labels, ``-1`` for no prediction.
    mapping : dict of int to int, or SegmentMatching
        Label -> new label. New labels must be >= -1.

    Returns
    -------
    mapped : (H, W) int64
        ``mapping[pred]``; ``-1`` where ``pred`` is ``-1`` or its label is not a key of
        ``mapping``.
    """
    if isinstance(mapping, SegmentMatching):
        mapping = mapping.mapping
    if not isinstance(mapping, dict):
        raise InputError(f"mapping is a {type(mapping).__name__}; "
                         f"expected a dict of label -> class or a SegmentMatching")
    pred = as_labels(pred, "pred")
    keys = np.array([check_int("mapping key", k) for k in mapping], dtype=np.int64)
    vals = np.array([check_int(f"mapping[{k}]", v) for k, v in mapping.items()],
                    dtype=np.int64)
    if vals.size and vals.min() < NO_PREDICTION:
        raise InputError(f"mapping has target {int(vals.min())}; expected labels >= 0 "
                         f"or {NO_PREDICTION}")
    out = np.full(pred.shape, NO_PREDICTION, dtype=np.int64)
    if not keys.size:
        return out
    order = np.argsort(keys)
    keys, vals = keys[order], vals[order]
    idx = np.clip(np.searchsorted(keys, pred), 0, len(keys) - 1)
    hit = (keys[idx] == pred) & (pred >= 0)
    out[hit] = vals[idx[hit]]
    return out
