"""Input checks shared by the metrics: label maps, point maps, parameters.

Every metric validates its inputs once with these and raises
:class:`pcseg.errors.InputError` naming what was observed and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from pcseg.errors import InputError

#: Label of a pixel without prediction (no valid depth, hence no 3D point).
NO_PREDICTION = -1


def as_labels(a: object, name: str) -> np.ndarray:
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


def check_int(name: str, value: object) -> int:
    """``value`` as an int, or :class:`InputError` (bools are not integers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name} is {value!r}; expected an integer")
    return int(value)


def check_pair(pred: object, gt: object,
               ignore: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate a (pred, gt) pair.

    Returns
    -------
    pred, gt : (H, W) int64
    labelled : (H, W) bool
        ``gt != ignore``.
    """
    ignore = check_int("ignore", ignore)
    pred = as_labels(pred, "pred")
    gt = as_labels(gt, "gt")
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


def check_points(points: object, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Validate an (H, W, 3) point map.

    Returns
    -------
    points : (H, W, 3) float64
    valid : (H, W) bool
        Finite points with ``z > 0``.
    """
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


def check_percentile(percentile: object) -> float:
    """``percentile`` as a float in [0, 100], or :class:`InputError`."""
    try:
        p = float(percentile)
    except (TypeError, ValueError):
        p = math.nan
    if not 0.0 <= p <= 100.0:
        raise InputError(f"percentile is {percentile!r}; expected a number in [0, 100]")
    return p


def check_tolerance(tolerance_px: object) -> float:
    """``tolerance_px`` as a finite float >= 0, or :class:`InputError`."""
    try:
        t = float(tolerance_px)
    except (TypeError, ValueError):
        t = math.nan
    if not (math.isfinite(t) and t >= 0):
        raise InputError(f"tolerance_px is {tolerance_px!r}; expected a finite number >= 0")
    return t


def mean_or_nan(values: Iterable[float]) -> float:
    """Mean of the values; ``nan`` when there are none."""
    values = list(values)
    return float(np.mean(values)) if values else math.nan
