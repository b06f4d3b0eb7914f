"""Boundary agreement: boundary maps, boundary F-measure and Hausdorff distances.

A boundary pixel is a labelled pixel with a 4-neighbour of another label
(:func:`boundary_map`); ``-1`` (no prediction) and ``ignore`` pixels are never
boundaries. :func:`boundary_f_score` matches predicted and ground-truth boundary pixels
within a tolerance; :func:`hausdorff` measures the distances between them, for the whole
image and per ground-truth class, in pixels and (with the 3D points) in metres.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
from scipy.spatial import cKDTree

from pcseg.errors import InputError
from pcseg.evaluation.metrics._common import (
    as_labels,
    check_int,
    check_pair,
    check_percentile,
    check_points,
    check_tolerance,
    mean_or_nan,
)
from pcseg.evaluation.metrics._json import jsonable

__all__ = ["BoundaryF", "HausdorffResult", "boundary_f_score", "boundary_map", "hausdorff"]


def _bmap(labels: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Boundary pixels of ``labels`` among ``valid`` pixels (4-neighbourhood)."""
    b = np.zeros(labels.shape, bool)
    dh = (labels[:, 1:] != labels[:, :-1]) & valid[:, 1:] & valid[:, :-1]
    b[:, 1:] |= dh
    b[:, :-1] |= dh
    dv = (labels[1:, :] != labels[:-1, :]) & valid[1:, :] & valid[:-1, :]
    b[1:, :] |= dv
    b[:-1, :] |= dv
    return b


def boundary_map(labels: np.ndarray, ignore: int | None = None,
                 mask: np.ndarray | None = None) -> np.ndarray:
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
    labels = as_labels(labels, "labels")
    valid = labels >= 0
    if ignore is not None:
        valid &= labels != check_int("ignore", ignore)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != labels.shape:
            raise InputError(f"mask has shape {mask.shape} but labels has shape "
                             f"{labels.shape}; expected the same (H, W)")
        valid &= mask.astype(bool)
    return _bmap(labels, valid)


def boundaries_checked(pred: np.ndarray, gt: np.ndarray,
                       labelled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pred boundary, gt boundary) (H, W) bool, both restricted to labelled pixels."""
    return _bmap(pred, labelled & (pred >= 0)), _bmap(gt, labelled)


class BoundaryF(NamedTuple):
    """Boundary precision, recall and F-measure (``nan`` where undefined)."""

    precision: float
    recall: float
    f: float


def _dist_to(b: np.ndarray) -> np.ndarray:
    """Euclidean distance (px) of every pixel to the nearest true pixel of ``b``."""
    return cv2.distanceTransform((~b).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def boundary_f_of_maps(bp: np.ndarray, bg: np.ndarray, tol: float) -> BoundaryF:
    """Boundary F of a predicted and a ground-truth boundary map (H, W) bool."""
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


def boundary_f_score(pred: np.ndarray, gt: np.ndarray, tolerance_px: float = 2,
                     ignore: int = 0) -> BoundaryF:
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
    tol = check_tolerance(tolerance_px)
    pred, gt, labelled = check_pair(pred, gt, ignore)
    return boundary_f_of_maps(*boundaries_checked(pred, gt, labelled), tol)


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
    per_class_px: dict[int, float]
    per_class_percentile_px: dict[int, float]
    class_mean_px: float
    class_mean_percentile_px: float
    max_m: float | None = None
    percentile_m: float | None = None
    per_class_m: dict[int, float] | None = None
    per_class_percentile_m: dict[int, float] | None = None
    class_mean_m: float | None = None
    class_mean_percentile_m: float | None = None

    def to_dict(self) -> dict:
        """Plain-Python dict for strict JSON: ``nan`` -> ``None``, ``inf`` -> ``"inf"``."""
        return {k: jsonable(v) for k, v in self.__dict__.items()}


def _directed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from every point of ``a`` (N, d) to the nearest point of ``b`` (M, d)."""
    return cKDTree(b).query(a, k=1)[0]


def _hd(a: np.ndarray, b: np.ndarray, p: float) -> tuple[float, float]:
    """Symmetric (max, percentile) Hausdorff of two point sets, with the empty rules."""
    if len(a) == 0 and len(b) == 0:
        return math.nan, math.nan
    if len(a) == 0 or len(b) == 0:
        return math.inf, math.inf
    dab, dba = _directed(a, b), _directed(b, a)
    return (float(max(dab.max(), dba.max())),
            float(max(np.percentile(dab, p), np.percentile(dba, p))))


def _grouped(coords: np.ndarray, labels: np.ndarray) -> dict[int, np.ndarray]:
    """Split (N, d) coordinates by label: dict label -> (n, d) array."""
    order = np.argsort(labels, kind="stable")
    labels, coords = labels[order], coords[order]
    keys, starts = np.unique(labels, return_index=True)
    ends = np.append(starts[1:], len(labels))
    return {int(k): coords[s:e] for k, s, e in zip(keys, starts, ends)}


def _hausdorff_sets(bp: np.ndarray, bg: np.ndarray, pred: np.ndarray, gt: np.ndarray,
                    classes: np.ndarray,
                    coords_of: Callable[[np.ndarray], tuple[np.ndarray, tuple]], p: float,
                    ) -> tuple[float, float, dict[int, float], dict[int, float]]:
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


def _class_mean(per: dict[int, float]) -> float:
    return mean_or_nan(v for v in per.values() if not math.isnan(v))


def hausdorff_checked(pred: np.ndarray, gt: np.ndarray, labelled: np.ndarray,
                      pts: np.ndarray | None, valid_pts: np.ndarray | None, p: float,
                      bp: np.ndarray | None = None,
                      bg: np.ndarray | None = None) -> HausdorffResult:
    """:func:`hausdorff` on validated maps, reusing boundary maps when given."""
    if bp is None or bg is None:
        bp, bg = boundaries_checked(pred, gt, labelled)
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


def hausdorff(pred: np.ndarray, gt: np.ndarray, points: np.ndarray | None = None,
              ignore: int = 0, percentile: float = 95) -> HausdorffResult:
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
    p = check_percentile(percentile)
    pred, gt, labelled = check_pair(pred, gt, ignore)
    pts = valid = None
    if points is not None:
        pts, valid = check_points(points, pred.shape)
    return hausdorff_checked(pred, gt, labelled, pts, valid, p)

