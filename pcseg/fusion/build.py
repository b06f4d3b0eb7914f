"""Labeling a capture frame by frame and fusing it into a :class:`LabelGrid`
(:func:`fuse_capture`).

Each frame is labeled by :func:`pcseg.pipeline.label_sequence` (the code ``pcseg
sequence`` runs: inter-frame cliques, carried class or structure models, so that a label
means the same surface family in every frame), given its pose by a
:class:`~pcseg.fusion.trajectory.PoseTracker` (layout poses, or chained odometry), and
fused: depth and colour into the TSDF, its labels as votes. Only the previous frame and
the voxel map are held, so memory grows with the mapped volume, not with the frames.

Keyframes (``fuse_every`` n > 1): only every n-th frame and the last one are labeled,
tracked and fused; the frames between are passed over before labeling, and odometry runs
from keyframe to keyframe.
:func:`keyframe_listing` strides a :class:`~pcseg.pipeline.sequence.ListedFrames` so that
they are not even read (what ``pcseg map`` does).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pcseg.errors import InputError
from pcseg.fusion.grid import LabelGrid
from pcseg.fusion.trajectory import PoseTracker
from pcseg.io import Frame, Intrinsics
from pcseg.pipeline.config import LabelConfig
from pcseg.pipeline.frame import FrameInputs, LabelModel
from pcseg.pipeline.sequence import INDEX_KEY, FrameStep, ListedFrames, label_sequence

log = logging.getLogger(__name__)

__all__ = ["FusedCapture", "FusedFrame", "fuse_capture", "auto_label_stride",
           "keyframe_listing"]


@dataclass
class FusedFrame:
    """A frame fused into the map.

    Attributes
    ----------
    index : int
        Position in the input stream (the listed index for
        :class:`~pcseg.pipeline.sequence.ListedFrames`), counting the frames passed over
        between keyframes.
    name : str
    timestamp : float or None
    pose : (4, 4) float64
        Camera-to-world.
    """

    index: int
    name: str
    timestamp: float | None
    pose: np.ndarray


@dataclass
class FusedCapture:
    """What :func:`fuse_capture` built.

    Attributes
    ----------
    grid : LabelGrid
        In world coordinates.
    frames : list of FusedFrame
    skipped : list of (str, str)
        (frame name, reason) of the frames labeled but not fused (no usable pose).
    names : list of str
        Label names by index (the last frame's model's).
    up_hint : (3,) float64
        Mean gravity-up of the frames, world coordinates.
    intrinsics : pcseg.io.Intrinsics
    pose_source : str
        ``"poses"`` or ``"odometry"``.
    labeled : int
        Frames labeled (the keyframes reached).
    timings_ms : dict of str -> list of float
        Per-frame milliseconds of each stage (``label``, ``track``, ``fuse``, ``votes``).
    peak_rss_mb : float
    last_step : FrameStep or None
        The last labeled frame.
    between_keyframes : int
        Input frames passed over, not labeled, between keyframes (``fuse_every``).
    """

    grid: LabelGrid
    frames: list[FusedFrame]
    skipped: list[tuple[str, str]]
    names: list[str]
    up_hint: np.ndarray
    intrinsics: Intrinsics
    pose_source: str
    labeled: int
    timings_ms: dict[str, list[float]] = field(default_factory=dict)
    peak_rss_mb: float = float("nan")
    last_step: FrameStep | None = None
    between_keyframes: int = 0


def auto_label_stride(voxel_size_m: float, fx: float, range_m: float = 2.5) -> int:
    """Pixel stride of the label votes: about one vote per voxel at ``range_m``.

    A 640x480 Kinect frame (fx 585) at 2 cm voxels votes from every 4th pixel: 19 200
    votes a frame, a few milliseconds.
    """
    return int(np.clip(np.floor(voxel_size_m * fx / range_m), 1, 8))


def keyframe_listing(listed: ListedFrames, every: int) -> ListedFrames:
    """Every ``every``-th frame of a listing from the first, and the last, as a new listing
    of the same sequence: the frames between are never read (nor decoded).

    The last frame is a keyframe too, so that the map reaches the end of the capture and a
    capture shorter than ``every`` still has two. Keyframes are fixed positions in the
    list: an unreadable keyframe is skipped (and recorded in the new listing's
    ``skipped``), not replaced by its neighbour.

    Parameters
    ----------
    listed : pcseg.pipeline.sequence.ListedFrames
    every : int
        >= 1; 1 returns a listing of the same frames.

    Returns
    -------
    pcseg.pipeline.sequence.ListedFrames
    """
    if int(every) != every or every < 1:
        raise InputError(f"keyframe interval is {every!r}; expected an integer >= 1")
    keyed = ListedFrames(listed.sequence)
    keys = listed.indices[::int(every)]
    if len(keys) and keys[-1] != listed.indices[-1]:
        keys = [*keys, listed.indices[-1]]
    keyed.indices = keys
    return keyed


class _Keyframes:
    """Every ``every``-th frame of ``frames`` from the first, and the last; the others are
    dropped as they come, before anything is done with them (the latest one is held until
    the next comes: it may be the last).

    Attributes
    ----------
    positions : list of int
        Input position of each frame yielded.
    seen : int
        Input frames produced so far, dropped ones included.
    """

    def __init__(self, frames: Iterable[Frame], every: int) -> None:
        self.frames, self.every = frames, every
        self.positions: list[int] = []
        self.seen = 0

    def __iter__(self) -> Iterator[Frame]:
        held = None
        for i, frame in enumerate(self.frames):
            self.seen = i + 1
            if i % self.every == 0:
                held = None
                self.positions.append(i)
                yield frame
            else:
                held = frame
        if held is not None:
            self.positions.append(self.seen - 1)
            yield held


def _up_world(step: FrameStep, pose: np.ndarray) -> np.ndarray | None:
    gravity = getattr(step.result.model, "gravity", None)
    if gravity is None:
        return None
    return pose[:3, :3] @ np.asarray(gravity.up, np.float64)


def fuse_capture(frames: Iterable[Frame], config: LabelConfig | None = None, *,
                 n_labels: int, model: LabelModel | None = None,
                 make_model: Callable[[Frame, FrameInputs], LabelModel] | None = None,
                 clique_mode: str = "warped", later_rounds: int = 1, use_poses: bool = True,
                 voxel_size_m: float = 0.02, sdf_trunc_m: float | None = None,
                 depth_max_m: float = 5.0, label_stride: int | None = None,
                 fuse_every: int = 1,
                 on_step: Callable[[FrameStep], Any] | None = None,
                 progress: Any = None) -> FusedCapture:
    """Label frames in order and fuse them into one labeled voxel map.

    Parameters
    ----------
    frames : iterable of pcseg.io.Frame
    config : pcseg.pipeline.LabelConfig, optional
    n_labels : int
        Label vote channels (the most labels the model can reach: 3 + max walls in
        structure mode, the segments or the trained classes otherwise).
    model, make_model, clique_mode, later_rounds
        As for :func:`pcseg.pipeline.label_sequence`.
    use_poses : bool
        The layout's poses when the first frame has one; else chained odometry.
    voxel_size_m : float
    sdf_trunc_m : float, optional
        Default 4 voxels.
    depth_max_m : float
        Farther depths are not fused.
    label_stride : int, optional
        Votes from every n-th pixel; default :func:`auto_label_stride`.
    fuse_every : int
        Label, track and fuse every n-th frame of ``frames`` from the first, and the last
        (keyframes); the frames between are dropped before labeling, and odometry runs
        between consecutive keyframes. They are still produced by ``frames``: to have them not
        even read, pass ``keyframe_listing(listed, n)`` and ``fuse_every=1`` instead.
    on_step : callable, optional
        Called with every labeled :class:`~pcseg.pipeline.sequence.FrameStep`.
    progress : object, optional
        With ``update(n)`` (a tqdm bar).

    Returns
    -------
    FusedCapture

    Raises
    ------
    InputError
        For bad parameters, or when no frame could be labeled.
    """
    from pcseg.pipeline.jobs import rss_mb

    if fuse_every < 1:
        raise InputError(f"fuse_every is {fuse_every}; expected >= 1")
    if label_stride is not None and label_stride < 1:
        raise InputError(f"label stride is {label_stride}; expected >= 1")
    if not depth_max_m > 0:
        raise InputError(f"depth_max_m is {depth_max_m}; expected > 0")
    grid = LabelGrid(n_labels, voxel_size_m, sdf_trunc_m)
    tracker = PoseTracker(use_poses, depth_max_m=min(depth_max_m, 5.0))
    keyed = _Keyframes(frames, fuse_every)
    steps = label_sequence(keyed, config, clique_mode, model=model,
                           later_rounds=later_rounds, use_poses=use_poses,
                           make_model=make_model)
    fused: list[FusedFrame] = []
    skipped: list[tuple[str, str]] = []
    ups: list[np.ndarray] = []
    timings: dict[str, list[float]] = {"label": [], "track": [], "fuse": [], "votes": []}
    last_step = None
    intr = None
    names: list[str] = []
    peak = 0.0
    for step in steps:
        frame = step.frame
        timings["label"].append(step.ms)
        t0 = time.perf_counter()
        pose, reason = tracker.track(step.index, frame, step.motion, step.result.features)
        timings["track"].append((time.perf_counter() - t0) * 1e3)
        if pose is None:
            log.warning("%s: not fused: %s", frame.name, reason)
            skipped.append((frame.name, reason))
        else:
            intr = frame.intrinsics if intr is None else intr
            stride = label_stride or auto_label_stride(voxel_size_m, frame.intrinsics.fx)
            t1 = time.perf_counter()
            grid.integrate(frame.depth_m, frame.color, None, frame.intrinsics.matrix,
                           pose, depth_max_m)
            t2 = time.perf_counter()
            grid.add_votes(frame.depth_m, step.result.labels, frame.intrinsics.matrix, pose,
                           depth_max_m, stride)
            t3 = time.perf_counter()
            timings["fuse"].append((t2 - t1) * 1e3)
            timings["votes"].append((t3 - t2) * 1e3)
            position = int(frame.meta.get(INDEX_KEY, keyed.positions[step.index]))
            fused.append(FusedFrame(position, frame.name, frame.timestamp, pose))
            up = _up_world(step, pose)
            if up is not None:
                ups.append(up)
        if step.index == 0 and not ups and getattr(step.result.model, "gravity", None) is None:
            ups.append(_segments_up(step, pose))
        names = list(step.result.names)
        last_step = step
        peak = max(peak, rss_mb())
        if on_step is not None:
            on_step(step)
        if progress is not None:
            progress.update(1)
    if last_step is None:
        raise InputError("no frame could be labeled")
    between = keyed.seen - len(keyed.positions)
    up = np.mean(ups, axis=0) if ups else np.array([0.0, -1.0, 0.0])
    up = up / max(np.linalg.norm(up), 1e-12)
    names = names + [f"label-{k}" for k in range(len(names), n_labels)]
    return FusedCapture(grid, fused, skipped, names[:n_labels], up,
                        intr or last_step.frame.intrinsics, tracker.source or "poses",
                        last_step.index + 1, timings, peak, last_step, between)


def _segments_up(step: FrameStep, pose: np.ndarray | None) -> np.ndarray:
    """Gravity-up of a segments-mode frame in world coordinates (camera -y without one)."""
    from pcseg.cloud.gravity import estimate_gravity
    g = estimate_gravity(step.result.features)
    rot = np.eye(3) if pose is None else pose[:3, :3]
    return rot @ np.asarray(g.up, np.float64)
