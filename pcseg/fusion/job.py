"""``pcseg map`` without the command line: :func:`map_job` (options mapping -> files) and
:func:`build_labeled_map` (options mapping -> :class:`~pcseg.fusion.LabeledMap`).

The options are those of :mod:`pcseg.pipeline.options` for the command ``map``: the
input, reading and model options of ``pcseg sequence`` (``--labels structure`` by
default) and the map's own (``voxel_size``, ``sdf_trunc``, ``fuse_every``,
``label_stride``, ``weight_threshold``, ``ply_colors``). With ``fuse_every`` n only every
n-th listed frame is read, labeled and fused (:func:`~pcseg.fusion.build.keyframe_listing`);
the frames between are never read. The job writes into a temporary
sibling of ``out`` that is put in place when everything is written
(:class:`pcseg.output.run_folder.RunFolder`); summary.json is written last.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.atomic import write_text
from pcseg.errors import EXIT_FAILED, EXIT_OK, InputError
from pcseg.fusion.build import FusedCapture, auto_label_stride, fuse_capture, keyframe_listing
from pcseg.fusion.labeled_map import LabeledMap, finish_map
from pcseg.pipeline import options as opts
from pcseg.pipeline.modes import sequence_config

log = logging.getLogger("pcseg.map")

__all__ = ["MapJobResult", "map_job", "build_labeled_map", "map_label_count"]

#: Wall labels a structure sequence can reach: the carried model may add wall directions
#: beyond ``--max-walls`` on later frames (``StructureModel.for_frame``'s own limit).
_CARRIED_MAX_WALLS = 8


@dataclass
class MapJobResult:
    """What :func:`map_job` wrote.

    Attributes
    ----------
    out : Path
    map : LabeledMap
    render_error : str or None
    """

    out: Path
    map: LabeledMap
    render_error: str | None = None

    @property
    def exit_status(self) -> int:
        """EXIT_OK, or EXIT_FAILED when views.png could not be rendered."""
        return EXIT_OK if not self.render_error else EXIT_FAILED


def map_label_count(o: Any, model: Any) -> int:
    """Label vote channels: 3 + the most walls (structure), the model's classes or K."""
    if o.labels == "structure":
        from pcseg.structure.params import FIRST_WALL
        return FIRST_WALL + max(o.max_walls, _CARRIED_MAX_WALLS)
    return model.n_labels if model is not None else o.segments


def _resolve(options: Mapping[str, Any]) -> Any:
    from pcseg.io.headers import set_max_pixels
    o = opts.resolve("map", options)
    set_max_pixels(o.max_pixels)
    opts.check_labels_options(o)
    from pcseg.output.ply import check_ply_colors
    check_ply_colors(o.ply_colors)
    return o


def _fuse(o: Any, on_step: Any = None) -> tuple[FusedCapture, Any]:
    """Open the input, label and fuse its keyframes; (capture, sequence)."""
    from pcseg.pipeline.jobs import _load_model, _open_input
    from pcseg.pipeline.modes import structure_model_maker
    from pcseg.pipeline.sequence import ListedFrames

    config = sequence_config(opts.label_config(o), o.labels)
    model = _load_model(o.model)
    seq = _open_input(o)
    stop = None if o.max_frames is None else o.start + o.max_frames
    listed = ListedFrames(seq, o.start, stop)
    if len(listed) < 2:
        raise InputError(f"{o.input}: {len(listed)} frame(s) to map (sequence has {len(seq)} "
                         f"frames, --start {o.start}); expected at least 2")
    in_range = len(listed)
    # The frames between keyframes are left out of the listing: never read nor decoded.
    # The first and the last frame are keyframes, so there are two.
    listed = keyframe_listing(listed, o.fuse_every)
    # The map's structure frames are refitted only when the tracked planes stop explaining
    # a frame (and every 30 frames), not after each turn of 10 degrees as in `pcseg
    # sequence`: its keyframes turn further than that apart, so each would be refitted, and
    # the validation maps (rooms 11-14, 40-49, 3 fps, every 2nd frame) lost with it (class
    # agreement 98.999 -> 98.96 %, room 43 99.47 -> 97.63); the map's layout does the rest.
    make_model = structure_model_maker(config, o.max_walls, prior=model,
                                       max_turn_deg=math.inf) \
        if o.labels == "structure" else None
    model = None if make_model else model  # a structure prior goes with make_model
    progress = None
    if not o.no_progress:
        from tqdm import tqdm
        progress = tqdm(total=len(listed), unit="frame", desc="pcseg map", file=sys.stderr)
    try:
        capture = fuse_capture(
            listed, config, n_labels=map_label_count(o, model), model=model,
            make_model=make_model, clique_mode=o.clique, later_rounds=o.later_rounds,
            use_poses=not o.no_poses, voxel_size_m=o.voxel_size, sdf_trunc_m=o.sdf_trunc,
            depth_max_m=o.depth_max, label_stride=o.label_stride, fuse_every=1,
            on_step=on_step, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    capture.skipped = [(n, r) for _, n, r in listed.skipped] + capture.skipped
    capture.between_keyframes = in_range - len(listed)
    if len(capture.frames) < 2:
        reasons = "; ".join(f"{n}: {r}" for n, r in capture.skipped[:3])
        raise InputError(f"{o.input}: {len(capture.frames)} usable frame(s) of "
                         f"{len(listed)}; expected at least 2 with a pose"
                         + (f" ({reasons})" if reasons else ""))
    return capture, seq


def build_labeled_map(options: Mapping[str, Any]) -> tuple[LabeledMap, FusedCapture]:
    """Label and fuse a sequence, and finish its map; nothing is written.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg map`` by name (``input`` required).

    Returns
    -------
    (LabeledMap, FusedCapture)

    Raises
    ------
    InputError
        For bad options or input, or fewer than two usable frames.
    """
    o = _resolve(options)
    capture, _ = _fuse(o)
    lmap = finish_map(capture, structure=o.labels == "structure",
                      weight_threshold=o.weight_threshold)
    return lmap, capture


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def map_job(options: Mapping[str, Any], out: str | Path, *, staged: bool = True
            ) -> MapJobResult:
    """``pcseg map``: a labeled 3D map of a whole capture, written into ``out``.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg map`` (:func:`pcseg.pipeline.options.options_of`), by name;
        ``input`` is required.
    out : str or Path
        Output folder: map.ply, map_points.ply, objects/, trajectory.json, poses.txt,
        floorplan.png, views.png, summary.json (and frames/<index>/ with ``every``).
    staged : bool
        False: write into ``out`` directly (the caller stages it).

    Returns
    -------
    MapJobResult

    Raises
    ------
    InputError
        For bad options, an ``out`` that cannot take the run, unreadable input or fewer
        than two usable frames; ``out`` keeps its previous state.
    """
    from pcseg.fusion.files import write_map_files
    from pcseg.fusion.quality import plane_fits
    from pcseg.output.frame_files import write_label_files
    from pcseg.output.run_folder import RunFolder, summary_head
    from pcseg.pipeline.jobs import rss_mb

    t_start = time.perf_counter()
    o = _resolve(options)
    folder = RunFolder(out, o.overwrite, staged, inputs=(o.input, o.intrinsics, o.model))
    path = folder.open()
    try:
        def on_step(step):
            index = step.frame.meta.get("index", step.index + o.start)
            if o.every and (index - o.start) % o.every == 0:
                write_label_files(path / "frames" / f"{index:06d}", step.frame, step.result,
                                  ply_colors=o.ply_colors)

        capture, seq = _fuse(o, on_step)
        t_fused = time.perf_counter()
        stop = None if o.max_frames is None else o.start + o.max_frames
        n_input = len(range(len(seq))[o.start:stop])
        structure = o.labels == "structure"
        lmap = finish_map(capture, structure=structure, weight_threshold=o.weight_threshold)
        t0 = time.perf_counter()
        timestamps = [f.timestamp if f.timestamp is not None else float(f.index)
                      for f in capture.frames]
        written = write_map_files(path, lmap, capture.intrinsics, timestamps,
                                  structure=structure, ply_colors=o.ply_colors,
                                  render=not o.no_render)
        write_ms = (time.perf_counter() - t0) * 1e3
        total_s = time.perf_counter() - t_start
        timings = capture.timings_ms
        per_frame_ms = {k: _median(v) for k, v in timings.items()}
        fused_s = t_fused - t_start
        summary = {
            **summary_head(),
            "input": str(o.input), "format": seq.format, "frames_listed": len(seq),
            "frames_input": n_input, "fuse_every": o.fuse_every,
            "frames_between_keyframes": capture.between_keyframes,
            "frames_labeled": capture.labeled, "frames_used": len(capture.frames),
            "frames_skipped": len(capture.skipped),
            "skipped": [{"name": n, "reason": r} for n, r in capture.skipped],
            "pose_source": capture.pose_source,
            "world": "the input poses' frame" if capture.pose_source == "poses"
            else "the first fused camera",
            "map_from_world": lmap.alignment.map_from_world.tolist(),
            "gravity": lmap.alignment.gravity.tolist(),
            "alignment": lmap.alignment.to_json(),
            "labels": lmap.names, "label_mode": o.labels,
            "label_areas_m2": lmap.label_areas_m2(),
            "plane_fits": plane_fits(lmap.points, lmap.labels, lmap.names,
                                     junction_m=capture.grid.sdf_trunc_m),
            "walls": [w.to_json() for w in lmap.layout.walls] if lmap.layout else None,
            "voxel_size_m": capture.grid.voxel_size_m, "sdf_trunc_m": capture.grid.sdf_trunc_m,
            "depth_max_m": o.depth_max,
            "label_stride": o.label_stride or auto_label_stride(o.voxel_size,
                                                                capture.intrinsics.fx),
            "voxels": capture.grid.n_voxels, "voxel_blocks": capture.grid.n_blocks,
            "voxel_memory_mb": capture.grid.memory_bytes / 2 ** 20,
            "vertices": int(len(lmap.points)), "triangles": int(len(lmap.triangles)),
            "peak_rss_mb": max(capture.peak_rss_mb, rss_mb()),
            "ms_per_frame": {"median_by_stage": per_frame_ms,
                             "labeling_and_fusion_mean": fused_s * 1e3 / max(capture.labeled, 1),
                             "labeling_and_fusion_mean_per_input_frame":
                                 fused_s * 1e3 / max(n_input, 1)},
            "ms": {**lmap.timings_ms, "write": write_ms},
            "total_s": total_s,
            "parameters": sequence_config(opts.label_config(o), o.labels).to_dict(),
            "objects": written["objects"], "files": written["files"],
        }
        if written["render_error"]:
            summary["render_error"] = written["render_error"]
        write_text(path / "summary.json", json.dumps(summary, indent=1) + "\n")
        folder.commit()
    except BaseException:
        folder.discard()
        raise
    log.info("mapped %d of %d keyframes (%d skipped; every %d of %d frames) into %s: %d "
             "vertices, %s; %.1f s", len(capture.frames), capture.labeled,
             len(capture.skipped), o.fuse_every, n_input, out,
             len(lmap.points), ", ".join(f"{k} {v:.1f} m2"
                                         for k, v in lmap.label_areas_m2().items() if v > 0),
             total_s)
    return MapJobResult(Path(out), lmap, written["render_error"])
