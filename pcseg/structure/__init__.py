"""Structure labels: floor, ceiling, one label per wall direction, and other.

In data-flow order: :mod:`pcseg.structure.params` (label layout, class ids,
:class:`StructureParams`), :mod:`pcseg.structure.walls` (wall directions and their planes,
:func:`find_walls`), :mod:`pcseg.structure.model` (:class:`StructureModel`, its geometric
and colour unaries), :mod:`pcseg.structure.labeling` (gravity + model + ``label_frame``:
:func:`label_structure`), :mod:`pcseg.structure.check` (the wall/floor check),
:mod:`pcseg.structure.planes` (plane fits of the structure regions),
:mod:`pcseg.structure.meshes` (their patches as structure.ply / structure.glb),
:mod:`pcseg.structure.views` (camera, top and side views, views.png) and
:mod:`pcseg.structure.outputs` (legend.json and every structure file of a frame).
"""

from pcseg.structure.check import CHECK_THRESHOLDS, wall_floor_check
from pcseg.structure.labeling import label_structure, prepare_structure
from pcseg.structure.meshes import (
    gravity_frame,
    structure_meshes,
    write_structure_glb,
    write_structure_ply,
)
from pcseg.structure.model import StructureModel, fit_colors, geometric_unaries, structure_model
from pcseg.structure.outputs import legend, write_structure_outputs
from pcseg.structure.params import CEILING, CLASS_IDS, FIRST_WALL, FLOOR, OTHER, StructureParams
from pcseg.structure.planes import PlaneFit, is_structure_name, plane_patch, region_planes
from pcseg.structure.views import cutaway_mask, render_structure_views, write_views
from pcseg.structure.walls import Wall, find_walls, pixel_area_m2

__all__ = [
    # params
    "FLOOR", "CEILING", "OTHER", "FIRST_WALL", "CLASS_IDS", "StructureParams",
    # walls
    "Wall", "find_walls", "pixel_area_m2",
    # model
    "StructureModel", "geometric_unaries", "fit_colors", "structure_model",
    # labeling
    "prepare_structure", "label_structure",
    # check
    "CHECK_THRESHOLDS", "wall_floor_check",
    # planes, meshes
    "PlaneFit", "is_structure_name", "plane_patch", "region_planes",
    "gravity_frame", "structure_meshes", "write_structure_ply", "write_structure_glb",
    # views, outputs
    "cutaway_mask", "render_structure_views", "write_views",
    "legend", "write_structure_outputs",
]
