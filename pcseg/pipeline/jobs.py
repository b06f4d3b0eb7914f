"""The jobs of the commands: label one frame, label a sequence, from an options mapping.

:func:`label_frame_job` is ``pcseg label`` and :func:`label_sequence_job` is ``pcseg
sequence`` without the command line: both take the options of
:mod:`pcseg.pipeline.options` as a mapping (absent options take their defaults) and an
output folder, read the input, label it and write the files; :func:`run_job` picks one by
command name. The commands in ``pcseg.apps`` only parse their arguments into such a mapping
and turn the :class:`JobResult` into an exit status; ``pcseg batch`` runs the same jobs in
its item processes.

Bad input raises :class:`pcseg.errors.InputError` before anything is written. A picture
that cannot be rendered is not raised: the other files are written and
:attr:`JobResult.render_error` says why.
"""

from __future__ import annotations

import gc
import itertools
import json
import logging
import resource
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.atomic import write_text
from pcseg.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError
from pcseg.output import colorize, timeline_image, write_image, write_labels_png
from pcseg.output.frame_files import read_prev_labels, save_frame, write_label_files, write_pictures
from pcseg.pipeline import options as opts
from pcseg.pipeline.frame import label_frame
from pcseg.pipeline.modes import mode_model, structure_model_maker

if TYPE_CHECKING:
    from pcseg.pipeline.frame import LabelModel

# The commands' names: their log lines read as before the jobs moved out of the commands.
log_label = logging.getLogger("pcseg.label")
log_sequence = logging.getLogger("pcseg.sequence")

__all__ = ["JobResult", "label_frame_job", "label_sequence_job", "run_job", "JOBS",
           "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "THUMBNAILS", "rss_mb"]

#: Thumbnails in the sequence's timeline.png.
THUMBNAILS = 12


@dataclass
class JobResult:
    """What a job wrote.

    Attributes
    ----------
    out : Path
        The output folder (its summary.json holds the details).
    render_error : str or None
        Why a picture could not be rendered (the other files are written).
    """

    out: Path
    render_error: str | None = None

    @property
    def ok(self) -> bool:
        """Everything was written."""
        return not self.render_error

    @property
    def exit_status(self) -> int:
        """The command's exit status: :data:`EXIT_OK`, or :data:`EXIT_FAILED` when a picture
        could not be rendered."""
        return EXIT_OK if self.ok else EXIT_FAILED


def _load_model(path: str | None) -> LabelModel | None:
    from pcseg.crf import models
    return models.load_model(path) if path else None


def label_frame_job(options: Mapping[str, Any], out: str | Path) -> JobResult:
    """``pcseg label``: label one RGB-D frame and write its files into ``out``.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg label`` (:func:`pcseg.pipeline.options.options_of`), by name;
        ``color`` and ``depth`` are required, the others default.
    out : str or Path
        Output folder: labels.png, overlay.png, cloud.ply, render.png (structure mode:
        views.png, structure.glb / .ply, legend.json), regions/ with ``per_region``, and
        summary.json (see :func:`pcseg.output.frame_files.save_frame`).

    Returns
    -------
    JobResult

    Raises
    ------
    InputError
        For bad options or input, before anything is written.
    """
    from pcseg.io import Intrinsics, load_frame, read_depth_raw

    t_start = time.perf_counter()
    o = opts.resolve("label", options)
    config = opts.label_config(o)
    if o.min_region_points < 1:
        raise InputError(f"--min-region-points is {o.min_region_points}; expected >= 1")
    opts.check_labels_options(o)
    intr = opts.intrinsics_from_options(o)
    if isinstance(intr, tuple):  # fx fy cx cy: the size is the depth image's
        h, w = read_depth_raw(o.depth).shape
        intr = Intrinsics(w, h, *intr)
    t0 = time.perf_counter()
    frame = load_frame(o.color, o.depth, intr, o.depth_scale, o.depth_max, o.byteswap)
    read_ms = (time.perf_counter() - t0) * 1e3
    mode = mode_model(frame, config, o.labels, _load_model(o.model), o.max_walls)
    prev = read_prev_labels(o.prev_labels, frame.shape, mode.n_labels(config)) \
        if o.prev_labels else None
    result = label_frame(frame, config, model=mode.model, prev_labels=prev, inputs=mode.inputs)
    timings = {"read": read_ms, **result.timings_ms, **mode.timings_ms}
    gravity = mode.gravity

    # Everything is computed: only now does anything appear in the output folder.
    out = Path(out)
    summary_inputs = {"color": str(o.color), "depth": str(o.depth),
                      "depth_scale": o.depth_scale, "depth_max_m": o.depth_max,
                      "model": o.model, "prev_labels": o.prev_labels, "labels": o.labels}
    outputs = save_frame(out, frame, result, gravity=gravity, per_region=o.per_region,
                         min_region_points=o.min_region_points, render=not o.no_render,
                         inputs=summary_inputs, config=config, timings=timings,
                         started=t_start)
    log_label.info("wrote %s (%.0f ms in all)", out, (time.perf_counter() - t_start) * 1e3)
    return JobResult(out, outputs.get("render_error"))


def _open_input(o: Any) -> Any:
    from pcseg.io import open_sequence
    options = {k: v for k, v in (("depth_scale", o.depth_scale),
                                 ("color_glob", o.color_glob),
                                 ("depth_glob", o.depth_glob)) if v is not None}
    return open_sequence(o.input, o.format, depth_max_m=o.depth_max,
                         intrinsics=o.intrinsics, **options)


def rss_mb() -> float:
    """Current resident memory in MiB (Linux), or NaN."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize() / 2 ** 20
    except OSError:
        return float("nan")


def label_sequence_job(options: Mapping[str, Any], out: str | Path) -> JobResult:
    """``pcseg sequence``: label every frame of a sequence in order and write the files.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg sequence`` (:func:`pcseg.pipeline.options.options_of`), by
        name; ``input`` (the sequence folder) is required, the others default.
    out : str or Path
        Output folder: labels/<index>.png per frame, frames/<index>/ every ``every``
        frames, last/ (the label files and pictures of the last frame), timeline.png and
        summary.json.

    Returns
    -------
    JobResult

    Raises
    ------
    InputError
        For bad options, a folder with no readable layout or no frame to label.
    """
    from pcseg.pipeline.sequence import label_sequence, summarize_flicker

    o = opts.resolve("sequence", options)
    config = opts.label_config(o)
    opts.check_labels_options(o)
    if o.every < 0 or o.start < 0 or (o.max_frames is not None and o.max_frames < 1):
        raise InputError("--every and --start must be >= 0 and --max-frames >= 1")
    model = _load_model(o.model)
    seq = _open_input(o)
    stop = None if o.max_frames is None else o.start + o.max_frames
    n_total = len(range(len(seq))[o.start:stop])
    if n_total == 0:
        raise InputError(f"{o.input}: no frame to label (sequence has {len(seq)} frames, "
                         f"--start {o.start})")
    frames = itertools.islice(iter(seq), o.start, stop)
    out = Path(out)
    make_model = structure_model_maker(config, o.max_walls) if o.labels == "structure" \
        else None

    steps = label_sequence(frames, config, o.clique, model=model,
                           later_rounds=o.later_rounds, use_poses=not o.no_poses,
                           make_model=make_model)
    progress = None
    if not o.no_progress:
        from tqdm import tqdm
        progress = tqdm(total=n_total, unit="frame", desc="pcseg sequence", file=sys.stderr)
    per_frame, fractions, thumbs = [], [], []
    thumb_every = max(1, n_total // THUMBNAILS)
    last = None
    t_start = time.perf_counter()
    peak_rss = 0.0
    for step in steps:
        res, frame = step.result, step.frame
        stem = f"{step.index + o.start:06d}"
        write_labels_png(out / "labels" / f"{stem}.png", res.output_labels()[0])
        if o.every and step.index % o.every == 0:
            write_label_files(out / "frames" / stem, frame, res)
        counts = np.bincount(res.labels[res.labels >= 0], minlength=res.model.n_labels)
        fractions.append(counts / max(counts.sum(), 1))
        if step.index % thumb_every == 0 and len(thumbs) < THUMBNAILS:
            thumbs.append(colorize(res.labels)[::4, ::4])
        rss = rss_mb()
        peak_rss = max(peak_rss, rss)
        per_frame.append({
            "index": step.index + o.start, "name": frame.name, "timestamp": frame.timestamp,
            "energy": res.energy, "ms": step.ms, "timings_ms": res.timings_ms,
            "clique": step.clique, "tied_fraction": step.tied_fraction,
            "flicker": None if not np.isfinite(step.flicker) else step.flicker,
            "motion": None if step.motion is None else
            {"method": step.motion.method, "ok": step.motion.ok, "fitness": step.motion.fitness},
            "label_counts": counts.tolist(), "rss_mb": rss})
        last = step
        if step.index == 0:
            # Everything alive now (modules, the first frame's model) lives as long as the
            # run: out of the garbage collector's full passes, which otherwise scan it
            # all (about 70 ms a pass on this machine) and stall a frame.
            gc.freeze()
        if progress:
            progress.update(1)
            progress.set_postfix(flicker=f"{step.flicker:.3f}" if np.isfinite(step.flicker)
                                 else "-")
    if progress:
        progress.close()
    if last is None:
        raise InputError(f"{o.input}: no frame could be read ({len(seq.skipped)} skipped: "
                         + "; ".join(f"{n}: {r}" for n, r in seq.skipped[:3]) + ")")
    total_s = time.perf_counter() - t_start
    names = last.result.names
    # Structure sequences can gain wall labels on the way: pad earlier frames' fractions.
    fractions = [np.pad(f, (0, len(names) - len(f))) for f in fractions]
    write_image(out / "timeline.png", timeline_image(fractions, thumbs, names))
    write_label_files(out / "last", last.frame, last.result)
    gravity = last.result.model.gravity if o.labels == "structure" else None
    pictures = write_pictures(out / "last", last.frame, last.result, gravity,
                              render=not o.no_render)
    ms = np.array([f["ms"] for f in per_frame])
    summary = {
        "input": str(o.input), "format": seq.format, "frames_listed": len(seq),
        "frames_labeled": len(per_frame),
        "skipped": [{"name": n, "reason": r} for n, r in seq.skipped],
        "clique_mode": o.clique, "parameters": config.to_dict(),
        "later_rounds": o.later_rounds,
        "labels": names,
        "flicker": summarize_flicker([f["flicker"] if f["flicker"] is not None else np.nan
                                      for f in per_frame]),
        "fallbacks": sum(1 for f in per_frame if f["motion"] and not f["motion"]["ok"]),
        "ms_per_frame": {"median": float(np.median(ms)), "mean": float(ms.mean()),
                         "first": float(ms[0])},
        "total_s": total_s,
        "peak_rss_mb": peak_rss,
        "frames": per_frame,
    }
    if pictures.render_error:
        summary["render_error"] = pictures.render_error
    if pictures.structure is not None:
        summary["structure_last_frame"] = pictures.structure
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    fl = summary["flicker"]["mean"]
    log_sequence.info("labeled %d frames (%d skipped) in %.1f s; flicker %s; peak RSS %.0f MiB",
                      len(per_frame), len(seq.skipped), total_s,
                      "n/a" if fl is None else f"{fl:.4f}", peak_rss)
    return JobResult(out, pictures.render_error)


#: The job of each command.
JOBS: dict[str, Callable[[Mapping[str, Any], str | Path], JobResult]] = {
    "label": label_frame_job, "sequence": label_sequence_job}


def run_job(command: str, options: Mapping[str, Any], out: str | Path) -> JobResult:
    """Run the job of ``command`` (``"label"`` or ``"sequence"``).

    Parameters
    ----------
    command : {"label", "sequence"}
    options : mapping of str -> object
    out : str or Path

    Returns
    -------
    JobResult
    """
    if command not in JOBS:
        raise ValueError(f"unknown job {command!r}; expected one of {', '.join(JOBS)}")
    return JOBS[command](options, out)
