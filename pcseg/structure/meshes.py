"""Planar patches of the structure regions as meshes, and the files they are written to.

The outlines of :func:`pcseg.structure.planes.region_planes` are triangulated as fans and
exported with trimesh:

``structure.ply``
    All patches as one mesh in the **camera frame** of the frame (like ``cloud.ply``:
    x right, y down, z forward, metres), with vertex colours of the label palette
    (:func:`write_structure_ply`).
``structure.glb``
    One mesh per patch (named ``"<label name>#<region>"``) in a **gravity-aligned
    frame** (glTF's +Y up, floor at y = 0 below the camera, -Z the camera's levelled
    viewing direction, see :func:`gravity_frame`), with a double-sided material of the
    label colour, so that viewers show the room upright (:func:`write_structure_glb`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pcseg.atomic import write_bytes
from pcseg.cloud.gravity import GravityEstimate
from pcseg.output.palette import label_palette
from pcseg.output.render import view_axes
from pcseg.structure.planes import PlaneFit

if TYPE_CHECKING:
    import trimesh

log = logging.getLogger(__name__)


def gravity_frame(gravity: GravityEstimate) -> np.ndarray:
    """Camera-to-world transform of a gravity-aligned, glTF-style world frame.

    World +Y is up, -Z the camera's viewing direction levelled, +X to the camera's right;
    the origin is on the floor below the camera (or at the camera without a floor).

    Parameters
    ----------
    gravity : pcseg.cloud.gravity.GravityEstimate

    Returns
    -------
    (4, 4) float64
        ``p_world = T @ [p_camera, 1]``.
    """
    up = np.asarray(gravity.up, np.float64)
    _, forward = view_axes("top", up)  # the levelled viewing direction
    right = np.cross(forward, up)
    t = np.eye(4)
    t[:3, :3] = np.stack([right, up, -forward])
    height = gravity.camera_height_m
    t[1, 3] = height if height is not None else 0.0
    return t


def _meshes(fits, palette):
    """(name, camera-frame mesh, rgba) of each fit, coloured by ``palette[label]``."""
    import trimesh

    meshes = []
    for fit in fits:
        m = len(fit.outline)
        faces = np.stack([np.zeros(m - 2, np.int64), np.arange(1, m - 1), np.arange(2, m)], 1)
        rgba = np.concatenate([palette[fit.label], [255]]).astype(np.uint8)
        mesh = trimesh.Trimesh(fit.outline.copy(), faces, process=False,
                               vertex_colors=np.tile(rgba, (m, 1)))
        meshes.append((f"{fit.name}#{fit.region}", mesh, rgba))
    return meshes


def structure_meshes(fits: Sequence[PlaneFit], n_labels: int,
                     ) -> list[tuple[str, trimesh.Trimesh, np.ndarray]]:
    """The patches as trimesh objects.

    Parameters
    ----------
    fits : sequence of pcseg.structure.planes.PlaneFit
    n_labels : int
        For the label palette.

    Returns
    -------
    list of (name, trimesh.Trimesh, rgba (4,) uint8)
        Camera-frame vertices, vertex colours set.
    """
    if not fits:
        return []
    return _meshes(fits, label_palette(max(n_labels, max(f.label for f in fits) + 1)))


def write_structure_ply(path: str | Path, fits: Sequence[PlaneFit], n_labels: int) -> int:
    """All patches as one camera-frame PLY mesh with vertex colours, atomically.

    Parameters
    ----------
    path : str or Path
    fits : sequence of pcseg.structure.planes.PlaneFit
    n_labels : int
        For the label palette.

    Returns
    -------
    int
        Number of faces written.
    """
    import trimesh

    meshes = [m for _, m, _ in structure_meshes(fits, n_labels)]
    mesh = trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()
    write_bytes(path, mesh.export(file_type="ply"))
    log.info("wrote %s (%d patches)", path, len(meshes))
    return int(len(mesh.faces))


def write_structure_glb(path: str | Path, fits: Sequence[PlaneFit], n_labels: int,
                        gravity: GravityEstimate) -> int:
    """One mesh per patch in the gravity-aligned frame (:func:`gravity_frame`), atomically.

    Parameters
    ----------
    path : str or Path
    fits : sequence of pcseg.structure.planes.PlaneFit
    n_labels : int
        For the label palette.
    gravity : pcseg.cloud.gravity.GravityEstimate

    Returns
    -------
    int
        Number of patches written (0: nothing to write, no file).
    """
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    scene = trimesh.Scene()
    transform = gravity_frame(gravity)
    for name, mesh, rgba in structure_meshes(fits, n_labels):
        mesh = mesh.copy()
        mesh.apply_transform(transform)
        mesh.visual = TextureVisuals(material=PBRMaterial(
            name=name, baseColorFactor=rgba, doubleSided=True, metallicFactor=0.0,
            roughnessFactor=1.0))
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    if not scene.geometry:
        log.warning("%s not written: no structure patch", path)
        return 0
    write_bytes(path, scene.export(file_type="glb"))
    log.info("wrote %s (%d patches)", path, len(scene.geometry))
    return len(scene.geometry)
