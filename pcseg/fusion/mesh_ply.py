"""Labeled map meshes and point clouds as binary PLY files: :func:`write_map_ply`.

Vertex properties, in order: float ``x y z``, uchar ``red green blue``, float ``nx ny
nz``, int ``label``, float ``confidence`` and, when given, int ``object`` (connected
region id); then the same values again under the names viewers read: ``scalar_label``,
``scalar_confidence`` (and ``scalar_object``) for CloudCompare, which loads only
``scalar_*`` properties as scalar fields (named without the prefix), and float
``quality`` (the label) for MeshLab, which reads no other per-vertex value. A mesh adds
``element face`` with ``property list uchar int vertex_indices``.
The header names the labels as ``cloud.ply`` does (``comment label K NAME``). Files are
written atomically.

plyfile, trimesh and Open3D's ``o3d.t.io.read_point_cloud`` read every property; Open3D's
``o3d.t.io.read_triangle_mesh`` keeps only positions, colours, normals and faces (measured
with Open3D 0.20), so a mesh's vertex labels come from reading it as a point cloud (the
same vertices, in the same order). tests/output/test_ply_readers.py checks every reader.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from pcseg.atomic import atomic_path
from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["write_map_ply", "label_comments"]


def label_comments(names: Sequence[str]) -> list[str]:
    """``label K NAME`` header comments, one per label."""
    return [f"label {k} {name}" for k, name in enumerate(names)]


def write_map_ply(path: str | Path, points: np.ndarray, colors: np.ndarray,
                  normals: np.ndarray, labels: np.ndarray, confidence: np.ndarray,
                  objects: np.ndarray | None = None, triangles: np.ndarray | None = None,
                  names: Sequence[str] = (), comments: Iterable[str] = ()) -> int:
    """Write a labeled mesh (with ``triangles``) or point cloud as a binary PLY.

    Parameters
    ----------
    path : str or Path
    points : (N, 3) float32, metres
    colors : (N, 3) uint8
    normals : (N, 3) float32
    labels : (N,) int32
        -1 for none.
    confidence : (N,) float32
    objects : (N,) int32, optional
        Connected region ids.
    triangles : (T, 3) int, optional
        Vertex indices; a point cloud without.
    names : sequence of str
        Label names by index (header comments).
    comments : iterable of str
        More header comments.

    Returns
    -------
    int
        Vertices written.
    """
    points = np.asarray(points, np.float32).reshape(-1, 3)
    n = len(points)
    arrays = {"colors": (colors, (n, 3)), "normals": (normals, (n, 3)), "labels": (labels, (n,)),
              "confidence": (confidence, (n,))}
    if objects is not None:
        arrays["objects"] = (objects, (n,))
    for name, (arr, shape) in arrays.items():
        if np.shape(arr) != shape:
            raise InputError(f"{name} has shape {np.shape(arr)}; expected {shape}")
    props = ([(c, "<f4", "float") for c in ("x", "y", "z")]
             + [(c, "u1", "uchar") for c in ("red", "green", "blue")]
             + [(c, "<f4", "float") for c in ("nx", "ny", "nz")]
             + [("label", "<i4", "int"), ("confidence", "<f4", "float")]
             + ([("object", "<i4", "int")] if objects is not None else [])
             + [("scalar_label", "<i4", "int"), ("scalar_confidence", "<f4", "float")]
             + ([("scalar_object", "<i4", "int")] if objects is not None else [])
             + [("quality", "<f4", "float")])
    vertex = np.empty(n, np.dtype([(c, t) for c, t, _ in props]))
    for i, c in enumerate("xyz"):
        vertex[c] = points[:, i]
    for i, c in enumerate(("red", "green", "blue")):
        vertex[c] = np.asarray(colors)[:, i]
    for i, c in enumerate(("nx", "ny", "nz")):
        vertex[c] = np.asarray(normals)[:, i]
    vertex["label"] = labels
    vertex["confidence"] = confidence
    if objects is not None:
        vertex["object"] = objects
        vertex["scalar_object"] = objects
    vertex["scalar_label"] = labels
    vertex["scalar_confidence"] = confidence
    vertex["quality"] = labels
    lines = ["ply", "format binary_little_endian 1.0"]
    lines += ["comment " + " ".join(str(c).split())
              for c in [*label_comments(names), *comments]]
    lines += [f"element vertex {n}"] + [f"property {ply} {c}" for c, _, ply in props]
    faces = None
    if triangles is not None:
        tri = np.asarray(triangles, np.int64).reshape(-1, 3)
        if len(tri) and (tri.min() < 0 or tri.max() >= n):
            raise InputError(f"triangles index vertices {tri.min()}..{tri.max()}; expected "
                             f"0..{n - 1}")
        faces = np.empty(len(tri), np.dtype([("n", "u1"), ("v", "<i4", (3,))]))
        faces["n"] = 3
        faces["v"] = tri
        lines += [f"element face {len(tri)}", "property list uchar int vertex_indices"]
    header = ("\n".join(lines) + "\nend_header\n").encode("ascii", "replace")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            f.write(vertex.tobytes())
            if faces is not None:
                f.write(faces.tobytes())
    log.debug("wrote %s (%d vertices)", path, n)
    return n
