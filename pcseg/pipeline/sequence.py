"""Labeling a sequence frame by frame, carrying the labels and the class model forward.

Frames are consumed one at a time from any iterable (a :class:`pcseg.io.Sequence`
streams from disk), and only the previous frame is held, so memory does not grow with
the sequence length. For each frame:

1. the camera motion from the previous frame is taken from the poses or estimated by
   RGB-D odometry (:func:`pcseg.temporal.estimate_motion`);
2. the previous labels become the inter-frame term (clique mode ``warped``,
   ``same-pixel`` or ``none``) and warm-start the solver;
3. the class model of the previous frame is used and then re-estimated, so label k
   means the same surface family throughout the sequence;
4. flicker against the warped previous labels is measured whatever the clique mode, so
   that runs with different modes compare.

When the process may run on more than one CPU (:func:`spare_cpu`), the next frame is
read and its cloud and features (:func:`pcseg.pipeline.frame_inputs`, which do not depend
on the previous labels) are computed on one worker thread while the current frame is
labeled (``read_ahead``): the image decoding, Open3D, OpenCV and the compiled kernels
release the GIL, so on a second core this work leaves the labeling loop's wall time, and
the labels are identical (the same functions on the same inputs). On one CPU the worker
would overlap nothing, so there everything runs on the calling thread: no frame is held
prepared ahead (about 25 MB less peak memory at 640x480) and no thread switching (about
400 context switches less in 41 7-Scenes frames); the CPU time per frame was the same
within the noise of a loaded machine (issue 14).
Frames above :data:`READ_AHEAD_MAX_PIXELS` are only read ahead, not prepared, so that a
big frame's features are not held twice.

:class:`ListedFrames` reads a :class:`pcseg.io.Sequence`'s frames by their index in its
list, skipping (and recording) those that cannot be read or do not fit, so that every
labeled frame keeps its identity (:attr:`FrameStep.source_index`): a skipped frame leaves
a gap in the numbering, not a shift.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io import Frame, Sequence
from pcseg.pipeline.config import LabelConfig
from pcseg.pipeline.frame import FrameInputs, FrameResult, LabelModel, frame_inputs, label_frame
from pcseg.temporal import (
    CLIQUE_MODES,
    Motion,
    estimate_motion,
    flicker,
    previous_labels,
    warp_labels,
)

log = logging.getLogger(__name__)

__all__ = ["FrameStep", "ListedFrames", "label_sequence", "spare_cpu", "summarize_flicker"]

#: ``Frame.meta`` key of a frame's index in its listed sequence (set by :class:`ListedFrames`).
INDEX_KEY = "index"

#: Largest frame (pixels) whose inputs are prepared ahead: the features of the frame in
#: flight are about 60 bytes a pixel (18 MB at 640x480, 700 MB at 12 MP) on top of the
#: frame being labeled.
READ_AHEAD_MAX_PIXELS = 4_000_000


def spare_cpu() -> bool:
    """Whether this process may run on more than one CPU (its affinity mask, else the CPU
    count), so that work on a second thread can overlap the labeling."""
    try:
        return len(os.sched_getaffinity(0)) > 1
    except (AttributeError, OSError):  # no affinity masks on this platform
        return (os.cpu_count() or 1) > 1


class ListedFrames:
    """The frames of a sequence in listed order, each tagged with its index in the list.

    A frame that cannot be read, or does not fit the sequence (a size other than the first
    frame's), is skipped with a warning and recorded; the others are yielded with
    ``frame.meta["index"]``, their index in the listed sequence.

    Parameters
    ----------
    sequence : pcseg.io.Sequence
    start : int
        First listed index.
    stop : int, optional
        One past the last listed index (default: the end).

    Attributes
    ----------
    indices : range
        The listed indices visited.
    skipped : list of (int, str, str)
        (listed index, frame name, reason) of the frames skipped so far.
    current : int or None
        (property) The listed index being labeled (set by :func:`label_sequence`, which may
        read a frame ahead), else the one being read (the last one yielded); None before
        the first.
    """

    def __init__(self, sequence: Sequence, start: int = 0, stop: int | None = None) -> None:
        self.sequence = sequence
        self.indices = range(len(sequence))[start:stop]
        self.skipped: list[tuple[int, str, str]] = []
        self.reading: int | None = None
        self.labeling: int | None = None

    @property
    def current(self) -> int | None:
        """The listed index being labeled, else the one being read (None before the first)."""
        return self.labeling if self.labeling is not None else self.reading

    def __len__(self) -> int:
        """Listed frames visited (skipped ones included)."""
        return len(self.indices)

    def __iter__(self) -> Iterator[Frame]:
        self.skipped = []
        self.reading = self.labeling = None
        for i in self.indices:
            self.reading = i
            try:
                frame = self.sequence[i]
            except InputError as exc:
                name = self.sequence.refs[i].name
                log.warning("skipping frame %d (%s) of %s: %s", i, name, self.sequence.name, exc)
                self.skipped.append((i, name, str(exc)))
                continue
            frame.meta[INDEX_KEY] = i
            yield frame


@dataclass
class FrameStep:
    """One labeled frame of a sequence.

    Attributes
    ----------
    index : int
        Position in the sequence (0-based, counting labeled frames).
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
    motion : pcseg.temporal.Motion or None
        None for the first frame.
    clique : str
        Clique mode actually used for this frame (``warped`` falls back to
        ``same-pixel`` when the motion failed).
    flicker : float
        Fraction of comparable pixels whose label differs from the warped previous
        label (NaN for the first frame or without a usable motion).
    tied_fraction : float
        Fraction of valid pixels with an inter-frame clique.
    ms : float
        Wall time for the frame on the labeling thread (motion, labeling, flicker; the
        cloud and features too unless they were prepared ahead, see ``read_ahead``).
    source_index : int
        (property) The frame's index in its listed sequence (:class:`ListedFrames`), or
        :attr:`index` for frames given otherwise.
    """

    index: int
    frame: Frame
    result: FrameResult
    motion: Motion | None
    clique: str
    flicker: float
    tied_fraction: float
    ms: float

    @property
    def source_index(self) -> int:
        """The frame's index in its listed sequence, or :attr:`index`."""
        return int(self.frame.meta.get(INDEX_KEY, self.index))


@dataclass
class _Previous:
    """What a frame keeps of the frame before it."""

    frame: Frame
    labels: np.ndarray      # (H, W) int32
    points: np.ndarray      # (H, W, 3) float32, metres, camera frame


def label_sequence(frames: Iterable[Frame], config: LabelConfig | None = None,
                   clique_mode: str = "warped", model: LabelModel | None = None,
                   later_rounds: int = 1, use_poses: bool = True, measure_flicker: bool = True,
                   make_model: Callable[[Frame, FrameInputs], LabelModel] | None = None,
                   read_ahead: bool | None = None) -> Iterator[FrameStep]:
    """Label frames in order.

    Parameters
    ----------
    frames : iterable of pcseg.io.Frame
    config : pcseg.pipeline.LabelConfig, optional
        ``rounds`` applies to the first frame; later frames use ``later_rounds``.
    clique_mode : {"warped", "same-pixel", "none"}
    model : LabelModel, optional
        A supervised model, or None for unsupervised segments (k-means on the first
        frame, then carried and re-estimated). A model with a ``for_frame(features)``
        method (the structure model) is carried by it to each new frame, so that it
        follows the camera (gravity, wall directions) while keeping its label indices.
    later_rounds : int
    use_poses : bool
        Prefer the layout's poses over odometry.
    measure_flicker : bool
        Estimate the motion even when the clique mode does not need it, to measure
        flicker.
    make_model : callable, optional
        ``make_model(frame, inputs) -> model`` builds the first frame's model from its
        :func:`pcseg.pipeline.frame_inputs` when ``model`` is None (e.g.
        :func:`pcseg.structure.prepare_structure`).
    read_ahead : bool, optional
        Read the next frame and compute its cloud and features on a worker thread while
        the current one is labeled (module docstring); False does everything on the
        calling thread. Default: when :func:`spare_cpu`. The labels are the same either
        way.

    Yields
    ------
    FrameStep
    """
    # Validate now, not at the first frame: this function returns a generator.
    check_choice("clique mode", clique_mode, CLIQUE_MODES)
    config = config or LabelConfig()
    later = LabelConfig(**{**config.to_dict(), "rounds": later_rounds})
    return _steps(frames, config, later, clique_mode, model, use_poses, measure_flicker,
                  make_model, spare_cpu() if read_ahead is None else read_ahead)


def _prepared(frame: Frame, config: LabelConfig) -> FrameInputs | None:
    return frame_inputs(frame, config) if frame.depth_m.size <= READ_AHEAD_MAX_PIXELS else None


def _read_ahead(frames: Iterable[Frame], config: LabelConfig, later: LabelConfig,
                ) -> Iterator[tuple[Frame, FrameInputs | None]]:
    """(frame, inputs) in order, the next pair made on a worker thread while the caller
    works on the current one; inputs None for frames above READ_AHEAD_MAX_PIXELS.
    An error reading or preparing a frame is raised when that frame is due, as without
    the worker."""
    it = iter(frames)

    def fetch(cfg):
        frame = next(it, None)
        return None if frame is None else (frame, _prepared(frame, cfg))

    # One frame ahead at most; the pool's exit waits for a frame in flight, so nothing of
    # this run is still running when the generator is closed.
    with ThreadPoolExecutor(1, thread_name_prefix="pcseg-read-ahead") as pool:
        pending = pool.submit(fetch, config)
        while (item := pending.result()) is not None:
            pending = pool.submit(fetch, later)
            yield item


def _steps(frames, config, later, clique_mode, model, use_poses, measure_flicker, make_model,
           read_ahead=True):
    prev: _Previous | None = None
    listed = frames if isinstance(frames, ListedFrames) else None
    pairs = _read_ahead(frames, config, later) if read_ahead else \
        ((frame, None) for frame in frames)
    for index, (frame, inputs) in enumerate(pairs):
        t0 = time.perf_counter()
        if listed is not None:
            listed.labeling = frame.meta.get(INDEX_KEY)
        motion = None
        if prev is not None and (clique_mode == "warped" or measure_flicker):
            motion = estimate_motion(prev.frame, frame, use_poses)
        if prev is not None and prev.labels.shape != frame.shape and clique_mode == "same-pixel":
            log.warning("%s: size changed; no inter-frame cliques", frame.name)
        ref = None
        if prev is not None:
            ref = previous_labels(clique_mode, prev.labels, prev.points, motion,
                                  frame.intrinsics, frame.depth_m)
        used = clique_mode
        if clique_mode == "warped" and motion is not None and not motion.ok:
            used = "same-pixel"
        cfg = later if prev is not None else config
        if prev is None and model is None and make_model is not None:
            inputs = frame_inputs(frame, cfg) if inputs is None else inputs
            model = make_model(frame, inputs)
        elif prev is not None and hasattr(model, "track"):
            # Moved by the camera motion, refitted only when it stops explaining the frame.
            inputs = frame_inputs(frame, cfg) if inputs is None else inputs
            model = model.track(inputs.features, motion)
        elif prev is not None and hasattr(model, "for_frame"):
            inputs = frame_inputs(frame, cfg) if inputs is None else inputs
            model = model.for_frame(inputs.features)
        result = label_frame(frame, cfg, model=model, prev_labels=ref, init=ref, inputs=inputs)
        labels = result.labels
        fl = float("nan")
        if measure_flicker and motion is not None and motion.ok:
            warped = ref if used == "warped" else warp_labels(
                prev.labels, prev.points, motion.transform, frame.intrinsics, frame.depth_m)
            fl = flicker(labels, warped)
        valid = result.cloud.valid
        # count_nonzero: a bool .sum() adds int64s, five times slower on a 640x480 frame.
        tied = (np.count_nonzero((ref >= 0) & valid) / max(np.count_nonzero(valid), 1)
                if ref is not None else 0.0)
        model = result.model if result.model.supervised else \
            result.model.refit(result.features, labels)
        ms = (time.perf_counter() - t0) * 1e3
        yield FrameStep(index, frame, result, motion, used if prev is not None else "none",
                        fl, tied, ms)
        prev = _Previous(frame, labels, result.cloud.points)


def summarize_flicker(values: Iterable[float]) -> dict:
    """Mean and median of per-frame flicker values, ignoring NaN."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    if not v.size:
        return {"mean": None, "median": None, "frames": 0}
    return {"mean": float(v.mean()), "median": float(np.median(v)), "frames": int(v.size)}
