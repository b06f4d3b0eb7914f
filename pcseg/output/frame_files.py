"""The files of one labeled frame: what ``pcseg label`` (and ``LabelResult.save``) write.

:func:`save_frame` writes every file of one labeled frame into a folder: labels.png,
overlay.png, cloud.ply (:func:`write_label_files`), optionally regions/*.ply, the offscreen
pictures (render.png; in structure mode views.png, structure.glb / .ply and legend.json
through :func:`pcseg.structure.write_structure_outputs`) and summary.json last
(:func:`frame_summary`, ``"status": "complete"``). It writes them into a temporary sibling
of the folder and puts that in place, replacing an earlier pcseg output there as a whole
(:mod:`pcseg.output.run_folder`), so the folder never mixes two runs.
``pcseg sequence`` writes the same label files per frame (:func:`write_label_files`) and
the same pictures of its last frame (:func:`write_pictures`). :func:`read_prev_labels`
reads a labels.png back as the previous frame's labels of the inter-frame term.

A picture that cannot be rendered (no offscreen rendering on the machine) does not stop
the other files: the error is returned (and written into summary.json as
``render_error``) for the caller to report.
"""

from __future__ import annotations

import logging
import platform
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.atomic import write_json
from pcseg.errors import InputError
from pcseg.output.components import label_components
from pcseg.output.images import write_labels_png, write_overlay
from pcseg.output.palette import colorize, label_palette
from pcseg.output.ply import check_ply_colors, write_ply, write_region_plys
from pcseg.output.render import render_views, write_render
from pcseg.output.run_folder import staged_folder, summary_head

if TYPE_CHECKING:
    from pcseg.cloud.gravity import GravityEstimate
    from pcseg.io import Frame
    from pcseg.pipeline.config import LabelConfig
    from pcseg.pipeline.frame import FrameResult

log = logging.getLogger(__name__)

__all__ = ["Pictures", "read_prev_labels", "write_label_files", "write_camera_render",
           "write_pictures", "frame_summary", "save_frame"]


def read_prev_labels(path: str | Path, shape: tuple[int, int], n_labels: int) -> np.ndarray:
    """A labels.png written by pcseg, as the previous frame's labels.

    Parameters
    ----------
    path : str or Path
        16-bit PNG holding label + 1 (0: no label).
    shape : (int, int)
        (H, W) of the frame the labels are for.
    n_labels : int
        Labels of the model; a larger label is an error.

    Returns
    -------
    labels : (H, W) int32
        -1 where there is no label.

    Raises
    ------
    InputError
        When the file is not a 16-bit PNG, has another size or uses too many labels.
    """
    from pcseg.io import read_depth_raw
    raw = read_depth_raw(path) if str(path).lower().endswith(".png") else None
    if raw is None or raw.dtype != np.uint16:
        raise InputError(f"previous labels {str(path)!r} must be a 16-bit labels.png written "
                         "by pcseg")
    if raw.shape != tuple(shape):
        raise InputError(f"previous labels {str(path)!r} are {raw.shape[1]}x{raw.shape[0]} but "
                         f"the frame is {shape[1]}x{shape[0]}")
    labels = raw.astype(np.int32) - 1
    if labels.max() >= n_labels:
        raise InputError(f"previous labels {str(path)!r} use label {labels.max()} but the model "
                         f"has {n_labels} labels")
    return labels


def write_label_files(out: str | Path, frame: Frame, result: FrameResult,
                      per_region: bool = False, min_region_points: int = 500,
                      ply_colors: str = "photo") -> dict[str, Any]:
    """labels.png, overlay.png, cloud.ply and, with ``per_region``, regions/*.ply.

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing).
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
    per_region : bool
        Also write one PLY per connected labeled region into ``out/regions/``.
    min_region_points : int
        Smallest region written with ``per_region``.
    ply_colors : {"photo", "labels"}
        Vertex colours of the PLY files: the frame's colour image, or the label palette
        (:func:`pcseg.output.palette.colorize`; dark grey
        :data:`pcseg.output.palette.INVALID_RGB` for unlabeled points).

    Returns
    -------
    outputs : dict
        File names relative to ``out`` (``labels``, ``overlay``, ``cloud``, ``regions``)
        and ``cloud_points``, the vertices of cloud.ply.

    Raises
    ------
    InputError
        When ``ply_colors`` is not one of :data:`pcseg.output.ply.PLY_COLORS`; nothing is written.
    """
    check_ply_colors(ply_colors)
    out = Path(out)
    labels, names = result.output_labels()
    colors = frame.color if ply_colors == "photo" else colorize(labels)
    cloud = result.cloud
    components = label_components(labels)
    comments = [f"label {k} {n}" for k, n in enumerate(names)]
    write_labels_png(out / "labels.png", labels)
    write_overlay(out / "overlay.png", frame.color, labels, names)
    comments.append(f"vertex colors {ply_colors}")
    n_points = write_ply(out / "cloud.ply", cloud.points, colors, cloud.normals,
                         labels, components, cloud.valid, comments)
    outputs: dict[str, Any] = {"labels": "labels.png", "overlay": "overlay.png",
                               "cloud": "cloud.ply", "cloud_points": n_points}
    if per_region:
        regions = write_region_plys(out / "regions", cloud.points, colors,
                                    cloud.normals, labels, components, cloud.valid,
                                    min_region_points, names)
        outputs["regions"] = [{**r, "file": f"regions/{Path(r['file']).name}"} for r in regions]
    return outputs


def write_camera_render(path: str | Path, frame: Frame, result: FrameResult) -> str:
    """render.png: the labeled cloud seen from the capturing camera, with a legend.

    Parameters
    ----------
    path : str or Path
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult

    Returns
    -------
    name : str
        The file's name.

    Raises
    ------
    pcseg.output.render.RenderError
        When offscreen rendering is unavailable on this machine.
    """
    cloud = result.cloud
    v = cloud.valid
    labels, names = result.output_labels()
    images = render_views(cloud.points[v], colorize(labels)[v], ("camera",),
                          intrinsics=frame.intrinsics if frame.intrinsics.fy > 0 else None)
    write_render(path, images, legend=(names, label_palette(len(names))))
    return Path(path).name


@dataclass
class Pictures:
    """What :func:`write_pictures` wrote.

    Attributes
    ----------
    outputs : dict
        File names relative to the folder (``render``; in structure mode ``legend``,
        ``structure_ply``, ``structure_glb``, ``views``).
    structure : dict or None
        The structure summary of :func:`pcseg.structure.write_structure_outputs`
        (structure mode only).
    render_error : str or None
        Why a picture could not be rendered.
    timings_ms : dict of str -> float
        ``render`` or ``structure outputs``.
    """

    outputs: dict[str, Any] = field(default_factory=dict)
    structure: dict[str, Any] | None = None
    render_error: str | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)


def write_pictures(out: str | Path, frame: Frame, result: FrameResult,
                   gravity: GravityEstimate | None = None, render: bool = True) -> Pictures:
    """render.png, or in structure mode the structure files and views.png.

    Parameters
    ----------
    out : str or Path
        Output folder.
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
    gravity : GravityEstimate, optional
        Given for a structure labeling: the structure files are written (and views.png,
        which holds the camera view, instead of render.png).
    render : bool
        Render the offscreen pictures.

    Returns
    -------
    Pictures
        A failed render is not raised but returned as ``render_error`` (and logged).
    """
    out = Path(out)
    pictures = Pictures()
    if render and gravity is None:  # structure mode renders all views at once
        t0 = time.perf_counter()
        try:
            pictures.outputs["render"] = write_camera_render(out / "render.png", frame, result)
        except RuntimeError as exc:  # RenderError: no offscreen rendering on this machine
            pictures.render_error = str(exc)
            log.error("render.png not written: %s", exc)
        pictures.timings_ms["render"] = (time.perf_counter() - t0) * 1e3
    if gravity is not None:
        from pcseg.structure import write_structure_outputs
        t0 = time.perf_counter()
        extra, pictures.structure = write_structure_outputs(out, frame, result, gravity,
                                                            render=render)
        pictures.outputs.update(extra)
        pictures.render_error = pictures.structure.get("render_error")
        pictures.timings_ms["structure outputs"] = (time.perf_counter() - t0) * 1e3
    return pictures


def frame_summary(frame: Frame, result: FrameResult, outputs: Mapping[str, Any],
                  timings: Mapping[str, float], inputs: Mapping[str, Any] | None = None,
                  parameters: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The content of summary.json for one labeled frame.

    Parameters
    ----------
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
    outputs : dict
        The files written (:func:`write_label_files`, :attr:`Pictures.outputs`).
    timings : dict of str -> float
        Milliseconds per stage.
    inputs : dict, optional
        Where the frame came from and how it was read (``color``, ``depth``,
        ``depth_scale``, ``depth_max_m``, ``model``, ``prev_labels``, ``labels``).
    parameters : dict, optional
        The labeling's parameters (``LabelConfig.to_dict()``).

    Returns
    -------
    summary : dict
        ``pcseg_output`` and ``status`` (``"complete"``; :func:`summary_head`),
        ``inputs``, ``image``, ``intrinsics``, ``parameters``, ``labels`` (id, name,
        colour and pixels of each label), ``edge_regions``, ``energy``, ``energy_parts``,
        ``energy_trace``, ``level_ms``, ``timings_ms``, ``outputs`` and ``versions``.
    """
    import open3d
    out_labels, names = result.output_labels()
    ids = list(dict.fromkeys(result.model.ids)) if len(names) < result.model.n_labels \
        else list(result.model.ids)
    palette = label_palette(len(names))
    counts = np.bincount(out_labels[out_labels >= 0], minlength=len(names))
    labels = [{"label": k, "id": ids[k], "name": names[k], "color_rgb": palette[k].tolist(),
               "pixels": int(counts[k])} for k in range(len(names))]
    intr = frame.intrinsics
    return {
        **summary_head("complete"),
        "inputs": dict(inputs or {}),
        "image": {"width": intr.width, "height": intr.height,
                  "valid_pixels": int(result.cloud.valid.sum())},
        "intrinsics": {"fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy},
        "parameters": dict(parameters or {}),
        "labels": labels,
        "edge_regions": result.features.n_regions,
        "energy": result.energy,
        "energy_parts": result.parts,
        "energy_trace": [{"round": r, "level": lvl, "energy": e} for r, lvl, e in result.trace],
        "level_ms": {str(k): v for k, v in result.level_ms.items()},
        "timings_ms": dict(timings),
        "outputs": dict(outputs),
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "open3d": open3d.__version__},
    }


def save_frame(out: str | Path, frame: Frame, result: FrameResult, *,
               gravity: GravityEstimate | None = None, per_region: bool = False,
               min_region_points: int = 500, render: bool = True,
               inputs: Mapping[str, Any] | None = None, config: LabelConfig | None = None,
               timings: Mapping[str, float] | None = None,
               started: float | None = None, overwrite: bool = False,
               staged: bool = True, ply_colors: str = "photo") -> dict[str, Any]:
    """Write every file of one labeled frame, summary.json last, as one folder.

    The files are written into a temporary sibling of ``out`` that replaces ``out`` when
    complete (:class:`pcseg.output.run_folder.RunFolder`): an earlier pcseg output there
    is replaced as a whole; a failure or interrupt leaves ``out`` as it was.

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing): empty, missing or an earlier pcseg output.
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
    gravity : GravityEstimate, optional
        The gravity of a structure labeling: the structure files are written too.
    per_region : bool
        Also write regions/*.ply, one per connected labeled region.
    min_region_points : int
        Smallest region written with ``per_region``.
    render : bool
        Render render.png (structure mode: views.png).
    inputs : dict, optional
        ``inputs`` of summary.json (see :func:`frame_summary`).
    config : LabelConfig, optional
        Its parameters are summary.json's ``parameters``.
    timings : dict of str -> float, optional
        Milliseconds of the stages so far (reading, labeling); the writing stages and
        ``total`` are added.
    started : float, optional
        ``time.perf_counter()`` when the work on the frame began: ``total`` counts from
        there. Default: ``total`` is the sum of the stages.
    overwrite : bool
        Replace ``out`` even when it is a non-empty folder that is not a pcseg output.
    staged : bool
        False: write into ``out`` directly (its caller stages it, like ``pcseg batch``).
    ply_colors : {"photo", "labels"}
        Vertex colours of cloud.ply and regions/ (see :func:`write_label_files`).

    Returns
    -------
    outputs : dict
        The ``outputs`` of summary.json, and ``render_error`` when a picture could not be
        rendered.

    Raises
    ------
    InputError
        When ``out`` is a file, under a file, not writable, or a non-empty folder that is
        not a pcseg output (without ``overwrite``), or for a ``ply_colors`` not in
        :data:`pcseg.output.ply.PLY_COLORS`; nothing is written.
    """
    check_ply_colors(ply_colors)  # before the folder is staged
    with staged_folder(out, overwrite, staged) as folder:
        return _write_frame(folder, frame, result, gravity, per_region, min_region_points,
                            render, inputs, config, timings, started, ply_colors)


def _write_frame(out: Path, frame, result, gravity, per_region, min_region_points, render,
                 inputs, config, timings, started, ply_colors) -> dict[str, Any]:
    timings = dict(timings or {})
    t0 = time.perf_counter()
    outputs = write_label_files(out, frame, result, per_region, min_region_points,
                                ply_colors)
    timings["export"] = (time.perf_counter() - t0) * 1e3
    pictures = write_pictures(out, frame, result, gravity, render)
    outputs.update(pictures.outputs)
    timings.update(pictures.timings_ms)
    timings["total"] = (time.perf_counter() - started) * 1e3 if started is not None \
        else sum(timings.values())
    summary = frame_summary(frame, result, outputs, timings, inputs,
                            config.to_dict() if config is not None else None)
    if pictures.render_error:
        summary["render_error"] = pictures.render_error
    if pictures.structure is not None:
        summary["structure"] = pictures.structure
    write_json(out / "summary.json", summary)
    if pictures.render_error:
        return {**outputs, "render_error": pictures.render_error}
    return outputs
