"""Scoring labeled frames and writing the result tables: CSV, markdown and a bar chart.

:func:`score_frame` wraps :func:`pcseg.metrics.evaluate` into one flat row of numbers per
frame; :func:`mean_row` averages rows; :func:`write_csv`, :func:`markdown_table` and
:func:`bar_chart` write them. Used by ``pcseg eval`` and ``pcseg ablation``.

Hausdorff columns (the paper's criterion, :func:`pcseg.metrics.hausdorff`): per ground-truth
class, the symmetric distance between the boundary of the predicted region of that class
and the boundary of its ground-truth region, averaged over the classes present.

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

import csv
import io
import logging
import math

import cv2
import numpy as np

from pcseg.evaluation import metrics
from pcseg.output.atomic import atomic_path, write_text
from pcseg.errors import InputError

log = logging.getLogger(__name__)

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


def _capped_mean(per_class, cap):
    vals = [v for v in per_class.values() if not math.isnan(v)]
    if not vals:
        return math.nan, 0
    missed = sum(1 for v in vals if math.isinf(v))
    return float(np.mean([cap if math.isinf(v) else v for v in vals])), missed


def score_frame(pred, gt, points=None, ignore=0, match=True, names=None):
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
    match : bool
        Hungarian matching of segments onto classes first (:func:`pcseg.metrics.match_segments`).
    names : sequence of str or dict of int to str, optional
        Class names by class id, for the ``iou_<name>`` and ``h95_<name>`` columns.

    Returns
    -------
    row : dict
        The keys of :data:`COLUMNS` (but ``ms``), and per class present an ``iou_<name>``
        and (where the distance is defined) an ``h95_<name>`` column.
    """
    ev = metrics.evaluate(pred, gt, points=points, ignore=ignore, match=match)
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


def class_name(class_id, names=None):
    """``names[class_id]`` (a sequence or a dict), or the id as text when there is none."""
    if isinstance(names, dict):
        return str(names.get(class_id, class_id))
    return names[class_id] if names is not None and 0 <= class_id < len(names) else str(class_id)


def per_class_rows(rows, names):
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


def mean_row(rows):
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


def _fmt(value, fmt):
    if value is None:
        return "n/a"
    if isinstance(value, str):
        return value
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    return fmt.format(value)


def columns_of(rows, first=()):
    """Column keys for a table: ``first``, then :data:`COLUMNS` present, then the rest."""
    present = []
    for r in rows:
        present += [k for k in r if k not in present]
    ordered = [k for k in first if k in present]
    ordered += [k for k in COLUMNS if k in present and k not in ordered]
    ordered += [k for k in present if k not in ordered]
    return ordered


def markdown_table(rows, columns=None, headers=None, formats=None):
    """A GitHub markdown table.

    Parameters
    ----------
    rows : list of dict
    columns : list of str, optional
        Keys to show (default :func:`columns_of`).
    headers, formats : dict, optional
        Header text and format string per key (default from :data:`COLUMNS`; other keys
        show their name and ``{:.3f}`` for numbers).

    Returns
    -------
    str
    """
    columns = columns or columns_of(rows)
    headers, formats = dict(headers or {}), dict(formats or {})
    head = [headers.get(c, COLUMNS.get(c, (c,))[0]) for c in columns]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(columns))) + "|"]
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            fmt = formats.get(c) or COLUMNS.get(c, (None, None))[1]
            if fmt is None:
                fmt = "{}" if isinstance(v, (int, np.integer)) else "{:.3f}"
            cells.append(_fmt(v, fmt))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_text(rows, columns=None):
    """CSV of the rows (full precision; ``nan`` as an empty cell)."""
    columns = columns or columns_of(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("")
            elif isinstance(v, float):
                cells.append(repr(v) if math.isfinite(v) else str(v))
            else:
                cells.append(str(v))
        w.writerow(cells)
    return buf.getvalue()


def write_csv(path, rows, columns=None):
    """Write :func:`csv_text` atomically."""
    write_text(path, csv_text(rows, columns))


# --------------------------------------------------------------------------- chart

_BAR_BGR = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148)]


def bar_chart(path, categories, panels, title=None, panel_px=(330, 26)):
    """Horizontal bar chart panels side by side, drawn with OpenCV, written atomically.

    Parameters
    ----------
    path : str or Path
        PNG file.
    categories : list of str
        One bar per category in every panel (top to bottom).
    panels : list of (str, sequence of float)
        (panel title, one value per category); ``nan`` / ``None`` draw "n/a".
    title : str, optional
        Line above the panels.
    panel_px : (int, int)
        Width of a panel's bar area and height of one bar row, pixels.

    Returns
    -------
    (H, W, 3) uint8
        The image (RGB).
    """
    if not categories or not panels:
        raise InputError("bar chart needs at least one category and one panel")
    for name, vals in panels:
        if len(vals) != len(categories):
            raise InputError(f"panel {name!r} has {len(vals)} values for {len(categories)} "
                             "categories; expected one per category")
    font, scale, thick = cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1
    bar_w, row_h = panel_px
    label_w = 12 + max(cv2.getTextSize(c, font, scale, thick)[0][0] for c in categories)
    top = 34 + (24 if title else 0)
    value_w = 70
    width = label_w + len(panels) * (bar_w + value_w + 16) + 10
    height = top + row_h * len(categories) + 16
    img = np.full((height, width, 3), 255, np.uint8)
    if title:
        cv2.putText(img, title, (10, 22), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    for i, c in enumerate(categories):
        y = top + i * row_h + row_h // 2 + 5
        cv2.putText(img, c, (8, y), font, scale, (0, 0, 0), thick, cv2.LINE_AA)
    for p, (name, vals) in enumerate(panels):
        x0 = label_w + p * (bar_w + value_w + 16)
        cv2.putText(img, name, (x0, top - 10), font, scale, (0, 0, 0), thick, cv2.LINE_AA)
        nums = [float(v) if v is not None else math.nan for v in vals]
        finite = [v for v in nums if math.isfinite(v)]
        vmax = max(finite) if finite and max(finite) > 0 else 1.0
        cv2.line(img, (x0, top - 2), (x0, top + row_h * len(categories)), (0, 0, 0), 1)
        for i, v in enumerate(nums):
            y0 = top + i * row_h + 4
            if math.isfinite(v):
                x1 = x0 + int(round(max(v, 0.0) / vmax * bar_w))
                cv2.rectangle(img, (x0, y0), (max(x1, x0 + 1), y0 + row_h - 8),
                              _BAR_BGR[p % len(_BAR_BGR)], -1)
                text = f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
            else:
                x1, text = x0, "n/a"
            cv2.putText(img, text, (x1 + 4, y0 + row_h - 11), font, scale, (60, 60, 60), thick,
                        cv2.LINE_AA)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"OpenCV could not write {str(path)!r}")
    log.info("wrote %s", path)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
