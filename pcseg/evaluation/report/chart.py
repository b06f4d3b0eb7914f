"""Horizontal bar charts of scores, drawn with OpenCV (no plotting library needed)."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from os import PathLike

import cv2
import numpy as np

from pcseg.atomic import atomic_path
from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["bar_chart"]

_BAR_BGR = [(180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148)]


def bar_chart(path: str | PathLike, categories: Sequence[str],
              panels: Sequence[tuple[str, Sequence[float | None]]], title: str | None = None,
              panel_px: tuple[int, int] = (330, 26)) -> np.ndarray:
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
