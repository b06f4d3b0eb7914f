"""Pictures of a label map: the 16-bit label PNG, the colour overlay with its legend, the
timeline of a sequence, and the atomic image writer the other pictures go through.

The functions take organized (H, W) maps of one frame, validate them once (raising
:class:`pcseg.errors.InputError`) and write atomically through
:func:`pcseg.atomic.atomic_path`. Colours come from :mod:`pcseg.output.palette`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from pcseg.atomic import write_bytes
from pcseg.errors import InputError
from pcseg.output.checks import INT, UINT8, check_array, check_labels
from pcseg.output.palette import label_name, label_palette, palette_with_invalid

log = logging.getLogger(__name__)

__all__ = ["IMAGE_SUFFIXES", "labels_to_png_array", "legend_panel", "overlay_image",
           "timeline_image", "write_image", "write_labels_png", "write_overlay"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".tif", ".tiff")

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FONT_SCALE = 0.45
_ROW_PX = 22
_SWATCH_PX = 14
_PAD_PX = 6


def labels_to_png_array(labels: np.ndarray) -> np.ndarray:
    """Label ids in the NYU PNG convention.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid.

    Returns
    -------
    png : (H, W) uint16
        ``label + 1``, so 0 means unlabeled.
    """
    labels = check_array("labels", labels, ("H", "W"), INT, "integer")
    if labels.size:
        # One min and one max pass (check_labels and a range check took two of each).
        lo, hi = int(labels.min()), int(labels.max())
        if lo < -1:
            raise InputError(f"labels range from {lo} to {hi}; expected label ids >= 0 and "
                             "-1 for invalid pixels")
        if hi > 65534:
            raise InputError(f"labels go up to {hi}; a 16-bit label PNG holds ids up to 65534")
    # label + 1 straight into the uint16 output: no int32 temporary (every frame of a
    # sequence). The range is checked above, so the unsafe cast is exact.
    return np.add(labels, 1, out=np.empty(labels.shape, np.uint16), casting="unsafe")


def write_image(path: str | Path, image: np.ndarray, atomic: bool = True) -> None:
    """Write an RGB (or single-channel) image atomically, in the format of its suffix.

    The image is encoded in memory and written by Python, so any path works (any bytes,
    as the file system allows).

    Parameters
    ----------
    path : str or Path
        Ends in one of :data:`IMAGE_SUFFIXES`.
    image : (H, W, 3) uint8 or (H, W) uint8 or uint16
        RGB order (converted to OpenCV's BGR here).
    atomic : bool
        Through a temporary file and a rename (:func:`pcseg.atomic.write_bytes`). False
        writes ``path`` directly, into a folder that exists: for files inside a staged run
        folder (:class:`pcseg.output.run_folder.RunFolder`), which appears as a whole or
        not at all, so a half-written file there is never seen (about 0.14 ms less a
        file: no temporary name, chmod and rename).
    """
    path = Path(path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"image file {str(path)!r} has suffix {path.suffix!r}; expected one "
                         f"of {', '.join(IMAGE_SUFFIXES)}")
    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(check_array("image", image, ("H", "W", 3), UINT8, "uint8 RGB"),
                             cv2.COLOR_RGB2BGR)
    else:
        check_array("image", image, ("H", "W"), ("uint8", "uint16"), "uint8 or uint16")
    # Encoded in memory and written by Python: OpenCV's own file handling cannot take
    # every path (a non-UTF-8 byte in a folder name crashed imwrite).
    ok, encoded = cv2.imencode(path.suffix.lower(), image)
    if not ok:
        raise OSError(f"OpenCV could not encode {str(path)!r}")
    if atomic:
        write_bytes(path, encoded.tobytes())
    else:
        with open(path, "wb") as f:
            f.write(encoded.data)
    log.info("wrote %s", path)


def write_labels_png(path: str | Path, labels: np.ndarray) -> None:
    """Write labels as a 16-bit PNG of ``label + 1`` (0 = unlabeled), atomically.

    Parameters
    ----------
    path : str or Path
        A ``.png`` file.
    labels : (H, W) int32
    """
    if Path(path).suffix.lower() != ".png":
        raise InputError(f"label file {str(path)!r} has suffix {Path(path).suffix!r}; "
                         "expected .png (16-bit labels)")
    write_image(path, labels_to_png_array(labels))


def legend_panel(texts: Sequence[object], colors: np.ndarray, width: int) -> np.ndarray:
    """A white panel with a grid of colour swatches and texts.

    Parameters
    ----------
    texts : sequence of str
        One entry per swatch.
    colors : (N, 3) uint8
        RGB swatch colours.
    width : int
        Panel width in pixels; entries flow into as many columns as fit.

    Returns
    -------
    panel : (rows * 22, width, 3) uint8
        RGB; zero rows when ``texts`` is empty.
    """
    texts = [str(t) for t in texts]
    colors = check_array("legend colors", colors, (len(texts), 3), UINT8, "uint8 RGB")
    if int(width) != width or width < 1:
        raise InputError(f"legend width is {width}; expected a positive number of pixels")
    if not texts:
        return np.full((0, width, 3), 255, np.uint8)
    text_px = max(cv2.getTextSize(t, _FONT, _FONT_SCALE, 1)[0][0] for t in texts)
    cell_px = _SWATCH_PX + text_px + 3 * _PAD_PX
    cols = max(1, min(len(texts), width // cell_px))
    rows = -(-len(texts) // cols)
    panel = np.full((rows * _ROW_PX, width, 3), 255, np.uint8)
    for i, (text, rgb) in enumerate(zip(texts, colors.tolist())):
        row, col = divmod(i, cols)
        x, y = col * cell_px + _PAD_PX, row * _ROW_PX + (_ROW_PX - _SWATCH_PX) // 2
        cv2.rectangle(panel, (x - 1, y - 1), (x + _SWATCH_PX, y + _SWATCH_PX), (128, 128, 128),
                      1)
        cv2.rectangle(panel, (x, y), (x + _SWATCH_PX - 1, y + _SWATCH_PX - 1), rgb, -1)
        cv2.putText(panel, text, (x + _SWATCH_PX + _PAD_PX, y + _SWATCH_PX - 2), _FONT,
                    _FONT_SCALE, (0, 0, 0), 1, cv2.LINE_AA)
    return panel


def overlay_image(color: np.ndarray, labels: np.ndarray,
                  names: Sequence[str] | Mapping[int, str] | None = None,
                  alpha: float = 0.5) -> np.ndarray:
    """Labels blended over the colour image, with a legend panel below.

    Parameters
    ----------
    color : (H, W, 3) uint8
        RGB photo.
    labels : (H, W) int32
        Label ids, -1 where invalid (blended in dark grey).
    names : sequence or mapping of str, optional
        Label names by id; missing ones are shown as ``"label k"``.
    alpha : float
        Weight of the label colours, 0 (photo only) to 1 (labels only).

    Returns
    -------
    overlay : (H + legend rows * 22, W, 3) uint8
        RGB. The legend lists each label present with its share of the image's pixels.
    """
    labels = check_labels(labels)
    color = check_array("color", color, (*labels.shape, 3), UINT8, "uint8 RGB")
    if not 0.0 <= alpha <= 1.0:
        raise InputError(f"alpha is {alpha}; expected a weight between 0 and 1")
    palette = palette_with_invalid(labels)
    blend = color * np.float32(1.0 - alpha) + palette[labels + 1] * np.float32(alpha)
    ids, counts = np.unique(labels, return_counts=True)
    texts = [f"{label_name(names, k)} {100.0 * c / labels.size:.1f}%"
             for k, c in zip(ids.tolist(), counts.tolist())]
    legend = legend_panel(texts, palette[ids + 1], labels.shape[1])
    return np.concatenate([np.rint(blend).astype(np.uint8), legend])


def write_overlay(path: str | Path, color: np.ndarray, labels: np.ndarray,
                  names: Sequence[str] | Mapping[int, str] | None = None,
                  alpha: float = 0.5) -> None:
    """Write :func:`overlay_image` atomically (PNG or JPEG by suffix).

    Parameters
    ----------
    path : str or Path
    color, labels, names, alpha
        As for :func:`overlay_image`.
    """
    write_image(path, overlay_image(color, labels, names, alpha))


def timeline_image(fractions: np.ndarray, thumbnails: Sequence[np.ndarray] = (),
                   names: Sequence[str] | None = None, bar_px: int = 120,
                   column_px: int | None = None) -> np.ndarray:
    """Labels over time: stacked label fractions per frame, with label-map thumbnails above.

    Parameters
    ----------
    fractions : (T, K) float
        Fraction of valid pixels with each label, one row per frame.
    thumbnails : sequence of (h, w, 3) uint8
        Colorized label maps of some frames (all the same size), placed left to right.
    names : sequence of str, optional
        Label names for the legend.
    bar_px : int
        Height of the stacked-fraction strip.
    column_px : int, optional
        Width of one frame's column (default: fill about 800 pixels).

    Returns
    -------
    timeline : (H, W, 3) uint8
        RGB.
    """
    fractions = np.asarray(fractions, dtype=np.float64)
    if fractions.ndim != 2 or not len(fractions):
        raise InputError(f"fractions have shape {fractions.shape}; expected (frames, labels)")
    t, k = fractions.shape
    col = column_px or max(1, 800 // t)
    width = t * col
    palette = label_palette(k)
    strip = np.full((bar_px, width, 3), 255, np.uint8)
    totals = np.maximum(fractions.sum(1, keepdims=True), 1e-12)
    tops = np.rint(np.cumsum(fractions, axis=1) / totals * bar_px).astype(int)
    for i in range(t):
        lo = 0
        for j in range(k):
            strip[lo:tops[i, j], i * col:(i + 1) * col] = palette[j]
            lo = tops[i, j]
    parts = []
    if len(thumbnails):
        row = np.concatenate(list(thumbnails), axis=1)
        scale = width / row.shape[1]
        row = cv2.resize(row, (width, max(1, int(round(row.shape[0] * scale)))),
                         interpolation=cv2.INTER_NEAREST)
        parts += [row, np.full((4, width, 3), 255, np.uint8)]
    parts.append(strip)
    names = list(names) if names is not None else [f"label {j}" for j in range(k)]
    parts.append(legend_panel(names, palette, width))
    return np.concatenate(parts, axis=0)
