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

One run per output folder: a job writes into a temporary sibling of ``out`` and puts it in
place when complete (:class:`pcseg.output.run_folder.RunFolder`), replacing an earlier
pcseg output there as a whole; ``out`` is checked before any work (a file, under a file,
holding an input, or a non-empty folder that is not a pcseg output without ``overwrite``:
:class:`InputError`). summary.json is written last and says ``"status": "complete"``. A
sequence interrupted by SIGINT (:class:`KeyboardInterrupt`) or a signal turned into
:class:`pcseg.errors.Interrupted` keeps the frames done: its summary says ``"status":
"interrupted"`` and ``interrupted_at_frame``, the folder is put in place and the interrupt
is raised again. A job killed outright (SIGKILL) leaves ``out`` as it was; its temporary
sibling ``.<name>.pcseg-tmp-*`` is removed when the next run into ``out`` starts. ``pcseg batch``
stages its item folders itself and runs the jobs with ``staged=False``.
"""

from __future__ import annotations

import gc
import logging
import resource
import shutil
import signal
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.atomic import write_json
from pcseg.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, InputError, Interrupted
from pcseg.io.headers import set_max_pixels
from pcseg.output import colorize, labels_to_png_array, timeline_image, write_image
from pcseg.output.background import BackgroundWriter
from pcseg.output.frame_files import read_prev_labels, save_frame, write_label_files, write_pictures
from pcseg.output.ply import check_ply_colors
from pcseg.output.run_folder import RunFolder, check_out, clean_leftovers, summary_head
from pcseg.pipeline import options as opts
from pcseg.pipeline.frame import label_frame
from pcseg.pipeline.modes import mode_model, sequence_config, structure_model_maker

if TYPE_CHECKING:
    from pcseg.pipeline.frame import LabelModel

# The commands' names: their log lines read as before the jobs moved out of the commands.
log_label = logging.getLogger("pcseg.label")
log_sequence = logging.getLogger("pcseg.sequence")

__all__ = ["JobResult", "label_frame_job", "label_sequence_job", "run_job", "JOBS",
           "EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "THUMBNAILS", "rss_mb",
           "label_counts"]

#: Thumbnails in the sequence's timeline.png.
THUMBNAILS = 12
#: Label PNGs a sequence's background writer may be behind the labeling.
WRITE_AHEAD = 4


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
    from pcseg.crf.forest import load_label_model  # a forest (.npz) or Gaussians (JSON)
    return load_label_model(path) if path else None


def label_frame_job(options: Mapping[str, Any], out: str | Path, *,
                    staged: bool = True) -> JobResult:
    """``pcseg label``: label one RGB-D frame and write its files into ``out``.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg label`` (:func:`pcseg.pipeline.options.options_of`), by name;
        ``color`` and ``depth`` are required, the others default.
    out : str or Path
        Output folder: labels.png, overlay.png, cloud.ply, render.png (structure mode:
        views.png, structure.glb / .ply, legend.json), regions/ with ``per_region``, and
        summary.json (see :func:`pcseg.output.frame_files.save_frame`), put in place as
        one folder when complete.
    staged : bool
        False: write into ``out`` directly (the caller stages it, as ``pcseg batch``).

    Returns
    -------
    JobResult

    Raises
    ------
    InputError
        For bad options or input, or an ``out`` that cannot take the run, before anything
        is written.
    """
    from pcseg.io import Intrinsics, load_frame, read_depth_raw
    from pcseg.io.images import invalid_depth_values

    t_start = time.perf_counter()
    o = opts.resolve("label", options)
    set_max_pixels(o.max_pixels)
    config = opts.label_config(o)
    if o.min_region_points < 1:
        raise InputError(f"--min-region-points is {o.min_region_points}; expected >= 1")
    opts.check_labels_options(o)
    check_ply_colors(o.ply_colors)
    if staged:
        clean_leftovers(check_out(out, overwrite=o.overwrite,
                                  inputs=(o.color, o.depth, o.intrinsics, o.model)))
    intr = opts.intrinsics_from_options(o)
    if isinstance(intr, tuple):  # fx fy cx cy: the size is the depth image's
        h, w = read_depth_raw(o.depth).shape
        intr = Intrinsics(w, h, *intr)
    t0 = time.perf_counter()
    frame = load_frame(o.color, o.depth, intr, o.depth_scale, o.depth_max, o.byteswap,
                       invalid_depth_values(o.invalid_depth))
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
                         started=t_start, overwrite=o.overwrite, staged=staged,
                         ply_colors=o.ply_colors)
    log_label.info("wrote %s (%.0f ms in all)", out, (time.perf_counter() - t_start) * 1e3)
    return JobResult(out, outputs.get("render_error"))


def _open_input(o: Any) -> Any:
    from pcseg.io import open_sequence
    options = {k: v for k, v in (("depth_scale", o.depth_scale),
                                 ("color_glob", o.color_glob),
                                 ("depth_glob", o.depth_glob)) if v is not None}
    sequence = open_sequence(o.input, o.format, depth_max_m=o.depth_max,
                             intrinsics=o.intrinsics, **options)
    if o.invalid_depth is not None:
        from pcseg.io.images import invalid_depth_values
        sequence.invalid_depth = invalid_depth_values(o.invalid_depth)
    return sequence


def rss_mb() -> float:
    """Current resident memory in MiB (Linux), or NaN."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize() / 2 ** 20
    except OSError:
        return float("nan")


#: Labels up to which :func:`label_counts` counts with one comparison pass a label.
COUNT_PASSES_MAX = 16


def label_counts(labels: np.ndarray, n_labels: int) -> np.ndarray:
    """Pixels per label, the invalid ones (-1) left out.

    Parameters
    ----------
    labels : (H, W) int32
        0..n_labels-1, -1 on invalid pixels.
    n_labels : int

    Returns
    -------
    (n_labels,) int64
        As ``np.bincount(labels[labels >= 0], minlength=n_labels)``.
    """
    if n_labels <= COUNT_PASSES_MAX:
        # A comparison and a count a label: about 0.17 ms at 5 labels on a 640x480 frame,
        # where the boolean-index copy and bincount's cast to intp and its range passes
        # take 0.66 ms (every frame of a sequence, on the labeling thread).
        counts = np.array([np.count_nonzero(labels == k) for k in range(n_labels)], np.int64)
        if labels.size - int(counts.sum()) == np.count_nonzero(labels < 0):
            return counts
        # A label outside 0..n_labels-1 (not from a solve): bincount's answer, longer.
    return np.bincount(labels[labels >= 0], minlength=n_labels)


def label_sequence_job(options: Mapping[str, Any], out: str | Path, *,
                       staged: bool = True) -> JobResult:
    """``pcseg sequence``: label every frame of a sequence in order and write the files.

    Parameters
    ----------
    options : mapping of str -> object
        Options of ``pcseg sequence`` (:func:`pcseg.pipeline.options.options_of`), by
        name; ``input`` (the sequence folder) is required, the others default.
    out : str or Path
        Output folder: labels/<index>.png per frame, frames/<index>/ every ``every``
        listed frames, last/ (the label files and pictures of the last frame),
        timeline.png and summary.json. ``<index>`` is the frame's index in the listed
        sequence (six digits), so a skipped frame leaves a gap. The frames stream into a
        temporary sibling of ``out`` that is put in place at the end, or at an interrupt.
    staged : bool
        False: write into ``out`` directly (the caller stages it, as ``pcseg batch``).

    Returns
    -------
    JobResult

    Raises
    ------
    InputError
        For bad options, an ``out`` that cannot take the run, a folder with no readable
        layout or no frame to label; before anything is written.
    KeyboardInterrupt, pcseg.errors.Interrupted
        Raised again after the frames done so far were put in place with an
        ``"interrupted"`` summary (nothing is put in place before the first frame is done).
    """
    from pcseg.pipeline.sequence import ListedFrames, label_sequence

    o = opts.resolve("sequence", options)
    set_max_pixels(o.max_pixels)
    config = sequence_config(opts.label_config(o), o.labels)
    opts.check_labels_options(o)
    check_ply_colors(o.ply_colors)
    if o.every < 0 or o.start < 0 or (o.max_frames is not None and o.max_frames < 1):
        raise InputError("--every and --start must be >= 0 and --max-frames >= 1")
    folder = RunFolder(out, o.overwrite, staged, inputs=(o.input, o.intrinsics, o.model))
    if staged:
        clean_leftovers(folder.out)
    model = _load_model(o.model)
    seq = _open_input(o)
    stop = None if o.max_frames is None else o.start + o.max_frames
    listed = ListedFrames(seq, o.start, stop)
    if len(listed) == 0:
        raise InputError(f"{o.input}: no frame to label (sequence has {len(seq)} frames, "
                         f"--start {o.start})")
    make_model = structure_model_maker(config, o.max_walls, prior=model) \
        if o.labels == "structure" else None
    if make_model is not None and len(listed) > 1:
        # A structure sequence refits its walls to a later frame (at the latest after 30
        # frames: StructureModel.for_frame), which matches them with scipy.optimize's
        # linear_sum_assignment; importing scipy.optimize takes about 0.09 CPU s, which
        # stalled that frame in the middle of the sequence. Imported with the rest of the
        # start-up instead (the same total time).
        import scipy.optimize  # noqa: F401
    steps = label_sequence(listed, config, o.clique, model=None if make_model else model,
                           later_rounds=o.later_rounds, use_poses=not o.no_poses,
                           make_model=make_model)
    run = _SequenceRun(o, config, seq, listed, folder.open())
    try:
        run.label(steps)
    except (KeyboardInterrupt, Interrupted) as exc:
        run.close_progress()
        if not run.per_frame:
            run.stop_writer()
            folder.discard()  # nothing done: out keeps its previous state
            raise
        try:
            run.finish(interrupted=exc)
            folder.commit()
        except BaseException:
            run.stop_writer()
            folder.discard()
            raise
        log_sequence.info("interrupted at frame %d: the %d frames labeled are in %s",
                          run.interrupted_at, len(run.per_frame), folder.out)
        raise
    except BaseException:
        run.close_progress()
        run.stop_writer()
        folder.discard()
        raise
    try:
        pictures = run.finish()
        folder.commit()
    except BaseException:
        run.stop_writer()
        folder.discard()
        raise
    return JobResult(Path(out), pictures.render_error)


class _SequenceRun:
    """The outputs of one sequence job as the frames come: per-frame files, then the rest.

    The per-frame label PNGs are encoded and written on a background thread
    (:class:`~pcseg.output.background.BackgroundWriter`), off the loop's critical path;
    :meth:`finish` waits for them before the summary, and :meth:`stop_writer` before the
    folder is discarded (so no write lands in a removed folder).
    """

    def __init__(self, o: Any, config: Any, seq: Any, listed: Any, path: Path) -> None:
        self.o, self.config, self.seq, self.listed, self.path = o, config, seq, listed, path
        self.per_frame: list[dict[str, Any]] = []
        self.fractions: list[np.ndarray] = []
        self.thumbs: list[np.ndarray] = []
        self.last = None
        self.peak_rss = 0.0
        self.interrupted_at: int | None = None
        self.progress = None
        self._writing: str | None = None  # a frame's files being written, not yet recorded
        self._t_start = time.perf_counter()
        from pcseg.pipeline.sequence import spare_cpu

        # On one CPU the writes are made inline: a writer thread there overlaps nothing.
        self.writer = BackgroundWriter(max_pending=WRITE_AHEAD, threaded=spare_cpu())

    def stop_writer(self) -> None:
        """Stop the background writer, its errors ignored (the run failed already)."""
        try:
            self.writer.close()
        except Exception as exc:  # noqa: BLE001 - the run's own error is the one to report
            log_sequence.debug("background writer: %s", exc)

    def close_progress(self) -> None:
        if self.progress is not None:
            self.progress.close()
            self.progress = None

    def label(self, steps: Any) -> None:
        """Label and write every frame (labels/, frames/)."""
        o, out, n_total = self.o, self.path, len(self.listed)
        if not o.no_progress:
            from tqdm import tqdm
            self.progress = tqdm(total=n_total, unit="frame", desc="pcseg sequence",
                                 file=sys.stderr)
        thumb_every = max(1, n_total // THUMBNAILS)
        # Label PNGs are written straight into labels/ (no temporary name and rename): the
        # run folder is staged and appears as a whole, and the files of a frame cut short
        # by an interrupt are removed (_drop_unrecorded) before it is put in place.
        (out / "labels").mkdir(parents=True, exist_ok=True)
        self._t_start = time.perf_counter()
        for step in steps:
            res, frame, index = step.result, step.frame, step.source_index
            stem = f"{index:06d}"
            self._writing = stem
            # A new uint16 array (the loop may reuse its label buffers): encoded off the loop.
            self.writer.submit(write_image, out / "labels" / f"{stem}.png",
                               labels_to_png_array(res.output_labels()[0]), atomic=False)
            if o.every and (index - o.start) % o.every == 0:
                write_label_files(out / "frames" / stem, frame, res, ply_colors=o.ply_colors)
            counts = label_counts(res.labels, res.model.n_labels)
            rss = rss_mb()
            self.peak_rss = max(self.peak_rss, rss)
            record = {
                "index": index, "name": frame.name, "timestamp": frame.timestamp,
                "energy": res.energy, "ms": step.ms, "timings_ms": res.timings_ms,
                "clique": step.clique, "tied_fraction": step.tied_fraction,
                "flicker": None if not np.isfinite(step.flicker) else step.flicker,
                "motion": None if step.motion is None else
                {"method": step.motion.method, "ok": step.motion.ok,
                 "fitness": step.motion.fitness},
                "label_counts": counts.tolist(), "rss_mb": rss}
            self.fractions.append(counts / max(counts.sum(), 1))
            if step.index % thumb_every == 0 and len(self.thumbs) < THUMBNAILS:
                # Painted after the subsampling, 16 times fewer pixels: colours are per
                # pixel and a label's colour does not depend on the others.
                self.thumbs.append(colorize(res.labels[::4, ::4]))
            self.per_frame.append(record)
            self.last = step
            self._writing = None
            if step.index == 0:
                # Everything alive now (modules, the first frame's model) lives as long as
                # the run: out of the garbage collector's full passes, which otherwise scan
                # it all (about 70 ms a pass on this machine) and stall a frame.
                gc.freeze()
            if self.progress:
                self.progress.update(1)
                self.progress.set_postfix(flicker=f"{step.flicker:.3f}"
                                          if np.isfinite(step.flicker) else "-")
        self.close_progress()
        if self.last is None:
            skipped = self.listed.skipped
            raise InputError(f"{o.input}: no frame could be read ({len(skipped)} skipped: "
                             + "; ".join(f"{n}: {r}" for _, n, r in skipped[:3]) + ")")

    def _drop_unrecorded(self) -> None:
        """Remove the files of a frame cut short by an interrupt (not in the summary)."""
        if self._writing is None:
            return
        (self.path / "labels" / f"{self._writing}.png").unlink(missing_ok=True)
        shutil.rmtree(self.path / "frames" / self._writing, ignore_errors=True)
        self._writing = None

    def finish(self, interrupted: BaseException | None = None) -> Any:
        """timeline.png, last/ and summary.json (last); the pictures of last/.

        With ``interrupted``, the summary says where and last/ has no render (the run is
        being stopped: no slow work).
        """
        from pcseg.output.frame_files import Pictures
        from pcseg.pipeline.sequence import summarize_flicker

        o, out, seq, last = self.o, self.path, self.seq, self.last
        self.writer.close()  # every label PNG written (or its error raised) before the rest
        total_s = time.perf_counter() - self._t_start
        self._drop_unrecorded()
        names = last.result.names
        # Structure sequences can gain wall labels on the way: pad earlier frames' fractions.
        fractions = [np.pad(f, (0, len(names) - len(f))) for f in self.fractions]
        write_image(out / "timeline.png", timeline_image(fractions, self.thumbs, names))
        write_label_files(out / "last", last.frame, last.result, ply_colors=o.ply_colors)
        gravity = last.result.model.gravity if o.labels == "structure" else None
        pictures = Pictures() if interrupted is not None else \
            write_pictures(out / "last", last.frame, last.result, gravity,
                           render=not o.no_render)
        per_frame = self.per_frame
        ms = np.array([f["ms"] for f in per_frame])
        head = summary_head("complete" if interrupted is None else "interrupted")
        if interrupted is not None:
            done = {f["index"] for f in per_frame}
            at = self.listed.current if self.listed.current is not None else o.start
            self.interrupted_at = at + 1 if at in done else at
            head["interrupted_at_frame"] = self.interrupted_at
            head["interrupted_by"] = _signal_name(interrupted)
        summary = {
            **head,
            "input": str(o.input), "format": seq.format, "frames_listed": len(seq),
            "frames_labeled": len(per_frame),
            # A frame read ahead of the one interrupted is not reported: a resumed run
            # reads it again.
            "skipped": [{"index": i, "name": n, "reason": r} for i, n, r in self.listed.skipped
                        if interrupted is None or i < self.interrupted_at],
            "reordered_by_time": bool(getattr(seq, "reordered", False)),
            "clique_mode": o.clique, "parameters": self.config.to_dict(),
            "later_rounds": o.later_rounds,
            "labels": names,
            "flicker": summarize_flicker([f["flicker"] if f["flicker"] is not None else np.nan
                                          for f in per_frame]),
            "fallbacks": sum(1 for f in per_frame if f["motion"] and not f["motion"]["ok"]),
            "ms_per_frame": {"median": float(np.median(ms)), "mean": float(ms.mean()),
                             "first": float(ms[0])},
            "total_s": total_s,
            "peak_rss_mb": self.peak_rss,
            "frames": per_frame,
        }
        if pictures.render_error:
            summary["render_error"] = pictures.render_error
        if pictures.structure is not None:
            summary["structure_last_frame"] = pictures.structure
        write_json(out / "summary.json", summary)
        if interrupted is None:
            fl = summary["flicker"]["mean"]
            log_sequence.info("labeled %d frames (%d skipped) in %.1f s; flicker %s; peak RSS "
                              "%.0f MiB", len(per_frame), len(self.listed.skipped), total_s,
                              "n/a" if fl is None else f"{fl:.4f}", self.peak_rss)
        return pictures


def _signal_name(exc: BaseException) -> str:
    """``SIGINT`` for a KeyboardInterrupt, the signal's name for an Interrupted."""
    number = getattr(exc, "signal_number", None)
    if number is None:
        return "SIGINT"
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


#: The job of each command.
JOBS: dict[str, Callable[..., JobResult]] = {
    "label": label_frame_job, "sequence": label_sequence_job}


def run_job(command: str, options: Mapping[str, Any], out: str | Path, *,
            staged: bool = True) -> JobResult:
    """Run the job of ``command`` (``"label"`` or ``"sequence"``).

    Parameters
    ----------
    command : {"label", "sequence"}
    options : mapping of str -> object
    out : str or Path
    staged : bool
        False: write into ``out`` directly (``pcseg batch`` stages its item folders).

    Returns
    -------
    JobResult
    """
    if command not in JOBS:
        raise ValueError(f"unknown job {command!r}; expected one of {', '.join(JOBS)}")
    return JOBS[command](options, out, staged=staged)
