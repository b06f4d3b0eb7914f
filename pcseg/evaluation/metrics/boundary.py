"""Evaluation of a labelling against ground truth: pure functions on label maps.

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

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from pcseg.errors import InputError

log = logging.getLogger(__name__)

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

NO_PREDICTION = -1


# --------------------------------------------------------------------------- validation

def _labels(a, name):
    """(H, W) int64 view of a label map, or :class:`InputError`."""
    a = np.asarray(a)
    if a.ndim != 2:
        raise InputError(f"{name} has shape {a.shape}; expected an (H, W) label map")
    if a.dtype == bool:
        a = a.astype(np.int64)
    if not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"{name} has dtype {a.dtype}; expected integer labels "
                         f"(convert with .astype(int) if the values are whole numbers)")
    return a.astype(np.int64, copy=False)


def _check_int(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} is {value!r}; expected an integer")
    return int(value)


def _pair(pred, gt, ignore):
    """Validate a (pred, gt) pair; return int64 maps and the labelled-pixel mask."""
    ignore = _check_int("ignore", ignore)
    pred = _labels(pred, "pred")
    gt = _labels(gt, "gt")
    if pred.shape != gt.shape:
        raise InputError(f"pred has shape {pred.shape} but gt has shape {gt.shape}; "
                         f"expected both (H, W) maps to have the same shape")
    if pred.size:
        lo = int(pred.min())
        if lo < NO_PREDICTION:
            raise InputError(f"pred has label {lo}; expected labels >= 0, "
                             f"or {NO_PREDICTION} for no prediction")
    labelled = gt != ignore
    if gt.size:
        neg = gt[labelled & (gt < 0)]
        if neg.size:
            raise InputError(f"gt has class {int(neg[0])}; expected classes >= 0 "
                             f"or the ignore value {ignore}")
    return pred, gt, labelled


def _check_points(points, shape):
    """Validate an (H, W, 3) point map; return it and the mask of valid points."""
    pts = np.asarray(points)
    if pts.shape != (*shape, 3):
        raise InputError(f"points has shape {pts.shape}; expected (H, W, 3) = "
                         f"{(*shape, 3)} to match the label maps")
    if not np.issubdtype(pts.dtype, np.number) or np.issubdtype(pts.dtype, np.complexfloating):
        raise InputError(f"points has dtype {pts.dtype}; expected real coordinates in metres")
    pts = pts.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(pts).all(axis=2) & (pts[..., 2] > 0)
    return pts, valid


def _check_percentile(percentile):
    try:
        p = float(percentile)
    except (TypeError, ValueError):
        p = math.nan
    if not 0.0 <= p <= 100.0:
        raise InputError(f"percentile is {percentile!r}; expected a number in [0, 100]")
    return p


def _check_tolerance(tolerance_px):
    try:
        t = float(tolerance_px)
    except (TypeError, ValueError):
        t = math.nan
    if not (math.isfinite(t) and t >= 0):
        raise InputError(f"tolerance_px is {tolerance_px!r}; expected a finite number >= 0")
    return t


# --------------------------------------------------------------------------- JSON helper

def _jsonable(x, include_overlap=True):
    """Plain-Python, strictly JSON-valid copy: nan -> None, +-inf -> "inf"/"-inf"."""
    if isinstance(x, SegmentMatching):
        return x.to_dict(include_overlap=include_overlap)
    if hasattr(x, "to_dict"):
        return x.to_dict()
    if isinstance(x, tuple) and hasattr(x, "_asdict"):
        return {k: _jsonable(v, include_overlap) for k, v in x._asdict().items()}
    if isinstance(x, dict):
        return {(int(k) if isinstance(k, (np.integer,)) else k): _jsonable(v, include_overlap)
                for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist(), include_overlap)
    if isinstance(x, (list, tuple)):
        return [_jsonable(v, include_overlap) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    return x


# --------------------------------------------------------------------------- confusion

def confusion_matrix(pred, gt, n_pred=None, n_gt=None, ignore=0):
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
    pred, gt, labelled = _pair(pred, gt, ignore)
    max_pred = int(pred.max()) if pred.size else -1
    gt_lab = gt[labelled]
    max_gt = int(gt_lab.max()) if gt_lab.size else -1
    if n_pred is None:
        n_pred = max_pred + 1
    n_pred = _check_int("n_pred", n_pred)
    if n_pred <= max_pred:
        raise InputError(f"pred has label {max_pred}; expected labels < n_pred = {n_pred}")
    if n_gt is None:
        n_gt = max_gt + 1
    n_gt = _check_int("n_gt", n_gt)
    if n_gt <= max_gt:
        raise InputError(f"gt has class {max_gt}; expected classes < n_gt = {n_gt}")
    m = labelled & (pred >= 0)
    idx = pred[m] * n_gt + gt[m]
    return np.bincount(idx, minlength=n_pred * n_gt).reshape(n_pred, n_gt)


# --------------------------------------------------------------------------- matching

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

    mapping: dict
    segments: np.ndarray
    classes: np.ndarray
    overlap: np.ndarray
    hungarian: list
    majority: list
    unmapped: list = field(default_factory=list)

    def to_dict(self, include_overlap=True):
        """Plain-Python dict for JSON (``overlap`` as nested lists unless excluded)."""
        d = {"mapping": {int(k): int(v) for k, v in self.mapping.items()},
             "segments": self.segments.tolist(), "classes": self.classes.tolist(),
             "hungarian": [int(v) for v in self.hungarian],
             "majority": [int(v) for v in self.majority],
             "unmapped": [int(v) for v in self.unmapped]}
        if include_overlap:
            d["overlap"] = self.overlap.tolist()
        return d


def _match(pred, gt, labelled):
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


def match_segments(pred, gt, ignore=0):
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
    pred, gt, labelled = _pair(pred, gt, ignore)
    return _match(pred, gt, labelled)


def apply_mapping(pred, mapping):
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
    pred = _labels(pred, "pred")
    keys = np.array([_check_int("mapping key", k) for k in mapping], dtype=np.int64)
    vals = np.array([_check_int(f"mapping[{k}]", v) for k, v in mapping.items()],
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


# --------------------------------------------------------------------------- region metrics

def _accuracy(pred, gt, labelled):
    n = int(labelled.sum())
    if n == 0:
        return math.nan
    return float(((pred == gt) & labelled).sum() / n)


def _iou(pred, gt, labelled, ignore):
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


def pixel_accuracy(pred, gt, ignore=0):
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
    pred, gt, labelled = _pair(pred, gt, ignore)
    return _accuracy(pred, gt, labelled)


def per_class_iou(pred, gt, ignore=0):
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
    pred, gt, labelled = _pair(pred, gt, ignore)
    return _iou(pred, gt, labelled, ignore)


def _mean(values):
    values = list(values)
    return float(np.mean(values)) if values else math.nan


def mean_iou(pred, gt, ignore=0):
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
    return _mean(per_class_iou(pred, gt, ignore).values())


# --------------------------------------------------------------------------- boundaries

def _bmap(labels, valid):
    """Boundary pixels of ``labels`` among ``valid`` pixels (4-neighbourhood)."""
    b = np.zeros(labels.shape, bool)
    dh = (labels[:, 1:] != labels[:, :-1]) & valid[:, 1:] & valid[:, :-1]
    b[:, 1:] |= dh
    b[:, :-1] |= dh
    dv = (labels[1:, :] != labels[:-1, :]) & valid[1:, :] & valid[:-1, :]
    b[1:, :] |= dv
    b[:-1, :] |= dv
    return b


def boundary_map(labels, ignore=None, mask=None):
    """Pixels that have a 4-neighbour with a different label.

    Only *valid* pixels take part: a pixel is valid if its label is >= 0, differs from
    ``ignore`` and ``mask`` is true there. A valid pixel is a boundary pixel if one of its
    4 neighbours is valid and has a different label. Invalid pixels are never boundary
    pixels and do not make their neighbours boundary pixels (a hole or an unlabeled strip
    carries no boundary information). Both sides of a label change are marked, so each
    region's boundary is its inner boundary. The image border is not a boundary.

    Parameters
    ----------
    labels : (H, W) int
        Label map; negative labels (``-1``, no prediction) are invalid.
    ignore : int, optional
        A further invalid value (the ground truth's unlabeled value).
    mask : (H, W) bool, optional
        Pixels allowed to take part (e.g. ``gt != ignore`` for a prediction).

    Returns
    -------
    (H, W) bool
    """
    labels = _labels(labels, "labels")
    valid = labels >= 0
    if ignore is not None:
        valid &= labels != _check_int("ignore", ignore)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != labels.shape:
            raise InputError(f"mask has shape {mask.shape} but labels has shape "
                             f"{labels.shape}; expected the same (H, W)")
        valid &= mask.astype(bool)
    return _bmap(labels, valid)


def _boundaries(pred, gt, labelled):
    """(pred boundary, gt boundary), both restricted to labelled pixels."""
    return _bmap(pred, labelled & (pred >= 0)), _bmap(gt, labelled)


class BoundaryF(NamedTuple):
    """Boundary precision, recall and F-measure (``nan`` where undefined)."""

    precision: float
    recall: float
    f: float


def _dist_to(b):
    """Euclidean distance (px) of every pixel to the nearest true pixel of ``b``."""
    return cv2.distanceTransform((~b).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def _boundary_f(bp, bg, tol):
    n_p, n_g = int(bp.sum()), int(bg.sum())
    if n_p == 0 and n_g == 0:
        return BoundaryF(math.nan, math.nan, math.nan)
    eps = 1e-6
    precision = float((_dist_to(bg)[bp] <= tol + eps).mean()) if n_p and n_g else (
        0.0 if n_p else math.nan)
    recall = float((_dist_to(bp)[bg] <= tol + eps).mean()) if n_p and n_g else (
        0.0 if n_g else math.nan)
    if n_p == 0 or n_g == 0:
        return BoundaryF(precision, recall, 0.0)
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return BoundaryF(precision, recall, float(f))


def boundary_f_score(pred, gt, tolerance_px=2, ignore=0):
    """Boundary precision / recall / F-measure with a distance tolerance.

    Boundaries are :func:`boundary_map` of ``pred`` (``-1`` invalid) and of ``gt``
    (``ignore`` invalid), both restricted to labelled pixels. A predicted boundary pixel
    is correct if a ground-truth boundary pixel lies within ``tolerance_px`` (Euclidean
    distance between pixel centres, from a distance transform); recall is the same the
    other way round. Matching is not one-to-one (unlike the BSDS benchmark).

    Parameters
    ----------
    pred : (H, W) int
        Predicted classes (or segments), ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded.
    tolerance_px : float
        Largest distance in pixels at which boundary pixels still match.
    ignore : int
        Ground-truth value of unlabeled pixels.

    Returns
    -------
    BoundaryF
        ``(precision, recall, f)``. With no predicted boundary, precision is ``nan`` and
        recall and ``f`` are 0; with no ground-truth boundary, recall is ``nan`` and
        precision and ``f`` are 0; with neither, all three are ``nan``.
    """
    tol = _check_tolerance(tolerance_px)
    pred, gt, labelled = _pair(pred, gt, ignore)
    return _boundary_f(*_boundaries(pred, gt, labelled), tol)


# --------------------------------------------------------------------------- Hausdorff

@dataclass
class HausdorffResult:
    """Hausdorff distances between predicted and ground-truth boundaries.

    See :func:`hausdorff` for the definitions. ``*_px`` are in pixels; ``*_m`` are in
    metres and are ``None`` when no points were given. Per-class dicts have one entry per
    ground-truth class present among labelled pixels.

    Attributes
    ----------
    percentile : float
        The ``p`` of the percentile distances.
    max_px, percentile_px : float
        Image-level symmetric Hausdorff distance and its percentile variant.
    per_class_px, per_class_percentile_px : dict of int to float
        Class -> symmetric Hausdorff (percentile) distance between the boundary of the
        predicted region of that class and the boundary of its ground-truth region.
    class_mean_px, class_mean_percentile_px : float
        Mean over classes of the per-class values (the headline is ``class_mean_px``);
        ``nan`` entries are skipped, an ``inf`` entry makes the mean ``inf``.
    max_m, percentile_m : float or None
        The image-level distances in metres.
    per_class_m, per_class_percentile_m : dict of int to float, or None
        The per-class distances in metres.
    class_mean_m, class_mean_percentile_m : float or None
        Their means over classes.
    """

    percentile: float
    max_px: float
    percentile_px: float
    per_class_px: dict
    per_class_percentile_px: dict
    class_mean_px: float
    class_mean_percentile_px: float
    max_m: float | None = None
    percentile_m: float | None = None
    per_class_m: dict | None = None
    per_class_percentile_m: dict | None = None
    class_mean_m: float | None = None
    class_mean_percentile_m: float | None = None

    def to_dict(self):
        """Plain-Python dict for strict JSON: ``nan`` -> ``None``, ``inf`` -> ``"inf"``."""
        return {k: _jsonable(v) for k, v in self.__dict__.items()}


def _directed(a, b):
    """Distance from every point of ``a`` (N, d) to the nearest point of ``b`` (M, d)."""
    return cKDTree(b).query(a, k=1)[0]


def _hd(a, b, p):
    """Symmetric (max, percentile) Hausdorff of two point sets, with the empty rules."""
    if len(a) == 0 and len(b) == 0:
        return math.nan, math.nan
    if len(a) == 0 or len(b) == 0:
        return math.inf, math.inf
    dab, dba = _directed(a, b), _directed(b, a)
    return (float(max(dab.max(), dba.max())),
            float(max(np.percentile(dab, p), np.percentile(dba, p))))


def _grouped(coords, labels):
    """Split (N, d) coordinates by label: dict label -> (n, d) array."""
    order = np.argsort(labels, kind="stable")
    labels, coords = labels[order], coords[order]
    keys, starts = np.unique(labels, return_index=True)
    ends = np.append(starts[1:], len(labels))
    return {int(k): coords[s:e] for k, s, e in zip(keys, starts, ends)}


def _hausdorff_sets(bp, bg, pred, gt, classes, coords_of, p):
    """Image-level and per-class distances for one metric space.

    ``coords_of(mask)`` returns (coordinates (N, d), label-map indices) of the pixels of
    ``mask`` that take part (for metres: those with a valid point).
    """
    ca, ia = coords_of(bp)
    cb, ib = coords_of(bg)
    hmax, hp = _hd(ca, cb, p)
    pa = _grouped(ca, pred[ia])
    gb = _grouped(cb, gt[ib])
    empty = np.empty((0, ca.shape[1]))
    per_max, per_p = {}, {}
    for c in classes:
        c = int(c)
        per_max[c], per_p[c] = _hd(pa.get(c, empty), gb.get(c, empty), p)
    return hmax, hp, per_max, per_p


def _class_mean(per):
    return _mean(v for v in per.values() if not math.isnan(v))


def _hausdorff(pred, gt, labelled, pts, valid_pts, p, bp=None, bg=None):
    if bp is None or bg is None:
        bp, bg = _boundaries(pred, gt, labelled)
    classes = np.unique(gt[labelled])

    def px(mask):
        idx = np.nonzero(mask)
        return np.column_stack(idx).astype(np.float64), idx

    hmax, hp, per_max, per_p = _hausdorff_sets(bp, bg, pred, gt, classes, px, p)
    res = HausdorffResult(p, hmax, hp, per_max, per_p, _class_mean(per_max),
                          _class_mean(per_p))
    if pts is not None:
        def metres(mask):
            idx = np.nonzero(mask & valid_pts)
            return pts[idx], idx

        mmax, mp, per_mmax, per_mp = _hausdorff_sets(bp, bg, pred, gt, classes, metres, p)
        res.max_m, res.percentile_m = mmax, mp
        res.per_class_m, res.per_class_percentile_m = per_mmax, per_mp
        res.class_mean_m = _class_mean(per_mmax)
        res.class_mean_percentile_m = _class_mean(per_mp)
    return res


def hausdorff(pred, gt, points=None, ignore=0, percentile=95):
    r"""Hausdorff distances between predicted and ground-truth class boundaries.

    Definitions. Let :math:`\partial P` and :math:`\partial G` be the boundary pixels of
    ``pred`` and ``gt`` (:func:`boundary_map`, restricted to labelled pixels; ``-1`` and
    ``ignore`` pixels are never boundaries). For pixel sets ``A``, ``B`` and a distance
    ``d`` (Euclidean between pixel centres in pixels, or between the pixels' 3D points in
    metres):

    * directed distance  ``h(A, B) = max_{a in A} min_{b in B} d(a, b)``;
    * directed percentile ``h_p(A, B)`` = the ``p``-th percentile (numpy's linear
      interpolation) of ``{min_{b in B} d(a, b) : a in A}``;
    * symmetric ``H(A, B) = max(h(A, B), h(B, A))`` and
      ``H_p(A, B) = max(h_p(A, B), h_p(B, A))``.

    Image level: ``max = H(dP, dG)`` and ``percentile = H_p(dP, dG)``.

    Per class (the paper's criterion, "Hausdorff distance between each predicted
    segment's boundary and its ground-truth class boundary"): for each class ``c``
    present among labelled ground-truth pixels, ``A_c = {x in dP : pred[x] = c}`` (the
    inner boundary of the predicted region of ``c``) and ``B_c = {x in dG : gt[x] = c}``
    (the inner boundary of the ground-truth region of ``c``); the per-class values are
    ``H(A_c, B_c)`` and ``H_p(A_c, B_c)``, and the headline ``class_mean_px`` is their
    mean over classes. ``pred`` must already hold ground-truth classes: map segments with
    :func:`match_segments` / :func:`apply_mapping` first (``evaluate`` does).

    Empty sets: if both sets are empty (e.g. a class filling the whole labelled area,
    predicted as such) the distance is ``nan`` and class means skip it; if exactly one
    is empty (e.g. a class never predicted) it is ``inf``, and then the class mean is
    ``inf`` too.

    Metres: with ``points``, boundary pixels whose point is invalid (any coordinate
    non-finite, or ``z <= 0``) are dropped from both sets, then the same definitions are
    applied with 3D Euclidean distances (the empty-set rules apply after dropping).

    Parameters
    ----------
    pred : (H, W) int
        Predicted classes, ``-1`` for no prediction.
    gt : (H, W) int
        Ground-truth classes; ``ignore`` pixels are excluded.
    points : (H, W, 3) float, optional
        Camera-frame 3D point of every pixel, in metres.
    ignore : int
        Ground-truth value of unlabeled pixels.
    percentile : float
        ``p`` in [0, 100] of the percentile distances.

    Returns
    -------
    HausdorffResult
        Fields ``*_px`` always, ``*_m`` when ``points`` is given (else ``None``).
    """
    p = _check_percentile(percentile)
    pred, gt, labelled = _pair(pred, gt, ignore)
    pts = valid = None
    if points is not None:
        pts, valid = _check_points(points, pred.shape)
    return _hausdorff(pred, gt, labelled, pts, valid, p)


# --------------------------------------------------------------------------- evaluate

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
    per_class_iou: dict
    mean_iou: float
    tolerance_px: float
    boundary: BoundaryF
    hausdorff: HausdorffResult
    matching: SegmentMatching | None = None

    def to_dict(self, include_overlap=True):
        """Plain-Python nested dict for strict JSON.

        ``nan`` becomes ``None`` and ``inf`` becomes the string ``"inf"`` (so
        ``json.dumps(..., allow_nan=False)`` succeeds); the attributes keep the floats.
        ``include_overlap=False`` leaves the (segments x classes) overlap matrix out.
        """
        return {k: _jsonable(v, include_overlap) for k, v in self.__dict__.items()}


def evaluate(pred, gt, points=None, ignore=0, match=True, tolerance_px=2, percentile=95):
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
    tol = _check_tolerance(tolerance_px)
    p = _check_percentile(percentile)
    pred, gt, labelled = _pair(pred, gt, ignore)
    ignore = int(ignore)
    pts = valid = None
    if points is not None:
        pts, valid = _check_points(points, pred.shape)
    matching = None
    if match:
        matching = _match(pred, gt, labelled)
        pred = apply_mapping(pred, matching)
    n_lab = int(labelled.sum())
    n_pred = int((labelled & (pred >= 0)).sum())
    ious = _iou(pred, gt, labelled, ignore)
    bp, bg = _boundaries(pred, gt, labelled)
    res = EvaluationResult(
        ignore=ignore, n_labelled_px=n_lab, n_predicted_px=n_pred,
        coverage=n_pred / n_lab if n_lab else math.nan,
        pixel_accuracy=_accuracy(pred, gt, labelled),
        per_class_iou=ious, mean_iou=_mean(ious.values()),
        tolerance_px=tol, boundary=_boundary_f(bp, bg, tol),
        hausdorff=_hausdorff(pred, gt, labelled, pts, valid, p, bp, bg),
        matching=matching)
    log.debug("evaluated %dx%d frame in %.3f s: accuracy %.4f, mIoU %.4f",
              pred.shape[1], pred.shape[0], time.perf_counter() - t0,
              res.pixel_accuracy, res.mean_iou)
    return res
