"""Exporting a labeled frame: label PNG, colour overlay, labeled PLY clouds, per-region PLYs.

The functions here work on organized (H, W) maps from one frame. Each validates its input
once and raises :class:`pcseg.errors.InputError` naming what was observed and what was
expected; each writer writes atomically through :func:`pcseg.atomic.atomic_path`.

Label conventions: labels are int32 ids ``0 .. K-1`` and ``-1`` marks an invalid or
unlabeled pixel, drawn in :data:`INVALID_RGB` (dark grey).
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from pcseg.output.atomic import atomic_path
from pcseg.errors import InputError

log = logging.getLogger(__name__)

INVALID_RGB = (64, 64, 64)

# Sasha Trubetskoy's 20 distinct colours, with black in place of the near-white beige.
_PALETTE_RGB = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (67, 99, 216), (245, 130, 49),
    (145, 30, 180), (66, 212, 244), (240, 50, 230), (191, 239, 69), (250, 190, 212),
    (70, 153, 144), (220, 190, 255), (154, 99, 36), (0, 0, 0), (128, 0, 0),
    (170, 255, 195), (128, 128, 0), (255, 216, 177), (0, 0, 117), (169, 169, 169),
], dtype=np.uint8)

_INT, _UINT8, _FLOAT, _BOOL = ("i", "u"), ("uint8",), ("f",), ("b",)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".tif", ".tiff")

# PLY vertex layout: (property name, numpy type, PLY type), in file order.
_PLY_PROPERTIES = (
    [(n, "<f4", "float") for n in ("x", "y", "z")]
    + [(n, "u1", "uchar") for n in ("red", "green", "blue")]
    + [(n, "<f4", "float") for n in ("nx", "ny", "nz")]
    + [(n, "<i4", "int") for n in ("label", "region", "pixel_index")]
)
PLY_DTYPE = np.dtype([(n, t) for n, t, _ in _PLY_PROPERTIES])

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FONT_SCALE = 0.45
_ROW_PX = 22
_SWATCH_PX = 14
_PAD_PX = 6


def check_array(name, arr, shape, dtypes, what):
    """Return ``arr`` as an array after checking its shape and dtype.

    ``shape`` holds ints (must match) or strings (any size, printed as is); ``dtypes`` holds
    numpy dtype kind letters or dtype names; ``what`` names the expected dtype in the message.
    """
    arr = np.asarray(arr)
    ok = arr.ndim == len(shape) and (arr.dtype.kind in dtypes or arr.dtype.name in dtypes) and all(
        isinstance(e, str) or e == o for e, o in zip(shape, arr.shape))
    if not ok:
        expected = "(" + ", ".join(map(str, shape)) + ")"
        raise InputError(f"{name} has shape {arr.shape} and dtype {arr.dtype}; "
                         f"expected {expected} {what}")
    return arr


def _check_labels(labels, name="labels"):
    labels = check_array(name, labels, ("H", "W"), _INT, "integer")
    if labels.size and (labels.min() < -1 or labels.max() > np.iinfo(np.int32).max):
        raise InputError(f"{name} range from {labels.min()} to {labels.max()}; expected label "
                         "ids >= 0 and -1 for invalid pixels")
    return labels.astype(np.int32, copy=False)


def _label_name(names, label):
    """Name of ``label`` from a sequence or mapping of names, else ``"label k"``."""
    if label < 0:
        return "unlabeled"
    try:
        return str(names[label])
    except (TypeError, IndexError, KeyError):
        return f"label {label}"


def label_palette(n_labels):
    """Fixed, visually distinct colours for label ids ``0 .. n_labels-1``.

    Parameters
    ----------
    n_labels : int

    Returns
    -------
    palette : (n_labels, 3) uint8
        RGB. The first 20 are hand-picked; later ones step the hue by the golden ratio
        with alternating saturation and value, so the same id always gets the same colour.
    """
    if int(n_labels) != n_labels or n_labels < 0:
        raise InputError(f"n_labels is {n_labels}; expected a non-negative integer")
    n_labels = int(n_labels)
    if n_labels <= len(_PALETTE_RGB):
        return _PALETTE_RGB[:n_labels].copy()
    k = np.arange(len(_PALETTE_RGB), n_labels)
    hsv = np.stack([(k * 0.618033988749895 % 1.0) * 180,
                    np.where(k % 2, 255, 170), np.where(k % 3, 230, 160)], axis=-1)
    extra = cv2.cvtColor(hsv.astype(np.uint8)[None], cv2.COLOR_HSV2RGB)[0]
    return np.concatenate([_PALETTE_RGB, extra])


def _palette_with_invalid(labels):
    """(K + 1, 3) palette indexed by ``label + 1``: row 0 is :data:`INVALID_RGB`."""
    n = int(labels.max()) + 1 if labels.size else 0
    return np.concatenate([np.array([INVALID_RGB], np.uint8), label_palette(max(n, 0))])


def colorize(labels):
    """Paint a label map with :func:`label_palette`.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid.

    Returns
    -------
    rgb : (H, W, 3) uint8
        Palette colours; :data:`INVALID_RGB` where ``labels == -1``.
    """
    labels = _check_labels(labels)
    return _palette_with_invalid(labels)[labels + 1]


def labels_to_png_array(labels):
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
    labels = _check_labels(labels)
    if labels.size and labels.max() > 65534:
        raise InputError(f"labels go up to {labels.max()}; a 16-bit label PNG holds ids up to 65534")
    return (labels + 1).astype(np.uint16)


def write_image(path, image):
    """Write an RGB (or single-channel) image atomically, in the format of its suffix.

    Parameters
    ----------
    path : str or Path
        Ends in one of :data:`IMAGE_SUFFIXES`.
    image : (H, W, 3) uint8 or (H, W) uint8 or uint16
        RGB order (converted to OpenCV's BGR here).
    """
    path = Path(path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"image file {str(path)!r} has suffix {path.suffix!r}; expected one of "
                         f"{', '.join(IMAGE_SUFFIXES)}")
    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(check_array("image", image, ("H", "W", 3), _UINT8, "uint8 RGB"),
                             cv2.COLOR_RGB2BGR)
    else:
        check_array("image", image, ("H", "W"), ("uint8", "uint16"), "uint8 or uint16")
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"OpenCV could not write {str(path)!r}")
    log.info("wrote %s", path)


def write_labels_png(path, labels):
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


def legend_panel(texts, colors, width):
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
    colors = check_array("legend colors", colors, (len(texts), 3), _UINT8, "uint8 RGB")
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
        cv2.rectangle(panel, (x - 1, y - 1), (x + _SWATCH_PX, y + _SWATCH_PX), (128, 128, 128), 1)
        cv2.rectangle(panel, (x, y), (x + _SWATCH_PX - 1, y + _SWATCH_PX - 1), rgb, -1)
        cv2.putText(panel, text, (x + _SWATCH_PX + _PAD_PX, y + _SWATCH_PX - 2), _FONT,
                    _FONT_SCALE, (0, 0, 0), 1, cv2.LINE_AA)
    return panel


def overlay_image(color, labels, names=None, alpha=0.5):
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
    labels = _check_labels(labels)
    color = check_array("color", color, (*labels.shape, 3), _UINT8, "uint8 RGB")
    if not 0.0 <= alpha <= 1.0:
        raise InputError(f"alpha is {alpha}; expected a weight between 0 and 1")
    palette = _palette_with_invalid(labels)
    blend = color * np.float32(1.0 - alpha) + palette[labels + 1] * np.float32(alpha)
    ids, counts = np.unique(labels, return_counts=True)
    texts = [f"{_label_name(names, k)} {100.0 * c / labels.size:.1f}%"
             for k, c in zip(ids.tolist(), counts.tolist())]
    legend = legend_panel(texts, palette[ids + 1], labels.shape[1])
    return np.concatenate([np.rint(blend).astype(np.uint8), legend])


def write_overlay(path, color, labels, names=None, alpha=0.5):
    """Write :func:`overlay_image` atomically (PNG or JPEG by suffix)."""
    write_image(path, overlay_image(color, labels, names, alpha))


def label_components(labels, min_pixels=0):
    """4-connected components of equal label.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid.
    min_pixels : int
        Components with fewer pixels are dropped (set to -1).

    Returns
    -------
    components : (H, W) int32
        Component id per pixel, numbered 0, 1, ... by decreasing size (ties in raster
        order of the component's first pixel); -1 on invalid pixels and dropped components.
    """
    labels = _check_labels(labels)
    h, w = labels.shape
    valid = labels >= 0
    index = np.arange(h * w).reshape(h, w)
    right = valid[:, :-1] & (labels[:, :-1] == labels[:, 1:])
    down = valid[:-1] & (labels[:-1] == labels[1:])
    src = np.concatenate([index[:, :-1][right], index[:-1][down]])
    dst = np.concatenate([index[:, 1:][right], index[1:][down]])
    graph = csr_matrix((np.ones(src.size, np.int8), (src, dst)), shape=(h * w, h * w))
    n, comp = connected_components(graph, directed=False)
    size = np.bincount(comp[valid.ravel()], minlength=n)
    first = np.unique(comp, return_index=True)[1]  # each component's first pixel
    order = np.lexsort((first, -size))
    order = order[size[order] >= max(int(min_pixels), 1)]
    rank = np.full(n, -1, np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    return rank[comp].reshape(h, w)


def _check_cloud_maps(points, colors, normals, labels, regions, valid):
    """Validate the organized maps of :func:`write_ply`; return them flattened to (H*W, ...)."""
    labels = _check_labels(labels)
    shape = labels.shape
    maps = dict(
        points=check_array("points", points, (*shape, 3), _FLOAT, "float32 metres"),
        colors=check_array("colors", colors, (*shape, 3), _UINT8, "uint8 RGB"),
        normals=check_array("normals", normals, (*shape, 3), _FLOAT, "float32"),
        labels=labels,
        regions=check_array("regions", regions, shape, _INT, "integer"),
        valid=check_array("valid", valid, shape, _BOOL, "bool"),
    )
    flat = {k: v.reshape(labels.size, *v.shape[2:]) for k, v in maps.items()}
    bad = ~np.isfinite(flat["points"][flat["valid"]]).all(axis=1)
    if bad.any():
        raise InputError(f"points has {int(bad.sum())} valid pixels with NaN or infinite "
                         "coordinates; expected finite points wherever valid is True")
    return flat


def _write_vertices(path, flat, selected, comments):
    """Write the pixels ``selected`` (flat indices) of ``flat`` maps as a binary PLY."""
    vertex = np.empty(selected.size, PLY_DTYPE)
    for names, key in ((("x", "y", "z"), "points"), (("red", "green", "blue"), "colors"),
                       (("nx", "ny", "nz"), "normals")):
        for i, name in enumerate(names):
            vertex[name] = flat[key][selected, i]
    vertex["label"] = flat["labels"][selected]
    vertex["region"] = flat["regions"][selected]
    vertex["pixel_index"] = selected
    lines = ["ply", "format binary_little_endian 1.0"]
    lines += ["comment " + " ".join(str(c).split()) for c in comments]
    lines += [f"element vertex {selected.size}"]
    lines += [f"property {ply} {name}" for name, _, ply in _PLY_PROPERTIES]
    header = ("\n".join(lines) + "\nend_header\n").encode("ascii", "replace")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            f.write(vertex.tobytes())


def write_ply(path, points, colors, normals, labels, regions, valid, comments=()):
    """Write the valid pixels of an organized labeled cloud as a binary PLY, atomically.

    Vertex properties, in order: float x y z, uchar red green blue, float nx ny nz,
    int label, int region, int pixel_index (``row * W + col``).

    Parameters
    ----------
    path : str or Path
    points : (H, W, 3) float32
        Camera-frame points in metres.
    colors : (H, W, 3) uint8
        RGB.
    normals : (H, W, 3) float32
        Unit normals.
    labels : (H, W) int32
        Label ids, -1 for unlabeled.
    regions : (H, W) int32
        Region ids (e.g. from :func:`label_components`), -1 for none.
    valid : (H, W) bool
        Pixels to write; their points must be finite.
    comments : iterable of str
        Header comment lines, e.g. ``"label 0 floor"``. Whitespace runs become one space;
        non-ASCII characters become ``?``.

    Returns
    -------
    n_points : int
        Number of vertices written.
    """
    flat = _check_cloud_maps(points, colors, normals, labels, regions, valid)
    selected = np.flatnonzero(flat["valid"])
    if not selected.size:
        log.warning("writing %s with no valid point", path)
    _write_vertices(path, flat, selected, comments)
    log.info("wrote %s (%d points)", path, selected.size)
    return int(selected.size)


def write_region_plys(out_dir, points, colors, normals, labels, regions, valid, min_points=500,
                      names=None):
    """Write one PLY per region with at least ``min_points`` valid points.

    Parameters
    ----------
    out_dir : str or Path
        Created if missing. Files are named ``region_{id:03d}_label{label}.ply``.
    points, colors, normals, labels, valid
        As for :func:`write_ply`.
    regions : (H, W) int32 or None
        Region ids, -1 for none; ``None`` computes :func:`label_components` of the valid
        labeled pixels.
    min_points : int
        Smaller regions are skipped.
    names : sequence or mapping of str, optional
        Label names by id.

    Returns
    -------
    regions : list of dict
        One per file, by region id: ``file`` (name inside ``out_dir``), ``region``,
        ``label`` (the region's majority label), ``name``, ``n_points`` and ``centroid``
        (mean point in metres, list of 3 floats).
    """
    labels = _check_labels(labels)
    valid = check_array("valid", valid, labels.shape, _BOOL, "bool")
    if regions is None:
        regions = label_components(np.where(valid, labels, -1), min_pixels=min_points)
    flat = _check_cloud_maps(points, colors, normals, labels, regions, valid)
    pixels = np.flatnonzero(flat["valid"] & (flat["regions"] >= 0))
    pixels = pixels[np.argsort(flat["regions"][pixels], kind="stable")]
    ids, starts, counts = np.unique(flat["regions"][pixels], return_index=True, return_counts=True)
    out_dir = Path(out_dir)
    written = []
    for region, start, count in zip(ids.tolist(), starts.tolist(), counts.tolist()):
        if count < min_points:
            continue
        selected = pixels[start:start + count]
        label = int(np.bincount(flat["labels"][selected] + 1).argmax()) - 1
        name = _label_name(names, label)
        file = f"region_{region:03d}_label{label}.ply"
        _write_vertices(out_dir / file, flat, selected, [f"region {region}", f"label {label} {name}"])
        written.append(dict(file=file, region=region, label=label, name=name, n_points=count,
                            centroid=flat["points"][selected].mean(axis=0, dtype=np.float64).tolist()))
    log.info("wrote %d region files to %s", len(written), out_dir)
    return written


def timeline_image(fractions, thumbnails=(), names=None, bar_px=120, column_px=None):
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
    (H, W, 3) uint8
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
    tops = np.rint(np.cumsum(fractions, axis=1) / np.maximum(fractions.sum(1, keepdims=True),
                                                                1e-12) * bar_px).astype(int)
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
