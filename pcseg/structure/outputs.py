"""All structure outputs of one frame: legend.json, structure.ply / .glb and the views.

:func:`write_structure_outputs` fits the planes of the structure regions
(:func:`pcseg.structure.planes.region_planes`), runs the wall/floor check
(:func:`pcseg.structure.check.wall_floor_check`), writes the legend (:func:`legend`), the
plane patches (:mod:`pcseg.structure.meshes`) and, when rendering, the views
(:func:`pcseg.structure.views.write_views`), and returns the summary entries.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.atomic import write_text
from pcseg.cloud.gravity import GravityEstimate
from pcseg.output.palette import INVALID_RGB, label_palette
from pcseg.structure import meshes
from pcseg.structure.check import wall_floor_check
from pcseg.structure.params import CLASS_IDS
from pcseg.structure.planes import region_planes
from pcseg.structure.views import write_views

if TYPE_CHECKING:
    from pcseg.io import Frame
    from pcseg.output.render import CloudRenderer
    from pcseg.pipeline.frame import FrameResult

log = logging.getLogger(__name__)


def legend(names: Sequence[str], ids: Sequence[int] | None = None,
           labels: np.ndarray | None = None) -> dict[str, Any]:
    """The ``legend.json`` side-car: label names, class ids, colours and pixel counts.

    Parameters
    ----------
    names : sequence of str
        Label names by index.
    ids : sequence of int, optional
        Class id of each label (:attr:`pcseg.structure.model.StructureModel.ids`).
    labels : (H, W) int, optional
        Label indices, -1 where invalid: the pixel counts.

    Returns
    -------
    dict
        ``format``, ``version``, ``labels_png``, ``invalid_rgb``, ``labels`` (one entry
        per label) and ``classes`` (class id to class name).
    """
    palette = label_palette(len(names))
    counts = None
    if labels is not None:
        labels = np.asarray(labels)
        counts = np.bincount(labels[labels >= 0], minlength=len(names))
    entries = []
    for k, name in enumerate(names):
        e = {"label": k, "name": str(name), "color_rgb": palette[k].tolist()}
        if ids is not None:
            e["id"] = int(ids[k])
        if counts is not None:
            e["pixels"] = int(counts[k])
        entries.append(e)
    return {"format": "pcseg-legend", "version": 1,
            "labels_png": "label index + 1 (0 = no label)",
            "invalid_rgb": list(INVALID_RGB), "labels": entries,
            "classes": {str(v): k for k, v in CLASS_IDS.items()}}


def write_structure_outputs(out: str | Path, frame: Frame, result: FrameResult,
                            gravity: GravityEstimate, render: bool = True,
                            view_size: tuple[int, int] = (640, 480),
                            renderer: CloudRenderer | None = None,
                            ) -> tuple[dict[str, str | None], dict[str, Any]]:
    """views.png, structure.glb, structure.ply and legend.json of a structure labeling.

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing).
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
        From :func:`pcseg.structure.labeling.label_structure` (or ``label_frame`` with a
        StructureModel).
    gravity : pcseg.cloud.gravity.GravityEstimate
    render : bool
        Write views.png and render.png (the camera view alone), with one renderer (needs
        offscreen rendering).
    view_size : (int, int)
        Width and height of each view.
    renderer : pcseg.output.render.CloudRenderer, optional
        Reused for the views (one renderer per process is best).

    Returns
    -------
    outputs : dict
        File names written (``views`` is None when not rendered; ``structure_glb`` is None
        when there is no structure patch).
    summary : dict
        ``gravity``, ``walls``, ``planes`` (one per connected structure region),
        ``wall_floor_check``, ``world_from_camera`` (the glb frame) and, if rendering
        failed, ``render_error``.
    """
    out = Path(out)
    model = result.model
    names, labels, cloud = list(result.names), result.labels, result.cloud
    fits = region_planes(labels, names, cloud, gravity)
    check = wall_floor_check(labels, names, cloud, gravity)
    (log.info if check["pass"] else log.warning)(
        "wall/floor check %s%s", "passed" if check["pass"] else "FAILED: ",
        "" if check["pass"] else "; ".join(check["failures"]))
    outputs = {}
    write_text(out / "legend.json", json.dumps(legend(names, getattr(model, "ids", None), labels),
                                               indent=1) + "\n")
    outputs["legend"] = "legend.json"
    n_faces = meshes.write_structure_ply(out / "structure.ply", fits, len(names))
    outputs["structure_ply"] = "structure.ply"
    n_glb = meshes.write_structure_glb(out / "structure.glb", fits, len(names), gravity)
    outputs["structure_glb"] = "structure.glb" if n_glb else None
    summary = {"gravity": gravity.to_json(),
               "walls": [w.to_json() for w in getattr(model, "walls", [])],
               "planes": [f.to_json() for f in fits], "patch_faces": n_faces,
               "wall_floor_check": check,
               "world_from_camera": meshes.gravity_frame(gravity).tolist()}
    outputs["views"] = None
    if render:
        try:
            intrinsics = frame.intrinsics if frame.intrinsics.fy > 0 else None
            write_views(out / "views.png", labels, names, cloud, gravity, intrinsics,
                        view_size, renderer, camera_path=out / "render.png")
            outputs["views"], outputs["render"] = "views.png", "render.png"
        except RuntimeError as exc:  # RenderError: no offscreen rendering here
            log.error("views.png and render.png not written: %s", exc)
            summary["render_error"] = str(exc)
    return outputs, summary
