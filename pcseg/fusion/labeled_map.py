"""The labeled map of a fused capture, in the map frame: :class:`LabeledMap`,
:func:`finish_map`.

:func:`finish_map` extracts the TSDF's marching-cubes mesh with each vertex's label
evidence, gives vertices no frame voted for the label of the nearest voted vertex (with
confidence 0), finds the map frame (:func:`pcseg.fusion.alignment.map_alignment`), moves
everything into it, decides the layout on the map in structure mode
(:func:`pcseg.fusion.layout.map_layout`) and splits the labels into connected objects.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pcseg.fusion.alignment import Alignment, map_alignment, rotate_vectors, transform_points
from pcseg.fusion.build import FusedCapture
from pcseg.fusion.layout import MapLayout, map_layout
from pcseg.fusion.objects import mesh_components, smooth_normals, vertex_areas
from pcseg.structure.params import FIRST_WALL, FLOOR, OTHER

log = logging.getLogger(__name__)

__all__ = ["LabeledMap", "finish_map"]


@dataclass
class LabeledMap:
    """A labeled triangle mesh of a capture, map frame (z up, floor at z = 0).

    Attributes
    ----------
    points : (N, 3) float32, metres
    colors : (N, 3) uint8
        Fused RGB.
    normals : (N, 3) float32
    triangles : (T, 3) int32
    labels : (N,) int32
        Label index per vertex (-1: none).
    confidence : (N,) float32
        Share of the frames' votes for the label (0 where it was decided without votes).
    objects : (N,) int32
        Connected region of equal label (0.. by decreasing size; -1: none).
    areas : (N,) float64, m^2
        Surface each vertex stands for.
    names : list of str
        Label names by index.
    alignment : pcseg.fusion.alignment.Alignment
    camera_poses : list of (4, 4) float64
        Camera-to-map of the fused frames.
    layout : pcseg.fusion.layout.MapLayout or None
        Structure mode only.
    timings_ms : dict of str -> float
    """

    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    labels: np.ndarray
    confidence: np.ndarray
    objects: np.ndarray
    areas: np.ndarray
    names: list[str]
    alignment: Alignment
    camera_poses: list[np.ndarray]
    layout: MapLayout | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)

    def label_areas_m2(self) -> dict[str, float]:
        """Surface area of each label, by name."""
        ok = self.labels >= 0
        a = np.bincount(self.labels[ok], weights=self.areas[ok], minlength=len(self.names))
        return {name: float(a[k]) for k, name in enumerate(self.names)}

    def to_open3d(self) -> Any:
        """The mesh as an Open3D tensor ``TriangleMesh`` with vertex attributes
        ``positions``, ``colors`` (float 0..1), ``normals``, ``label`` (int32),
        ``confidence`` (float32) and ``object`` (int32)."""
        import open3d as o3d
        t = o3d.core.Tensor
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = t(np.ascontiguousarray(self.points, np.float32))
        mesh.vertex.colors = t(self.colors.astype(np.float32) / 255.0)
        mesh.vertex.normals = t(np.ascontiguousarray(self.normals, np.float32))
        mesh.vertex["label"] = t(np.ascontiguousarray(self.labels, np.int32))
        mesh.vertex["confidence"] = t(np.ascontiguousarray(self.confidence, np.float32))
        mesh.vertex["object"] = t(np.ascontiguousarray(self.objects, np.int32))
        mesh.triangle.indices = t(np.ascontiguousarray(self.triangles, np.int32))
        return mesh


def _fill_unvoted(points: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Labels of unvoted vertices (-1) from their nearest voted vertex."""
    missing = labels < 0
    if not missing.any() or missing.all():
        return labels
    from scipy.spatial import cKDTree
    tree = cKDTree(points[~missing])
    _, idx = tree.query(points[missing])
    out = labels.copy()
    out[missing] = labels[~missing][idx]
    return out


def finish_map(capture: FusedCapture, structure: bool = False, weight_threshold: float = 1.0,
               max_walls: int | None = None, normal_smoothing: int = 3,
               layout_options: dict[str, Any] | None = None) -> LabeledMap:
    """The labeled map of a fused capture.

    Parameters
    ----------
    capture : pcseg.fusion.build.FusedCapture
    structure : bool
        The labels are structure labels (floor, ceiling, other, walls): decide the layout
        on the map.
    weight_threshold : float
        Voxels fused from fewer observations are not meshed.
    max_walls : int, optional
        Most walls of the layout (the largest are kept); default no limit.
    normal_smoothing : int
        Rounds of neighbour averaging of the normals the layout decides on
        (:func:`pcseg.fusion.objects.smooth_normals`); the map keeps the TSDF's normals.
    layout_options : dict, optional
        More keyword arguments of :func:`pcseg.fusion.layout.map_layout`.

    Returns
    -------
    LabeledMap
    """
    ms: dict[str, float] = {}
    t0 = time.perf_counter()
    surface = capture.grid.mesh(weight_threshold)
    ms["mesh"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    voted, confidence = surface.labels, surface.confidence
    labels = _fill_unvoted(surface.points, voted)
    cams = np.array([f.pose[:3, 3] for f in capture.frames]).reshape(-1, 3)
    alignment = map_alignment(surface.points, surface.normals, capture.up_hint, cams,
                              floor_mask=(labels == FLOOR) if structure else None)
    m = alignment.map_from_world
    points = transform_points(m, surface.points)
    normals = rotate_vectors(m, surface.normals)
    poses = [m @ f.pose for f in capture.frames]
    ms["align"] = (time.perf_counter() - t0) * 1e3
    areas = vertex_areas(points, surface.triangles)
    names = list(capture.names)
    layout = None
    if structure:
        t0 = time.perf_counter()
        camera_top = max((p[2, 3] for p in poses), default=1.5)
        layout_normals = smooth_normals(normals, surface.triangles, normal_smoothing)
        layout = map_layout(points, layout_normals, areas, labels, confidence, camera_top,
                            voxel_size_m=capture.grid.voxel_size_m,
                            **{"floor_normals": normals, **(layout_options or {})})
        if max_walls is not None and len(layout.walls) > max_walls:
            extra = layout.labels >= FIRST_WALL + max_walls
            layout.labels[extra] = OTHER
            layout.walls = layout.walls[:max_walls]
            layout.names = layout.names[:FIRST_WALL + max_walls]
        # Confidence: the share of the frames' votes for the vertex's structure class
        # (the map numbers its walls itself, so every wall channel votes for "wall").
        ev = surface.evidence
        by_class = np.concatenate([ev[:, :FIRST_WALL], ev[:, FIRST_WALL:].sum(1, keepdims=True)],
                                  axis=1)
        k = np.minimum(layout.labels, FIRST_WALL)
        total = by_class.sum(axis=1)
        confidence = np.where(total > 0, by_class[np.arange(len(k)), np.maximum(k, 0)]
                              / np.maximum(total, 1e-12), 0.0).astype(np.float32)
        labels, names = layout.labels, layout.names
        ms["layout"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    objects = mesh_components(labels, surface.triangles)
    ms["objects"] = (time.perf_counter() - t0) * 1e3
    return LabeledMap(points, surface.colors, normals, surface.triangles, labels.astype(np.int32),
                      confidence.astype(np.float32), objects, areas, names, alignment, poses,
                      layout, ms)
