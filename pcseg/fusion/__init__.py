"""Fusion of a labeled capture into one labeled 3D map (``pcseg map``, ``pcseg.map``).

In data-flow order: :mod:`~pcseg.fusion.grid` (:class:`LabelGrid`: Open3D's tensor
``VoxelBlockGrid`` with per-voxel label votes), :mod:`~pcseg.fusion.trajectory` (poses
from the layout or chained odometry; trajectory.json, poses.txt),
:mod:`~pcseg.fusion.build` (label and fuse frame by frame: :func:`fuse_capture`),
:mod:`~pcseg.fusion.alignment` (the map frame: z up, floor at z = 0),
:mod:`~pcseg.fusion.layout` (floor / ceiling / walls decided on the map),
:mod:`~pcseg.fusion.objects` (connected regions), :mod:`~pcseg.fusion.labeled_map`
(:class:`LabeledMap`, :func:`finish_map`), :mod:`~pcseg.fusion.quality` (plane fits),
:mod:`~pcseg.fusion.mesh_ply`, :mod:`~pcseg.fusion.floorplan`, :mod:`~pcseg.fusion.views`
and :mod:`~pcseg.fusion.files` (the files), :mod:`~pcseg.fusion.job` (:func:`map_job`)
and :mod:`~pcseg.fusion.front` (:func:`map`, the front door).
"""

from pcseg.fusion.alignment import (
    Alignment,
    map_alignment,
    rotate_vectors,
    transform_points,
    transform_points_back,
)
from pcseg.fusion.build import FusedCapture, FusedFrame, auto_label_stride, fuse_capture
from pcseg.fusion.files import PLY_COLORS, write_map_files
from pcseg.fusion.floorplan import floorplan_image
from pcseg.fusion.front import map
from pcseg.fusion.grid import LabelGrid, Surface, evidence_labels
from pcseg.fusion.job import MapJobResult, build_labeled_map, map_job
from pcseg.fusion.labeled_map import LabeledMap, finish_map
from pcseg.fusion.layout import MapLayout, MapWall, map_layout
from pcseg.fusion.mesh_ply import write_map_ply
from pcseg.fusion.objects import mesh_components, submesh, vertex_areas
from pcseg.fusion.quality import plane_fits
from pcseg.fusion.trajectory import PoseTracker, write_trajectory_json, write_tum_poses

__all__ = [
    "LabelGrid", "Surface", "evidence_labels",
    "PoseTracker", "write_trajectory_json", "write_tum_poses",
    "FusedCapture", "FusedFrame", "fuse_capture", "auto_label_stride",
    "Alignment", "map_alignment", "transform_points", "transform_points_back", "rotate_vectors",
    "MapLayout", "MapWall", "map_layout",
    "mesh_components", "submesh", "vertex_areas",
    "LabeledMap", "finish_map", "plane_fits",
    "write_map_ply", "floorplan_image", "PLY_COLORS", "write_map_files",
    "MapJobResult", "map_job", "build_labeled_map", "map",
]
