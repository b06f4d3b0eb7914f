"""A floor plan of a labeled map: top view of the walls, floor extent and camera path
(:func:`floorplan_image`).

The picture looks down the map's z axis (x to the right, y up): the floor's extent in
light grey, "other" surfaces faded in their label colour, each wall in its label colour
drawn over them, the camera path in dark red from a ring (start) to a dot (end), a scale
bar and a legend below.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from pcseg.output.images import legend_panel
from pcseg.output.palette import label_palette

__all__ = ["floorplan_image"]

_FLOOR_RGB = (215, 215, 215)
_PATH_RGB = (150, 0, 0)


def _nice_length(span_m: float) -> float:
    """A round scale-bar length (m) of about a fifth of ``span_m``."""
    target = max(span_m / 5, 0.05)
    exp = 10 ** np.floor(np.log10(target))
    return float(max(m for m in (1, 2, 5) if m * exp <= target) * exp)


def floorplan_image(points: np.ndarray, labels: np.ndarray, names: Sequence[str],
                    camera_positions: np.ndarray, width_px: int = 900,
                    wall_labels: Sequence[int] | None = None, floor_label: int | None = 0,
                    max_height_m: float | None = None) -> np.ndarray:
    """Top view of a labeled map.

    Parameters
    ----------
    points : (N, 3) float, metres
        Map frame (z up).
    labels : (N,) int
        -1 for none.
    names : sequence of str
        Label names (the legend).
    camera_positions : (M, 3) float, metres
        Map frame.
    width_px : int
        Width of the picture.
    wall_labels : sequence of int, optional
        Labels drawn on top (structure mode: the walls); default none.
    floor_label : int or None
        The label drawn as the floor's extent (None: no floor).
    max_height_m : float, optional
        Points higher than this are left out (so a ceiling does not hide the plan).

    Returns
    -------
    (H, width_px, 3) uint8
        RGB.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    lab = np.asarray(labels).reshape(-1)
    cams = np.asarray(camera_positions, np.float64).reshape(-1, 3)
    keep = lab >= 0
    if max_height_m is not None:
        keep &= p[:, 2] <= max_height_m
    p, lab = p[keep], lab[keep]
    xy = p[:, :2] if len(p) else np.zeros((1, 2))
    # The map's extent without stray points, and every camera.
    lo, hi = np.percentile(xy, 0.5, axis=0), np.percentile(xy, 99.5, axis=0)
    if len(cams):
        lo, hi = np.minimum(lo, cams[:, :2].min(axis=0)), np.maximum(hi, cams[:, :2].max(axis=0))
    lo, hi = lo - 0.3, hi + 0.3
    span = np.maximum(hi - lo, 0.5)
    scale = (width_px - 40) / span[0]          # pixels per metre
    height_px = int(np.clip(span[1] * scale + 40, 200, 3 * width_px))
    scale = min(scale, (height_px - 40) / span[1])
    img = np.full((height_px, width_px, 3), 255, np.uint8)

    def px(q):
        u = 20 + (q[:, 0] - lo[0]) * scale
        v = height_px - 20 - (q[:, 1] - lo[1]) * scale
        return np.stack([u, v], axis=1).round().astype(np.int64)

    def splat(mask, rgb, radius):
        if not mask.any():
            return
        uv = px(p[mask])
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < width_px) & (uv[:, 1] >= 0) & (uv[:, 1] < height_px)
        layer = np.zeros((height_px, width_px), np.uint8)
        layer[uv[ok, 1], uv[ok, 0]] = 255
        k = 2 * radius + 1
        layer = cv2.morphologyEx(layer, cv2.MORPH_CLOSE, np.ones((k + 2, k + 2), np.uint8))
        layer = cv2.dilate(layer, np.ones((k, k), np.uint8))
        img[layer > 0] = rgb

    palette = label_palette(max(len(names), 1))
    walls = set(wall_labels or ())
    radius = max(1, int(round(0.02 * scale)))
    if floor_label is not None:
        splat(lab == floor_label, _FLOOR_RGB, radius)
    for k in range(len(names)):
        if k == floor_label or k in walls:
            continue
        faded = (0.45 * palette[k] + 0.55 * 255).astype(np.uint8)
        splat(lab == k, tuple(int(c) for c in faded), radius)
    for k in sorted(walls):
        splat(lab == k, tuple(int(c) for c in palette[k]), max(radius, 2))
    if len(cams):
        path = px(cams[:, :2]).reshape(-1, 1, 2).astype(np.int32)
        cv2.polylines(img, [path], False, _PATH_RGB, 2, cv2.LINE_AA)
        cv2.circle(img, tuple(int(c) for c in path[0, 0]), 6, _PATH_RGB, 2, cv2.LINE_AA)
        cv2.circle(img, tuple(int(c) for c in path[-1, 0]), 4, _PATH_RGB, -1, cv2.LINE_AA)
    bar_m = _nice_length(span[0])
    x0, y0 = 20, height_px - 10
    cv2.line(img, (x0, y0), (x0 + int(bar_m * scale), y0), (0, 0, 0), 3)
    cv2.putText(img, f"{bar_m:g} m", (x0 + int(bar_m * scale) + 6, y0 + 4),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    texts = list(names) + ["camera path"]
    colors = np.concatenate([palette[:len(names)], np.array([_PATH_RGB], np.uint8)])
    if floor_label is not None and floor_label < len(names):
        colors[floor_label] = _FLOOR_RGB
    return np.concatenate([img, legend_panel(texts, colors.astype(np.uint8), width_px)])
