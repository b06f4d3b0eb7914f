"""The parts every layout reader is made of: :class:`FrameRef` (where one frame's files
are), :class:`Sequence` (the frames, read lazily and validated one at a time) and
:class:`Layout` (the reader base class: ``detect``, ``open`` with checked options).

Bad frames in the middle of a sequence (missing, truncated, undecodable, no valid depth,
or a size other than the first frame's) are skipped with a logged warning and recorded in
:attr:`Sequence.skipped`; structural problems (colour and depth of different sizes,
malformed pose files) raise :class:`pcseg.errors.InputError`.

A sequence whose frames all have timestamps is ordered by time (with a warning when the
layout listed them otherwise), so the inter-frame terms tie neighbours in time. It knows
every file it reads (:meth:`Sequence.files`): the frames' files and what the layout read
when it was opened (:attr:`Sequence.sources`); each frame carries its own
(:attr:`pcseg.io.Frame.sources`).
"""

from __future__ import annotations

import abc
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pcseg.errors import InputError
from pcseg.io.frame import Frame, check_frame
from pcseg.io.images import INVALID_DEPTH, depth_to_metres, read_color, read_depth_raw
from pcseg.io.intrinsics import Intrinsics
from pcseg.io.layouts.camera import matrix_intrinsics, user_intrinsics
from pcseg.io.layouts.files import check_folder, read_numbers, recording_reads
from pcseg.io.layouts.poses import check_pose

__all__ = ["FrameRef", "DepthDecoder", "scale_decoder", "Sequence", "Layout", "scale_option",
           "max_dt_option"]

log = logging.getLogger(__name__)


@dataclass
class FrameRef:
    """Where one frame of a sequence lives; read only when the frame is needed.

    Attributes
    ----------
    name : str
    color_path, depth_path : Path
    timestamp : float or None
        Seconds.
    pose : (4, 4) float64 or None
        Camera-to-world, when known at opening.
    pose_path : Path or None
        A per-frame 4x4 pose text file, read with the frame (7-Scenes).
    intrinsics_path : Path or None
        A per-frame 3x3 intrinsics text file (SUN RGB-D).
    meta : dict
        Passed on to :attr:`pcseg.io.Frame.meta` (e.g. the depth frame's timestamp).
    """

    name: str
    color_path: Path
    depth_path: Path
    timestamp: float | None = None
    pose: np.ndarray | None = None
    pose_path: Path | None = None
    intrinsics_path: Path | None = None
    meta: dict = field(default_factory=dict)

    def files(self) -> tuple[Path, ...]:
        """The files this frame reads: colour, depth, and its pose and intrinsics files."""
        extra = (p for p in (self.pose_path, self.intrinsics_path) if p is not None)
        return (Path(self.color_path), Path(self.depth_path), *map(Path, extra))


#: ``decode(raw, ref) -> (samples, units per metre)``: how a layout's stored depth samples
#: become what :func:`pcseg.io.depth_to_metres` converts.
DepthDecoder = Callable[[np.ndarray, FrameRef], tuple[np.ndarray, float]]


def scale_decoder(depth_scale: float) -> DepthDecoder:
    """The decoder of depth stored as plain units: samples unchanged, ``depth_scale``."""
    def decode(raw, ref):
        return raw, depth_scale
    return decode


class Sequence:
    """A lazily read RGB-D sequence.

    Iterating yields :class:`pcseg.io.Frame` objects read one at a time; frames that are
    missing or unreadable are skipped with a warning and listed in :attr:`skipped`.

    Parameters
    ----------
    name : str
    format : str
    intrinsics : Intrinsics
    refs : list of FrameRef
    depth_max_m : float
        Depths beyond this many metres are treated as missing.
    decode_depth : DepthDecoder, optional
        Stored samples -> (samples, units per metre); default millimetres.
    same_size : bool
        Require every frame to have the size of the first one read.
    registered : bool
    intrinsics_override : Intrinsics, optional
        The caller's intrinsics, used for every frame.

    Attributes
    ----------
    name : str
        Folder name of the sequence.
    format : str
        Layout name (a key of :data:`pcseg.io.FORMATS`).
    intrinsics : Intrinsics
        Intrinsics of the sequence (of its first frame when they vary per frame); updated
        to the actual image size once a frame has been read.
    skipped : list of (str, str)
        (frame name, reason) of the frames skipped during the last iteration.
    refs : list of FrameRef
        Where each frame lives.
    registered : bool
        False when depth and colour come from two cameras and are not registered
        (7-Scenes, NYU raw).
    sources : tuple of Path
        The files the layout read when the sequence was detected and opened (lists, pose
        files, intrinsics, a probed image), set by :meth:`Layout.open`.
    reordered : bool
        True when the layout listed the frames out of timestamp order and they were
        ordered by time.
    """

    def __init__(self, name: str, format: str, intrinsics: Intrinsics,
                 refs: list[FrameRef], depth_max_m: float = 10.0,
                 decode_depth: DepthDecoder | None = None, same_size: bool = True,
                 registered: bool = True, intrinsics_override: Intrinsics | None = None):
        if not refs:
            raise InputError(f"{format} sequence {name!r} has no frames")
        self.name = name
        self.format = format
        self.intrinsics = intrinsics
        self.refs = list(refs)
        self.depth_max_m = float(depth_max_m)
        self.registered = registered
        self.skipped: list[tuple[str, str]] = []
        self.sources: tuple[Path, ...] = ()
        self.reordered = self._order_by_time()
        self._decode = decode_depth or scale_decoder(1000.0)
        # Stored samples that are holes (after decoding); a layout or the caller may set more.
        self.invalid_depth: tuple[float, ...] = INVALID_DEPTH
        self._same_size = same_size
        self._override = intrinsics_override
        self._size = None  # ((h, w), frame name) of the first frame read
        if not depth_max_m > 0:
            raise InputError(f"depth_max_m is {depth_max_m}; expected a positive distance in "
                             "metres")

    def __len__(self) -> int:
        """Number of frames listed (before any is skipped)."""
        return len(self.refs)

    def __repr__(self) -> str:
        return (f"Sequence(name={self.name!r}, format={self.format!r}, frames={len(self)}, "
                f"intrinsics={self.intrinsics})")

    def _order_by_time(self) -> bool:
        """Order the frames by timestamp when all have one; True if that moved any."""
        times = [r.timestamp for r in self.refs]
        if any(t is None for t in times):
            return False
        late = next((k for k in range(1, len(times)) if times[k] < times[k - 1]), None)
        if late is None:
            return False
        log.warning("%s sequence %r lists its frames out of timestamp order (frame %r at "
                    "t=%.6f s comes after %r at t=%.6f s); labeling them in time order",
                    self.format, self.name, self.refs[late].name, times[late],
                    self.refs[late - 1].name, times[late - 1])
        order = sorted(range(len(times)), key=times.__getitem__)  # stable: ties keep order
        self.refs = [self.refs[k] for k in order]
        return True

    def files(self) -> tuple[Path, ...]:
        """Every file the sequence reads, each once: :attr:`sources`, then each frame's.

        Returns
        -------
        paths : tuple of Path
            As the layout names them (not resolved); files listed but missing included.
        """
        out = dict.fromkeys(self.sources)
        for ref in self.refs:
            out.update(dict.fromkeys(ref.files()))
        return tuple(out)

    @property
    def names(self) -> list[str]:
        """list of str: frame names in order."""
        return [r.name for r in self.refs]

    def __iter__(self) -> Iterator[Frame]:
        self.skipped = []
        yielded = 0
        for ref in self.refs:
            frame = self._load(ref, skip=True)
            if frame is not None:
                yielded += 1
                yield frame
        if self.skipped:
            log.warning("%s: skipped %d of %d frames", self.name, len(self.skipped), len(self))
        if yielded == 0:
            raise InputError(f"{self.format} sequence {self.name!r}: none of its {len(self)} "
                             f"frames could be read (first problem: {self.skipped[0][1]})")

    def __getitem__(self, index: int) -> Frame:
        """Read frame ``index``; raises :class:`InputError` if it is unreadable."""
        if not isinstance(index, (int, np.integer)):
            raise InputError(f"frame index {index!r} is not an integer")
        if not -len(self) <= index < len(self):
            raise InputError(f"frame index {index} is out of range for {len(self)} frames")
        return self._load(self.refs[int(index)], skip=False)

    # The split: problems reading one frame's files are skippable; problems with how the
    # frame fits the sequence (sizes, intrinsics) are errors.
    def _read(self, ref):
        color = read_color(ref.color_path)
        raw = read_depth_raw(ref.depth_path)
        units, scale = self._decode(raw, ref)
        depth = depth_to_metres(units, scale, self.depth_max_m,
                                name=f"depth file {str(ref.depth_path)!r}",
                                invalid_values=self.invalid_depth)
        return color, depth

    def _pose(self, ref, meta):
        if ref.pose is not None or ref.pose_path is None:
            return ref.pose
        try:
            vals = read_numbers(ref.pose_path, "pose")
            if len(vals) != 16:
                raise InputError(f"pose file {str(ref.pose_path)!r} has {len(vals)} numbers; "
                                 "expected a 4x4 matrix (16 numbers)")
            return check_pose(np.array(vals).reshape(4, 4), repr(str(ref.pose_path)))
        except InputError as exc:
            log.warning("frame %s: %s; pose left unknown", ref.name, exc)
            meta["pose_error"] = str(exc)
            return None

    def _intrinsics(self, ref, width, height):
        if self._override is not None:
            return self._override
        if ref.intrinsics_path is not None:
            return matrix_intrinsics(ref.intrinsics_path, width, height)
        return self.intrinsics

    def _load(self, ref, skip):
        try:
            color, depth = self._read(ref)
        except InputError as exc:
            if not skip:
                raise
            log.warning("skipping frame %s of %s: %s", ref.name, self.name, exc)
            self.skipped.append((ref.name, str(exc)))
            return None
        h, w = depth.shape
        if self._same_size:
            if self._size is None:
                self._size = ((h, w), ref.name)
            elif self._size[0] != (h, w):
                (h0, w0), first = self._size
                msg = (f"frame {ref.name!r} of {self.name} is {w}x{h} but frame {first!r} is "
                       f"{w0}x{h0}; expected every frame of a sequence to have the same size")
                if not skip:
                    raise InputError(msg)
                log.warning("skipping frame %s of %s: %s", ref.name, self.name, msg)
                self.skipped.append((ref.name, msg))
                return None
        intr = check_frame(color, depth, self._intrinsics(ref, w, h),
                           f"color {str(ref.color_path)!r}", f"depth {str(ref.depth_path)!r}")
        if self._same_size and ref.intrinsics_path is None:
            self.intrinsics = intr
        meta = dict(ref.meta, color_path=str(ref.color_path), depth_path=str(ref.depth_path),
                    registered=self.registered)
        pose = self._pose(ref, meta)
        sources = tuple(dict.fromkeys((*ref.files(), *self.sources)))
        return Frame(color, depth, intr, timestamp=ref.timestamp,
                     pose=None if pose is None else pose.copy(), name=ref.name, meta=meta,
                     sources=sources)


class Layout(abc.ABC):
    """Base of the readers in :data:`pcseg.io.FORMATS`.

    Subclasses set ``name``, ``description`` (what the layout expects on disk),
    ``options`` (option name -> (default, doc)) and implement :meth:`detect` and
    :meth:`_open`.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    options: ClassVar[dict[str, tuple[Any, str]]] = {}

    @classmethod
    @abc.abstractmethod
    def detect(cls, path: str | Path) -> bool:
        """True if folder ``path`` looks like this layout."""

    @classmethod
    def open(cls, path: str | Path, depth_max_m: float = 10.0, intrinsics: object = None,
             **options: Any) -> Sequence:
        """Open folder ``path`` as this layout (see :func:`pcseg.io.open_sequence`)."""
        unknown = sorted(set(options) - set(cls.options))
        if unknown:
            valid = ", ".join(cls.options) or "none"
            raise InputError(f"unknown option {unknown[0]!r} for format {cls.name!r}; "
                             f"valid options: {valid}")
        opts = {k: v[0] for k, v in cls.options.items()}
        opts.update(options)
        with recording_reads() as reads:
            seq = cls._open(check_folder(path), depth_max_m, intrinsics, opts)
            seq.sources = tuple(dict.fromkeys(reads))
        return seq

    @classmethod
    @abc.abstractmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        """The :class:`Sequence` of folder ``path`` with the layout's options ``opts``."""

    @classmethod
    def _intrinsics_for(cls, intrinsics, refs, fallback):
        """(sequence intrinsics, override or None): the user's, else ``fallback()``."""
        user = user_intrinsics(intrinsics, refs)
        if user is not None:
            return user, user
        return fallback(), None


def scale_option(value: object, what: str) -> float:
    """A ``depth_scale`` option as a positive finite float (``what``: its unit, for messages)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"depth_scale is {value!r}; expected a number of {what}") from None
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"depth_scale is {value}; expected a positive number of {what}")
    return value


def max_dt_option(value: object) -> float:
    """A ``max_dt_s`` option as a positive float of seconds."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        value = float("nan")
    if not value > 0:
        raise InputError(f"max_dt_s is {value}; expected a positive number of seconds")
    return value
