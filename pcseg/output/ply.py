"""Labeled point clouds as binary PLY files: the whole frame (cloud.ply) or one per region.

The writers take the organized (H, W) maps of one frame, validate them once and write the
valid pixels, atomically (:func:`pcseg.atomic.atomic_path`). Every vertex carries its
label, its region (:func:`pcseg.output.components.label_components`) and the pixel it
came from, so a PLY can be mapped back onto the image.

The label and region are written twice more, under the names viewers read: CloudCompare
loads only ``scalar_*`` properties as scalar fields (``scalar_label`` becomes the field
``label``; every other extra property is dropped), and MeshLab reads no per-vertex value
but ``quality``. plyfile, trimesh and Open3D's tensor reader read every property, so
``label`` / ``region`` / ``pixel_index`` stay ints for the readers that expect them.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.atomic import atomic_path
from pcseg.errors import InputError, check_choice
from pcseg.output.checks import BOOL, FLOAT, INT, UINT8, check_array, check_labels
from pcseg.output.components import label_components
from pcseg.output.palette import label_name

log = logging.getLogger(__name__)

__all__ = ["PLY_COLORS", "PLY_DTYPE", "check_ply_colors", "write_ply", "write_region_plys"]

#: Vertex colours of every PLY pcseg writes (``--ply-colors``): the photo (a map's fused
#: RGB), or pcseg's label palette, so that any viewer shows the labeling.
PLY_COLORS = ("photo", "labels")

# PLY vertex layout: (property name, numpy type, PLY type), in file order.
_PLY_PROPERTIES = (
    [(n, "<f4", "float") for n in ("x", "y", "z")]
    + [(n, "u1", "uchar") for n in ("red", "green", "blue")]
    + [(n, "<f4", "float") for n in ("nx", "ny", "nz")]
    + [(n, "<i4", "int") for n in ("label", "region", "pixel_index")]
    # The same values for viewers (module docstring); float, as CloudCompare's scalar
    # fields and MeshLab's quality are float anyway.
    + [(n, "<f4", "float") for n in ("scalar_label", "scalar_region", "quality")]
)
PLY_DTYPE = np.dtype([(n, t) for n, t, _ in _PLY_PROPERTIES])


def check_ply_colors(ply_colors: object) -> str:
    """``ply_colors`` if it is one of :data:`PLY_COLORS`; InputError naming the flag and
    the valid choices otherwise."""
    return str(check_choice("--ply-colors", ply_colors, PLY_COLORS))


def _check_cloud_maps(points: object, colors: object, normals: object, labels: object,
                      regions: object, valid: object) -> dict[str, np.ndarray]:
    """Validate the organized maps of :func:`write_ply`; return them flattened to (H*W, ...)."""
    labels = check_labels(labels)
    shape = labels.shape
    maps = dict(
        points=check_array("points", points, (*shape, 3), FLOAT, "float32 metres"),
        colors=check_array("colors", colors, (*shape, 3), UINT8, "uint8 RGB"),
        normals=check_array("normals", normals, (*shape, 3), FLOAT, "float32"),
        labels=labels,
        regions=check_array("regions", regions, shape, INT, "integer"),
        valid=check_array("valid", valid, shape, BOOL, "bool"),
    )
    flat = {k: v.reshape(labels.size, *v.shape[2:]) for k, v in maps.items()}
    bad = ~np.isfinite(flat["points"][flat["valid"]]).all(axis=1)
    if bad.any():
        raise InputError(f"points has {int(bad.sum())} valid pixels with NaN or infinite "
                         "coordinates; expected finite points wherever valid is True")
    return flat


#: Vertices per block written at a time: the vertex records of a 12 MP frame would take
#: 700 MB at once, a block of this many takes 54 MB.
_BLOCK_VERTICES = 1 << 20


def _vertex_block(flat: Mapping[str, np.ndarray], selected: np.ndarray) -> np.ndarray:
    """The PLY vertex records of the pixels ``selected`` (flat indices) of ``flat``."""
    vertex = np.empty(selected.size, PLY_DTYPE)
    for names, key in ((("x", "y", "z"), "points"), (("red", "green", "blue"), "colors"),
                       (("nx", "ny", "nz"), "normals")):
        for i, name in enumerate(names):
            vertex[name] = flat[key][selected, i]
    vertex["label"] = flat["labels"][selected]
    vertex["region"] = flat["regions"][selected]
    vertex["pixel_index"] = selected
    vertex["scalar_label"] = vertex["label"]
    vertex["scalar_region"] = vertex["region"]
    vertex["quality"] = vertex["label"]
    return vertex


def _write_vertices(path: str | Path, flat: Mapping[str, np.ndarray], selected: np.ndarray,
                    comments: Iterable[object]) -> None:
    """Write the pixels ``selected`` (flat indices) of ``flat`` maps as a binary PLY."""
    lines = ["ply", "format binary_little_endian 1.0"]
    lines += ["comment " + " ".join(str(c).split()) for c in comments]
    lines += [f"element vertex {selected.size}"]
    lines += [f"property {ply} {name}" for name, _, ply in _PLY_PROPERTIES]
    header = ("\n".join(lines) + "\nend_header\n").encode("ascii", "replace")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            for start in range(0, selected.size, _BLOCK_VERTICES):
                _vertex_block(flat, selected[start:start + _BLOCK_VERTICES]).tofile(f)


def write_ply(path: str | Path, points: np.ndarray, colors: np.ndarray, normals: np.ndarray,
              labels: np.ndarray, regions: np.ndarray, valid: np.ndarray,
              comments: Iterable[str] = ()) -> int:
    """Write the valid pixels of an organized labeled cloud as a binary PLY, atomically.

    Vertex properties, in order: float x y z, uchar red green blue, float nx ny nz,
    int label, int region, int pixel_index (``row * W + col``), then float
    scalar_label, scalar_region (for CloudCompare) and quality (the label, for MeshLab).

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
        Region ids (e.g. from :func:`pcseg.output.components.label_components`), -1 for
        none.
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


def write_region_plys(out_dir: str | Path, points: np.ndarray, colors: np.ndarray,
                      normals: np.ndarray, labels: np.ndarray, regions: np.ndarray | None,
                      valid: np.ndarray, min_points: int = 500,
                      names: Sequence[str] | Mapping[int, str] | None = None,
                      ) -> list[dict[str, Any]]:
    """Write one PLY per region with at least ``min_points`` valid points.

    Parameters
    ----------
    out_dir : str or Path
        Created if missing. Files are named ``region_{id:03d}_label{label}.ply``.
    points, colors, normals, labels, valid
        As for :func:`write_ply`.
    regions : (H, W) int32 or None
        Region ids, -1 for none; ``None`` computes
        :func:`pcseg.output.components.label_components` of the valid labeled pixels.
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
    labels = check_labels(labels)
    valid = check_array("valid", valid, labels.shape, BOOL, "bool")
    if regions is None:
        regions = label_components(np.where(valid, labels, -1), min_pixels=min_points)
    flat = _check_cloud_maps(points, colors, normals, labels, regions, valid)
    pixels = np.flatnonzero(flat["valid"] & (flat["regions"] >= 0))
    pixels = pixels[np.argsort(flat["regions"][pixels], kind="stable")]
    ids, starts, counts = np.unique(flat["regions"][pixels], return_index=True,
                                    return_counts=True)
    out_dir = Path(out_dir)
    written = []
    for region, start, count in zip(ids.tolist(), starts.tolist(), counts.tolist()):
        if count < min_points:
            continue
        selected = pixels[start:start + count]
        label = int(np.bincount(flat["labels"][selected] + 1).argmax()) - 1
        name = label_name(names, label)
        file = f"region_{region:03d}_label{label}.ply"
        _write_vertices(out_dir / file, flat, selected,
                        [f"region {region}", f"label {label} {name}"])
        centroid = flat["points"][selected].mean(axis=0, dtype=np.float64).tolist()
        written.append(dict(file=file, region=region, label=label, name=name, n_points=count,
                            centroid=centroid))
    log.info("wrote %d region files to %s", len(written), out_dir)
    return written
