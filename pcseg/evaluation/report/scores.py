"""One frame's scores as a flat row of numbers, and the means of such rows.

:func:`score_frame` wraps :func:`pcseg.evaluation.metrics.evaluate` into one row per
frame; :func:`mean_row` averages rows; :func:`per_class_rows` averages the per-class
columns. :data:`COLUMNS` names the columns in table order.

Hausdorff columns (the paper's criterion, :func:`pcseg.evaluation.metrics.hausdorff`): per
ground-truth class, the symmetric distance between the boundary of the predicted region of
that class and the boundary of its ground-truth region, averaged over the classes present.

- ``h95_px``: 95th-percentile variant, pixels (the headline);
- ``hmax_px``: the maximum (classic Hausdorff), pixels;
- ``h95_image_px``: 95th percentile between *all* predicted and all ground-truth
  boundaries, no class split;
- ``h95_m``: ``h95_px`` measured on the 3D points, metres.

A class that is present in the ground truth but never predicted (after matching) has an
infinite distance (so has, rarely, a class predicted over the whole labeled area, whose
predicted region has no boundary); it is counted at the largest possible distance instead
-- the image diagonal in pixels, the diagonal of the frame's 3D bounding box in metres --
and counted in ``missed_classes``, so one missed class does not turn a table into ``inf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from pcseg.evaluation.metrics import evaluate

__all__ = ["COLUMNS", "class_name", "mean_row", "per_class_rows", "score_frame"]

#: Class names by class id: a sequence indexed by id, or a dict of id -> name.
ClassNames = Sequence[str] | Mapping[int, str]

#: Columns of :func:`score_frame` rows, in table order, with their headers and formats.
COLUMNS = {
    "pixel_accuracy": ("pixel acc.", "{:.3f}"),
    "mean_iou": ("mIoU", "{:.3f}"),
    "boundary_f": ("boundary F (2 px)", "{:.3f}"),
    "h95_px": ("H95 (px)", "{:.1f}"),
    "hmax_px": ("Hmax (px)", "{:.1f}"),
    "h95_image_px": ("H95 all boundaries (px)", "{:.1f}"),
    "h95_m": ("H95 (m)", "{:.3f}"),
    "missed_classes": ("missed classes", "{:g}"),
    "ms": ("ms / frame", "{:.0f}"),
}


def _capped_mean(per_class: dict[int, float], cap: float) -> tuple[float, int]:
    vals = [v for v in per_class.values() if not math.isnan(v)]
    if not vals:
        return math.nan, 0
    missed = sum(1 for v in vals if math.isinf(v))
    return float(np.mean([cap if math.isinf(v) else v for v in vals])), missed


def score_frame(pred: np.ndarray, gt: np.ndarray, points: np.ndarray | None = None,
                ignore: int = 0, match: bool = True,
                names: ClassNames | None = None) -> dict[str, float]:
    """One frame's metrics as a flat row.

    Parameters
    ----------
    pred : (H, W) int
        Predicted labels (segments when ``match``, else class ids), -1 = no prediction.
    gt : (H, W) int
        Ground-truth class ids; ``ignore`` = unlabeled.
    points : (H, W, 3) float, optional
        Metres, for ``h95_m``.
    ignore : int
        Ground-truth value of unlabeled pixels.
    match : bool
        Hungarian matching of segments onto classes first
        (:func:`pcseg.evaluation.metrics.match_segments`).
    names : sequence of str or dict of int to str, optional
        Class names by class id, for the ``iou_<name>`` and ``h95_<name>`` columns.

    Returns
    -------
    row : dict
        The keys of :data:`COLUMNS` (but ``ms``), and per class present an ``iou_<name>``
        and (where the distance is defined) an ``h95_<name>`` column.
    """
    ev = evaluate(pred, gt, points=points, ignore=ignore, match=match)
    h = ev.hausdorff
    diag_px = math.hypot(*np.shape(gt))
    h95, missed = _capped_mean(h.per_class_percentile_px, diag_px)
    hmax, _ = _capped_mean(h.per_class_px, diag_px)
    row = {"pixel_accuracy": ev.pixel_accuracy, "mean_iou": ev.mean_iou,
           "boundary_f": ev.boundary.f, "h95_px": h95, "hmax_px": hmax,
           "h95_image_px": h.percentile_px if math.isfinite(h.percentile_px) else diag_px,
           "h95_m": math.nan, "missed_classes": missed}
    if points is not None and h.per_class_percentile_m is not None:
        pts = np.asarray(points, dtype=np.float64)
        ok = np.isfinite(pts).all(axis=2) & (pts[..., 2] > 0)
        diag_m = float(np.linalg.norm(pts[ok].max(0) - pts[ok].min(0))) if ok.any() else math.nan
        row["h95_m"] = _capped_mean(h.per_class_percentile_m, diag_m)[0]
    for c, v in sorted(ev.per_class_iou.items()):
        if c == ignore:
            continue
        name = class_name(c, names)
        row[f"iou_{name}"] = v
        hc = h.per_class_percentile_px.get(c)
        if hc is not None and not math.isnan(hc):
            row[f"h95_{name}"] = diag_px if math.isinf(hc) else hc
    return row


def class_name(class_id: int, names: ClassNames | None = None) -> str:
    """``names[class_id]`` (a sequence or a dict), or the id as text when there is none."""
    if isinstance(names, dict):
        return str(names.get(class_id, class_id))
    return names[class_id] if names is not None and 0 <= class_id < len(names) else str(class_id)


def per_class_rows(rows: list[dict], names: Sequence[str]) -> list[dict]:
    """Per-class means of the ``iou_<name>`` and ``h95_<name>`` columns of frame rows.

    Parameters
    ----------
    rows : list of dict
        :func:`score_frame` rows.
    names : sequence of str
        Class names in the order wanted (entries absent from every row are left out).

    Returns
    -------
    list of dict
        ``class``, ``iou``, ``h95_px`` and ``frames`` (rows where the class occurs).
    """
    out = []
    for name in names:
        ious = [r[f"iou_{name}"] for r in rows if f"iou_{name}" in r]
        if not ious:
            continue
        hs = [r[f"h95_{name}"] for r in rows if f"h95_{name}" in r]
        out.append({"class": name, "iou": float(np.nanmean(ious)),
                    "h95_px": float(np.mean(hs)) if hs else math.nan, "frames": len(ious)})
    return out


def mean_row(rows: list[dict]) -> dict[str, float]:
    """Mean of every numeric column over rows (``nan`` entries skipped).

    Parameters
    ----------
    rows : list of dict

    Returns
    -------
    dict
        Numeric keys of any row; ``missed_classes`` is summed instead of averaged.
    """
    keys = []
    for r in rows:
        keys += [k for k, v in r.items() if k not in keys and isinstance(v, (int, float, np.number))
                 and not isinstance(v, bool)]
    out = {}
    for k in keys:
        vals = [float(r[k]) for r in rows if k in r and not math.isnan(float(r[k]))]
        if k == "missed_classes":
            out[k] = float(sum(vals))
        else:
            out[k] = float(np.mean(vals)) if vals else math.nan
    return out

