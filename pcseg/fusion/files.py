"""The files of a labeled map (:func:`write_map_files`), all in the map frame:

``map.ply``
    The labeled triangle mesh (:func:`pcseg.fusion.mesh_ply.write_map_ply`).
``map_points.ply``
    Its vertices as a point cloud with the ``object`` id (connected region).
``objects/``
    Structure mode: ``floor.ply``, ``ceiling.ply``, ``wall-J.ply`` and one
    ``other-NNN.ply`` per connected ``other`` object; segments mode: one
    ``<name>-NNN.ply`` per connected region. Objects smaller than ``min_object_vertices``
    are left out.
``trajectory.json``, ``poses.txt``
    The fused frames' camera-to-map poses (Open3D ``PinholeCameraTrajectory``; TUM).
``floorplan.png``, ``views.png``
    Top-view plan; offscreen renders (perspective, top, side).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.fusion.floorplan import floorplan_image
from pcseg.fusion.labeled_map import LabeledMap
from pcseg.fusion.mesh_ply import write_map_ply
from pcseg.fusion.objects import submesh
from pcseg.fusion.trajectory import write_trajectory_json, write_tum_poses
from pcseg.io import Intrinsics
from pcseg.output.images import write_image
from pcseg.output.palette import label_palette
from pcseg.output.ply import PLY_COLORS

log = logging.getLogger(__name__)

__all__ = ["PLY_COLORS", "write_map_files", "vertex_colors"]

_STRUCTURE_CLASSES = ("floor", "ceiling")


def vertex_colors(lmap: LabeledMap, ply_colors: str = "photo") -> np.ndarray:
    """(N, 3) uint8 colours of the map's vertices: fused RGB or label palette colours."""
    if ply_colors == "photo":
        return lmap.colors
    palette = label_palette(max(len(lmap.names), 1))
    out = np.full((len(lmap.labels), 3), 128, np.uint8)
    ok = lmap.labels >= 0
    out[ok] = palette[np.clip(lmap.labels[ok], 0, len(palette) - 1)]
    return out


def _file_stem(name: str) -> str:
    """A label name as a file name: runs of other characters than ``A-Za-z0-9_-`` -> ``-``."""
    return re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-") or "label"


def _object_files(lmap: LabeledMap, structure: bool, min_vertices: int
                  ) -> list[tuple[str, np.ndarray, int, int | None]]:
    """(file name, vertex mask, label, object id or None) of each object PLY."""
    files = []
    for k, label_name in enumerate(lmap.names):
        name = _file_stem(label_name)
        mask = lmap.labels == k
        if not mask.any():
            continue
        if structure and (label_name in _STRUCTURE_CLASSES or label_name.startswith("wall-")):
            if mask.sum() >= min_vertices:
                files.append((f"{name}.ply", mask, k, None))
            continue
        ids, counts = np.unique(lmap.objects[mask], return_counts=True)
        for obj, count in zip(ids.tolist(), counts.tolist()):
            if obj >= 0 and count >= min_vertices:
                files.append((f"{name}-{obj:03d}.ply", lmap.objects == obj, k, obj))
    return files


def write_map_files(out: str | Path, lmap: LabeledMap, intrinsics: Intrinsics,
                    timestamps: Sequence[float], *, structure: bool = False,
                    ply_colors: str = "photo", render: bool = True,
                    min_object_vertices: int = 200) -> dict[str, Any]:
    """Write the map's files into ``out`` (see the module docstring); not summary.json.

    Parameters
    ----------
    out : str or Path
        Folder (created).
    lmap : LabeledMap
    intrinsics : pcseg.io.Intrinsics
        Of the frames (for trajectory.json).
    timestamps : sequence of float
        Of the fused frames, seconds (poses.txt).
    structure : bool
        Structure labels (the object files are named by class).
    ply_colors : {"photo", "labels"}
    render : bool
        Write views.png.
    min_object_vertices : int

    Returns
    -------
    dict
        ``files`` (names written), ``objects`` (one dict per object file: file, label,
        name, object, vertices, area_m2, centroid), ``render_error`` (or None).
    """
    out = Path(out)
    colors = vertex_colors(lmap, ply_colors)
    comments = ["pcseg map: map frame, z up, floor at z = 0, metres",
                f"vertex colors {ply_colors}"]
    write_map_ply(out / "map.ply", lmap.points, colors, lmap.normals, lmap.labels,
                  lmap.confidence, triangles=lmap.triangles, names=lmap.names,
                  comments=comments)
    write_map_ply(out / "map_points.ply", lmap.points, colors, lmap.normals, lmap.labels,
                  lmap.confidence, objects=lmap.objects, names=lmap.names, comments=comments)
    files = ["map.ply", "map_points.ply"]
    objects = []
    for file, mask, k, obj in _object_files(lmap, structure, min_object_vertices):
        verts, tris = submesh(mask, lmap.triangles)
        write_map_ply(out / "objects" / file, lmap.points[verts], colors[verts],
                      lmap.normals[verts], lmap.labels[verts], lmap.confidence[verts],
                      objects=lmap.objects[verts], triangles=tris, names=lmap.names,
                      comments=comments)
        objects.append({"file": f"objects/{file}", "label": k, "name": lmap.names[k],
                        "object": obj, "vertices": int(len(verts)),
                        "area_m2": float(lmap.areas[verts].sum()),
                        "centroid": lmap.points[verts].mean(axis=0).astype(float).tolist()})
    files += [o["file"] for o in objects]
    write_trajectory_json(out / "trajectory.json", intrinsics, lmap.camera_poses)
    write_tum_poses(out / "poses.txt", timestamps, lmap.camera_poses)
    files += ["trajectory.json", "poses.txt"]
    cams = np.array([p[:3, 3] for p in lmap.camera_poses]).reshape(-1, 3)
    camera_top = float(cams[:, 2].max()) if len(cams) else 1.5
    walls = [k for k, n in enumerate(lmap.names) if n.startswith("wall-")] if structure else []
    plan = floorplan_image(lmap.points, lmap.labels, lmap.names, cams, wall_labels=walls,
                           floor_label=0 if structure else None,
                           max_height_m=camera_top + 0.3)
    write_image(out / "floorplan.png", plan)
    files.append("floorplan.png")
    render_error = None
    if render:
        from pcseg.fusion.views import write_map_views
        from pcseg.output.render import RenderError
        try:
            write_map_views(out / "views.png", lmap.points, lmap.labels, lmap.names,
                            camera_top)
            files.append("views.png")
        except RenderError as exc:
            render_error = str(exc)
            log.warning("views.png not written: %s", exc)
    return {"files": files, "objects": objects, "render_error": render_error}
