"""Reading RGB-D sequences in the common dataset layouts, one frame at a time.

Each layout has a reader in :data:`FORMATS` (name -> reader class) with a ``detect(path)``
test and a ``description`` of what the layout expects. :func:`open_sequence` picks the
reader (``format="auto"`` tries them in the order of :data:`FORMATS`) and returns a
:class:`Sequence`: its frames are listed when it is opened (file names, timestamps, poses)
but read and validated only while iterating, one at a time, so sequences of thousands of
frames stream in constant memory.

Layouts
-------
``tum``          TUM RGB-D: ``rgb.txt`` + ``depth.txt`` associated by timestamp, or a
                 folder of ``N.png`` + ``N_depth.png`` pairs; depth / 5000.
``sevenscenes``  Microsoft 7-Scenes: ``frame-NNNNNN.color.(jpg|png)``, ``.depth.png``,
                 ``.pose.txt``; depth in mm.
``nyu_sync``     NYU Depth v2 "sync" (BTS): ``rgb_NNNNN.jpg`` + ``sync_depth_NNNNN.png``, mm.
``nyu_raw``      NYU Depth v2 raw: PPM colour + little-endian PGM Kinect disparity.
``sunrgbd``      SUN RGB-D frame folders: ``image/``, ``depth/`` or ``depth_bfx/``,
                 ``intrinsics.txt``; depth PNG bits rotated by 3.
``slambook_pgm`` ``color/N.png`` + big-endian 16-bit ``depth/N.pgm`` in mm + ``pose.txt``.
``icl_nuim``     ``color/N.png`` + ``depth/N.png`` (/ 5000) + ``pose.txt``; fy < 0.
``redwood``      Open3D / Redwood: ``color/`` or ``image/`` + ``depth/`` (mm), optional
                 ``.log`` trajectory and PinholeCameraIntrinsic JSON.
``folders``      Any two folders or globs with an explicit depth scale and intrinsics
                 (never auto-detected).

Bad frames in the middle of a sequence (missing, truncated, undecodable, no valid depth)
are skipped with a logged warning and recorded in :attr:`Sequence.skipped`; structural
problems (frames of different sizes, colour and depth of different sizes, timestamps that
do not associate, malformed pose files) raise :class:`pcseg.errors.InputError`.
"""

from __future__ import annotations

import abc
import glob as _glob
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io.frames import (COLOR_SUFFIXES, DEPTH_SUFFIXES, Frame, Intrinsics, check_frame,
                      depth_to_metres, read_color, read_depth_raw, read_intrinsics,
                      swap_bytes)

log = logging.getLogger(__name__)

__all__ = ["FORMATS", "Sequence", "FrameRef", "open_sequence", "list_formats", "detect_format",
           "associate_timestamps", "sunrgbd_depth_mm", "nyu_disparity_to_metres",
           "quaternion_pose", "read_redwood_log", "check_pose", "Layout"]

#: Rotation error allowed in a pose's rotation block, max |R^T R - I|.
POSE_ORTHONORMAL_TOL = 1e-3

# NYU Depth v2 camera constants (NYU toolbox camera_params.m).
NYU_RGB = (518.8579, 519.4696, 325.5824, 253.7362)
NYU_DEPTH = (582.6245, 582.6910, 313.0448, 238.4439)
NYU_DISPARITY_MISSING = 2047
NYU_DEPTH_PARAM_1 = 351.3
NYU_DEPTH_PARAM_2 = 1092.5

# TUM RGB-D calibrated intrinsics of the three Kinects, and the ROS default.
TUM_CAMERAS = {
    "default": (525.0, 525.0, 319.5, 239.5),
    "fr1": (517.3, 516.5, 318.6, 255.3),
    "fr2": (520.9, 521.0, 325.1, 249.7),
    "fr3": (535.4, 539.2, 320.1, 247.6),
}

_IMAGE_SUFFIXES = COLOR_SUFFIXES


# --------------------------------------------------------------------------- helpers

def _natural_key(text):
    """Sort key ordering ``frame2`` before ``frame10``."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", str(text))]


def _listing(path):
    """(files, dirs): the names in folder ``path`` (empty sets if it is not a folder)."""
    files, dirs = set(), set()
    try:
        with os.scandir(path) as it:
            for entry in it:
                try:
                    (dirs if entry.is_dir() else files).add(entry.name)
                except OSError:
                    continue
    except OSError:
        pass
    return files, dirs


def _files_with_suffix(folder, suffixes):
    """Sorted (natural order) files in ``folder`` whose suffix is one of ``suffixes``."""
    files, _ = _listing(folder)
    return sorted((Path(folder) / f for f in files if Path(f).suffix.lower() in suffixes),
                  key=lambda p: _natural_key(p.name))


def _describe_folder(path, limit=8):
    files, dirs = _listing(path)
    names = sorted([d + "/" for d in dirs] + sorted(files), key=_natural_key)
    if not names:
        return "nothing (the folder is empty)"
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} entries)" if len(names) > limit else "")


def _read_numbers(path, what):
    """All whitespace/comma separated numbers of a small text file."""
    if not Path(path).is_file():  # reading a FIFO would block forever
        raise InputError(f"{what} file {str(path)!r} is not a regular file")
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} file {str(path)!r} could not be read ({exc})") from None
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{what} file {str(path)!r} holds text that is not a number; "
                         "expected whitespace-separated numbers") from None


def _matrix_intrinsics(path, width, height):
    """Intrinsics from a text file holding a 3x3 camera matrix (row-major)."""
    vals = _read_numbers(path, "intrinsics")
    if len(vals) != 9:
        raise InputError(f"intrinsics file {str(path)!r} has {len(vals)} numbers; expected a "
                         "3x3 camera matrix (9 numbers)")
    k = np.array(vals).reshape(3, 3)
    if abs(k[0, 1]) > 1e-6 * abs(k[0, 0]) or np.any(np.abs(k[2] - [0, 0, 1]) > 1e-6):
        raise InputError(f"intrinsics file {str(path)!r} is not a pinhole camera matrix "
                         f"[[fx 0 cx] [0 fy cy] [0 0 1]]: {vals}")
    return Intrinsics(int(width), int(height), float(k[0, 0]), float(k[1, 1]), float(k[0, 2]),
                      float(k[1, 2]))


def _image_size(path):
    """(width, height) of an image file, or None if it cannot be read."""
    data = np.fromfile(str(path), dtype=np.uint8) if Path(path).is_file() else np.zeros(0)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except cv2.error:  # e.g. a header claiming more than CV_IO_MAX_IMAGE_PIXELS pixels
        img = None
    return None if img is None else (img.shape[1], img.shape[0])


def check_pose(pose, name):
    """Validate a camera-to-world pose.

    Parameters
    ----------
    pose : (4, 4) array_like
    name : str
        Where the pose came from, for messages.

    Returns
    -------
    pose : (4, 4) float64 or None
        ``None`` (with a warning) if the source marks the pose invalid with non-finite
        values, as ScanNet-style exports do.
    """
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InputError(f"pose {name} has shape {pose.shape}; expected (4, 4)")
    if not np.isfinite(pose).all():
        log.warning("pose %s has non-finite values; treating the pose as unknown", name)
        return None
    r = pose[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > POSE_ORTHONORMAL_TOL or np.linalg.det(r) <= 0 or \
            np.abs(pose[3] - [0, 0, 0, 1]).max() > 1e-6:
        raise InputError(f"pose {name} is not a rigid transform (rotation error {err:.2g}, "
                         f"det {np.linalg.det(r):.3g}, last row {pose[3].tolist()}); "
                         "expected [[R t] [0 0 0 1]] with R orthonormal, det +1")
    return pose


def quaternion_pose(tx, ty, tz, qx, qy, qz, qw, name="pose"):
    """4x4 camera-to-world matrix from a translation and a unit quaternion (TUM order).

    Returns
    -------
    pose : (4, 4) float64
    """
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 1e-6:
        raise InputError(f"{name} has quaternion (qx qy qz qw) = {[qx, qy, qz, qw]}; "
                         "expected a non-zero quaternion")
    w, x, y, z = q / n
    pose = np.eye(4)
    pose[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    pose[:3, 3] = [tx, ty, tz]
    return pose


def _read_quaternion_poses(path):
    """Lines of ``tx ty tz qx qy qz qw`` -> list of (4, 4) poses (comments skipped)."""
    poses = []
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"pose file {str(path)!r} could not be read ({exc})") from None
    for no, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            vals = []
        if len(vals) != 7:
            raise InputError(f"pose file {str(path)!r} line {no} is {line[:60]!r}; expected 7 "
                             "numbers 'tx ty tz qx qy qz qw'")
        poses.append(check_pose(quaternion_pose(*vals, name=f"{path}:{no}"), f"{path}:{no}"))
    return poses


def _looks_like_quaternion_poses(path):
    try:
        with open(path) as fh:
            for line in fh:
                line = line.strip()
                if line and not line.startswith("#"):
                    return len(line.split()) == 7
    except (OSError, UnicodeDecodeError):
        return False
    return False


def read_redwood_log(path):
    """Read a Redwood / Open3D ``.log`` trajectory.

    Each entry is a line of three integers (the first is the frame id) followed by four
    lines of a 4x4 camera-to-world matrix.

    Returns
    -------
    poses : dict of int -> (4, 4) float64 or None
        Frame id -> pose.
    """
    try:
        lines = [(no, ln.split()) for no, ln in
                 enumerate(Path(path).read_text().splitlines(), 1) if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"trajectory file {str(path)!r} could not be read ({exc})") from None
    if len(lines) % 5:
        raise InputError(f"trajectory file {str(path)!r} has {len(lines)} non-empty lines; "
                         "expected 5 per frame (a line of 3 ints, then 4 rows of a 4x4 matrix)")
    poses = {}
    for k in range(0, len(lines), 5):
        no, meta = lines[k]
        try:
            ids = [int(v) for v in meta]
            rows = [[float(v) for v in lines[k + i][1]] for i in range(1, 5)]
        except ValueError:
            ids, rows = [], []
        if len(ids) != 3 or any(len(r) != 4 for r in rows) or len(rows) != 4:
            raise InputError(f"trajectory file {str(path)!r} entry at line {no} is malformed; "
                             "expected a line of 3 integers, then 4 lines of 4 numbers")
        poses[ids[0]] = check_pose(rows, f"{path} frame {ids[0]}")
    return poses


def associate_timestamps(first, second, max_dt_s=0.02, offset_s=0.0):
    """Match two lists of timestamps like TUM's ``associate.py``.

    Candidate pairs closer than ``max_dt_s`` are taken greedily, closest first, each
    timestamp used at most once.

    Parameters
    ----------
    first, second : (N,) and (M,) float
        Timestamps in seconds.
    max_dt_s : float
        Largest accepted difference.
    offset_s : float
        Added to ``second`` before comparing.

    Returns
    -------
    pairs : list of (int, int)
        Indices into ``first`` and ``second``, in increasing order of ``first``.
    """
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(second, dtype=np.float64) + offset_s
    order = np.argsort(b, kind="stable")
    bs = b[order]
    cand = []
    lo = np.searchsorted(bs, a - max_dt_s, side="left")
    hi = np.searchsorted(bs, a + max_dt_s, side="right")
    for i in range(len(a)):
        for k in range(lo[i], hi[i]):
            d = abs(a[i] - bs[k])
            if d < max_dt_s:
                cand.append((d, i, int(order[k])))
    cand.sort()
    used_a, used_b, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    pairs.sort()
    return pairs


def sunrgbd_depth_mm(raw):
    """Decode a SUN RGB-D depth PNG to millimetres.

    SUN RGB-D stores depth with its 16 bits rotated left by 3; the toolbox's
    ``read3dPoints.m`` undoes it with ``bitor(bitshift(d, -3), bitshift(d, 16 - 3))``,
    i.e. ``mm = (v >> 3) | ((v << 13) & 0xffff)``, a rotate right by 3.

    Parameters
    ----------
    raw : (H, W) uint16

    Returns
    -------
    depth_mm : (H, W) uint16
    """
    v = np.asarray(raw)
    if v.dtype != np.uint16:
        raise InputError(f"SUN RGB-D depth has dtype {v.dtype}; expected uint16")
    return ((v >> np.uint16(3)) | (v << np.uint16(13))).astype(np.uint16)


def nyu_disparity_to_metres(disparity):
    """Kinect v1 disparity (NYU raw, after the byte swap) to metres.

    ``depth_m = 351.3 / (1092.5 - d)`` (NYU toolbox ``depth_rel2depth_abs``); 2047 and
    values at or beyond 1092.5 are missing (0).

    Parameters
    ----------
    disparity : (H, W) uint16

    Returns
    -------
    depth_m : (H, W) float32
    """
    d = np.asarray(disparity).astype(np.float64)
    valid = (d < NYU_DISPARITY_MISSING) & (d < NYU_DEPTH_PARAM_2 - 1e-3)
    out = np.zeros(d.shape, dtype=np.float32)
    out[valid] = NYU_DEPTH_PARAM_1 / (NYU_DEPTH_PARAM_2 - d[valid])
    return out


def _pgm_encoding(raw, name):
    """'disparity' if a PGM read big-endian holds byte-swapped Kinect disparity, else 'mm'."""
    nz = raw[raw > 0]
    if nz.size == 0:
        raise InputError(f"depth file {name} is all zero; cannot tell its encoding")
    swapped = swap_bytes(nz)
    if np.mean(swapped <= NYU_DISPARITY_MISSING) > 0.95:
        return "disparity"
    med = float(np.median(nz)) / 1000.0
    if 0.1 <= med <= 20.0:
        return "mm"
    raise InputError(f"depth file {name} holds samples (median {np.median(nz):.0f}, swapped "
                     f"median {np.median(swapped):.0f}) that are neither little-endian Kinect "
                     "disparity (<= 2047 after a byte swap) nor big-endian millimetres; "
                     "pass encoding='disparity' or 'mm'")


# --------------------------------------------------------------------------- sequence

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
    """

    name: str
    color_path: Path
    depth_path: Path
    timestamp: float | None = None
    pose: np.ndarray | None = None
    pose_path: Path | None = None
    intrinsics_path: Path | None = None
    meta: dict = field(default_factory=dict)


def _scale_decoder(depth_scale):
    def decode(raw, ref):
        return raw, depth_scale
    return decode


class Sequence:
    """A lazily read RGB-D sequence.

    Iterating yields :class:`pcseg.io.Frame` objects read one at a time; frames that are
    missing or unreadable are skipped with a warning and listed in :attr:`skipped`.

    Attributes
    ----------
    name : str
        Folder name of the sequence.
    format : str
        Layout name (a key of :data:`FORMATS`).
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
    """

    def __init__(self, name, format, intrinsics, refs, depth_max_m=10.0,
                 decode_depth: Callable | None = None, same_size=True, registered=True,
                 intrinsics_override=None):
        if not refs:
            raise InputError(f"{format} sequence {name!r} has no frames")
        self.name = name
        self.format = format
        self.intrinsics = intrinsics
        self.refs = list(refs)
        self.depth_max_m = float(depth_max_m)
        self.registered = registered
        self.skipped: list[tuple[str, str]] = []
        self._decode = decode_depth or _scale_decoder(1000.0)
        self._same_size = same_size
        self._override = intrinsics_override
        self._size = None  # ((h, w), frame name) of the first frame read
        if not depth_max_m > 0:
            raise InputError(f"depth_max_m is {depth_max_m}; expected a positive distance in metres")

    def __len__(self):
        """Number of frames listed (before any is skipped)."""
        return len(self.refs)

    def __repr__(self):
        return (f"Sequence(name={self.name!r}, format={self.format!r}, frames={len(self)}, "
                f"intrinsics={self.intrinsics})")

    @property
    def names(self):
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

    def __getitem__(self, index) -> Frame:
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
                                name=f"depth file {str(ref.depth_path)!r}")
        return color, depth

    def _pose(self, ref, meta):
        if ref.pose is not None or ref.pose_path is None:
            return ref.pose
        try:
            vals = _read_numbers(ref.pose_path, "pose")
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
            return _matrix_intrinsics(ref.intrinsics_path, width, height)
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
                raise InputError(f"frame {ref.name!r} of {self.name} is {w}x{h} but frame "
                                 f"{first!r} is {w0}x{h0}; expected every frame of a sequence "
                                 "to have the same size")
        intr = check_frame(color, depth, self._intrinsics(ref, w, h),
                           f"color {str(ref.color_path)!r}", f"depth {str(ref.depth_path)!r}")
        if self._same_size and ref.intrinsics_path is None:
            self.intrinsics = intr
        meta = dict(ref.meta, color_path=str(ref.color_path), depth_path=str(ref.depth_path),
                    registered=self.registered)
        pose = self._pose(ref, meta)
        return Frame(color, depth, intr, timestamp=ref.timestamp,
                     pose=None if pose is None else pose.copy(), name=ref.name, meta=meta)


def _first_size(refs, n=5):
    """(width, height) of the first readable colour image among the first ``n`` refs."""
    if not refs:
        raise InputError("the sequence has no frames to learn the image size from")
    for ref in refs[:n]:
        size = _image_size(ref.color_path)
        if size:
            return size
    raise InputError(f"none of the first {min(n, len(refs))} colour images (first "
                     f"{str(refs[0].color_path)!r}) could be read to learn the image size")


def _user_intrinsics(intrinsics, refs):
    """The ``intrinsics=`` argument as Intrinsics (None stays None)."""
    if intrinsics is None or isinstance(intrinsics, Intrinsics):
        return intrinsics
    if isinstance(intrinsics, (str, Path)):
        p = Path(intrinsics)
        if p.suffix.lower() == ".json":
            return read_intrinsics(p)
        if not p.is_file():
            raise InputError(f"intrinsics file {str(p)!r} does not exist")
        return _matrix_intrinsics(p, *_first_size(refs))
    try:
        vals = [float(v) for v in intrinsics]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 4:
        raise InputError(f"intrinsics {intrinsics!r} is not understood; expected an Intrinsics, "
                         "an Open3D JSON path, a 3x3 matrix text file or (fx, fy, cx, cy)")
    return Intrinsics(*_first_size(refs), *vals)


def _default_intrinsics(values, size=(640, 480)):
    return Intrinsics(size[0], size[1], *values)


def _sorted_refs(refs):
    return sorted(refs, key=lambda r: _natural_key(r.name))


# --------------------------------------------------------------------------- readers

class Layout(abc.ABC):
    """Base of the readers in :data:`FORMATS`.

    Subclasses set ``name``, ``description`` (what the layout expects on disk),
    ``options`` (option name -> (default, doc)) and implement :meth:`detect` and
    :meth:`_open`.
    """

    name = ""
    description = ""
    options: dict = {}

    @classmethod
    @abc.abstractmethod
    def detect(cls, path) -> bool:
        """True if folder ``path`` looks like this layout."""

    @classmethod
    def open(cls, path, depth_max_m=10.0, intrinsics=None, **options) -> Sequence:
        """Open folder ``path`` as this layout (see :func:`open_sequence`)."""
        unknown = sorted(set(options) - set(cls.options))
        if unknown:
            valid = ", ".join(cls.options) or "none"
            raise InputError(f"unknown option {unknown[0]!r} for format {cls.name!r}; "
                             f"valid options: {valid}")
        opts = {k: v[0] for k, v in cls.options.items()}
        opts.update(options)
        return cls._open(_check_folder(path), depth_max_m, intrinsics, opts)

    @classmethod
    @abc.abstractmethod
    def _open(cls, path, depth_max_m, intrinsics, opts) -> Sequence:
        """The :class:`Sequence` of folder ``path`` with the layout's options ``opts``."""

    @classmethod
    def _intrinsics_for(cls, intrinsics, refs, fallback):
        """(sequence intrinsics, override or None): the user's, else ``fallback()``."""
        user = _user_intrinsics(intrinsics, refs)
        if user is not None:
            return user, user
        return fallback(), None


def _scale_option(value, what):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f"depth_scale is {value!r}; expected a number of {what}") from None
    if not np.isfinite(value) or value <= 0:
        raise InputError(f"depth_scale is {value}; expected a positive number of {what}")
    return value


def _max_dt_option(value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        value = float("nan")
    if not value > 0:
        raise InputError(f"max_dt_s is {value}; expected a positive number of seconds")
    return value


def _json_intrinsics_in(folder):
    """Open3D PinholeCameraIntrinsic JSON in ``folder``: intrinsic*/camera* first."""
    files, _ = _listing(folder)
    jsons = sorted((f for f in files if f.lower().endswith(".json")),
                   key=lambda f: (not re.search(r"intrinsic|camera", f, re.I), _natural_key(f)))
    for f in jsons:
        try:
            intr = read_intrinsics(Path(folder) / f)
        except InputError:
            continue
        log.info("using intrinsics from %s", Path(folder) / f)
        return intr
    return None


class TUM(Layout):
    name = "tum"
    description = ("TUM RGB-D: rgb.txt and depth.txt ('timestamp path' lines; rgb/ and depth/ "
                   "PNGs), optional groundtruth.txt; or a folder of N.png + N_depth.png pairs. "
                   "Depth uint16 / 5000")
    options = {
        "max_dt_s": (0.02, "largest rgb/depth timestamp difference in seconds"),
        "camera": ("auto", "intrinsics table: auto (from 'freiburgN' in the path), default, "
                   "fr1, fr2, fr3"),
        "depth_scale": (5000.0, "depth units per metre"),
    }

    @classmethod
    def detect(cls, path):
        files, _ = _listing(path)
        if "rgb.txt" in files and "depth.txt" in files:
            return True
        return any(f.endswith("_depth.png") and f[:-10] + ".png" in files for f in files)

    @staticmethod
    def _read_list(path):
        """[(timestamp, relative path)] of a TUM rgb.txt / depth.txt / groundtruth.txt."""
        out = []
        if not Path(path).is_file():  # reading a FIFO would block forever
            raise InputError(f"TUM list {str(path)!r} is not a regular file")
        try:
            lines = Path(path).read_text().splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"TUM list {str(path)!r} could not be read ({exc})") from None
        for no, line in enumerate(lines, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.replace(",", " ").split()
            try:
                t = float(parts[0])
            except ValueError:
                t = None
            if t is None or len(parts) < 2:
                raise InputError(f"TUM list {str(path)!r} line {no} is {line[:60]!r}; expected "
                                 "'timestamp filename'")
            out.append((t, parts[1:]))
        return out

    @classmethod
    def _camera(cls, path, camera):
        check_choice("TUM camera", camera, ["auto", *TUM_CAMERAS])
        if camera == "auto":
            m = re.search(r"freiburg([123])", str(path.resolve()), re.I)
            camera = f"fr{m.group(1)}" if m else "default"
            log.info("TUM camera %s (from the path %s)", camera, path)
        return _default_intrinsics(TUM_CAMERAS[camera])

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        max_dt = _max_dt_option(opts["max_dt_s"])
        files, _ = _listing(path)
        if "rgb.txt" in files and "depth.txt" in files:
            refs = cls._associated(path, max_dt)
        else:
            refs = [FrameRef(f[:-10], path / (f[:-10] + ".png"), path / f) for f in files
                    if f.endswith("_depth.png") and f[:-10] + ".png" in files]
            if not refs:
                raise InputError(f"TUM folder {str(path)!r} has neither rgb.txt + depth.txt nor "
                                 f"N.png + N_depth.png pairs; it holds {_describe_folder(path)}")
            refs = _sorted_refs(refs)

        def fallback():
            return _json_intrinsics_in(path) or cls._camera(path, opts["camera"])

        seq_intr, override = cls._intrinsics_for(intrinsics, refs, fallback)
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m,
                        _scale_decoder(scale), intrinsics_override=override)

    @classmethod
    def _associated(cls, path, max_dt):
        rgb = cls._read_list(path / "rgb.txt")
        depth = cls._read_list(path / "depth.txt")
        if not rgb or not depth:
            raise InputError(f"TUM folder {str(path)!r}: rgb.txt has {len(rgb)} entries and "
                             f"depth.txt {len(depth)}; expected at least one each")
        pairs = associate_timestamps([t for t, _ in rgb], [t for t, _ in depth], max_dt)
        if not pairs:
            raise InputError(
                f"TUM folder {str(path)!r}: no rgb.txt timestamp (span {rgb[0][0]:.3f}-"
                f"{rgb[-1][0]:.3f} s) is within max_dt_s={max_dt} s of a depth.txt timestamp "
                f"(span {depth[0][0]:.3f}-{depth[-1][0]:.3f} s); expected the two lists to "
                "come from the same recording (or raise max_dt_s)")
        if len(pairs) < len(rgb):
            log.info("TUM %s: %d of %d rgb frames have a depth frame within %.3f s",
                     path.name, len(pairs), len(rgb), max_dt)
        gt = {}
        if (path / "groundtruth.txt").is_file():
            gt = cls._groundtruth(path / "groundtruth.txt", [rgb[i][0] for i, _ in pairs], max_dt)
        refs = []
        for k, (i, j) in enumerate(pairs):
            t, (rel, *_) = rgb[i]
            refs.append(FrameRef(Path(rel).stem, path / rel, path / depth[j][1][0],
                                 timestamp=t, pose=gt.get(k), meta={"depth_timestamp": depth[j][0]}))
        return refs

    @classmethod
    def _groundtruth(cls, path, times, max_dt):
        rows = cls._read_list(path)
        if not rows:
            return {}
        gt_t = np.array([t for t, _ in rows])
        order = np.argsort(gt_t)
        gt_t = gt_t[order]
        out = {}
        for k, t in enumerate(times):
            j = int(np.searchsorted(gt_t, t))
            best = min((c for c in (j - 1, j) if 0 <= c < len(gt_t)), key=lambda c: abs(gt_t[c] - t))
            if abs(gt_t[best] - t) < max_dt:
                _, vals = rows[order[best]]
                try:
                    nums = [float(v) for v in vals]
                except ValueError:
                    nums = []
                if len(nums) != 7:
                    raise InputError(f"groundtruth file {str(path)!r} row at t={gt_t[best]} has "
                                     f"{len(vals) + 1} fields; expected 'timestamp tx ty tz qx qy qz qw'")
                out[k] = check_pose(quaternion_pose(*nums), f"{path} t={gt_t[best]}")
        log.info("TUM %s: ground-truth poses for %d of %d frames", path.parent.name, len(out), len(times))
        return out


class _NumberedPairs(Layout):
    """A layout of colour and depth files numbered by the first group of two patterns."""

    _color = _depth = None

    @classmethod
    def _numbered(cls, path):
        """{number: colour file name}, {number: depth file name}."""
        files, _ = _listing(path)
        colors = {m.group(1): f for f in files if (m := cls._color.match(f))}
        depths = {m.group(1): f for f in files if (m := cls._depth.match(f))}
        return colors, depths

    @classmethod
    def detect(cls, path):
        colors, depths = cls._numbered(path)
        return bool(colors) and bool(depths)


class SevenScenes(_NumberedPairs):
    name = "sevenscenes"
    description = ("Microsoft 7-Scenes (one seq-NN folder): frame-NNNNNN.color.jpg/.png, "
                   "frame-NNNNNN.depth.png (uint16 mm, 65535 invalid), frame-NNNNNN.pose.txt "
                   "(4x4 camera-to-world); camera-intrinsics.txt 3x3 here or in the parent, "
                   "else 585/585/320/240")
    options = {"depth_scale": (1000.0, "depth units per metre")}
    _color = re.compile(r"^frame-(\d+)\.color\.(jpg|png)$", re.I)
    _depth = re.compile(r"^frame-(\d+)\.depth\.png$", re.I)

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        colors, depths = cls._numbered(path)
        refs = []
        for num in sorted(set(colors) | set(depths), key=int):
            # A frame with one of its files missing is listed, then skipped when read.
            color = path / colors.get(num, f"frame-{num}.color.jpg")
            depth = path / depths.get(num, f"frame-{num}.depth.png")
            pose = path / f"frame-{num}.pose.txt"
            refs.append(FrameRef(f"frame-{num}", color, depth, pose_path=pose))
        if not refs:
            raise InputError(f"7-Scenes folder {str(path)!r} has no frame-NNNNNN.color/.depth "
                             f"files; it holds {_describe_folder(path)}")

        def fallback():
            for folder in (path, path.parent):
                if (folder / "camera-intrinsics.txt").is_file():
                    return _matrix_intrinsics(folder / "camera-intrinsics.txt", *_first_size(refs))
            log.info("7-Scenes %s: no camera-intrinsics.txt; using 585/585/320/240", path.name)
            return _default_intrinsics((585.0, 585.0, 320.0, 240.0))

        seq_intr, override = cls._intrinsics_for(intrinsics, refs, fallback)
        log.info("7-Scenes colour and depth come from two cameras and are not registered")
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, _scale_decoder(scale),
                        registered=False, intrinsics_override=override)


class NYUSync(_NumberedPairs):
    name = "nyu_sync"
    description = ("NYU Depth v2 'sync' (BTS): rgb_NNNNN.jpg + sync_depth_NNNNN.png (uint16 mm, "
                   "registered); NYU RGB intrinsics 518.86/519.47/325.58/253.74")
    options = {"depth_scale": (1000.0, "depth units per metre")}
    _color = re.compile(r"^rgb_(\d+)\.(jpg|png)$", re.I)
    _depth = re.compile(r"^sync_depth_(\d+)\.png$", re.I)

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        colors, depths = cls._numbered(path)
        refs = [FrameRef(f"rgb_{n}", path / colors.get(n, f"rgb_{n}.jpg"),
                         path / depths.get(n, f"sync_depth_{n}.png"))
                for n in sorted(set(colors) | set(depths), key=int)]
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs, lambda: _json_intrinsics_in(path) or _default_intrinsics(NYU_RGB))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, _scale_decoder(scale),
                        intrinsics_override=override)


def _pgm_decoder(encoding, refs, what):
    """Depth decoder for 16-bit PGM: 'disparity' (little-endian NYU), 'mm' (big-endian)."""
    check_choice(f"{what} encoding", encoding, ["auto", "disparity", "mm"])
    if encoding == "auto":
        for ref in refs[:5]:
            try:
                raw = read_depth_raw(ref.depth_path)
            except InputError:
                continue
            encoding = _pgm_encoding(raw, repr(str(ref.depth_path)))
            break
        else:
            raise InputError(f"none of the first {min(5, len(refs))} depth files of {what} "
                             f"(first {str(refs[0].depth_path)!r}) could be read to tell their "
                             "encoding; pass encoding='disparity' or 'mm'")
        log.info("%s depth PGM encoding: %s", what, encoding)

    if encoding == "disparity":
        def decode(raw, ref):
            if raw.dtype != np.uint16:
                raise InputError(f"depth file {str(ref.depth_path)!r} has dtype {raw.dtype}; "
                                 "expected 16-bit Kinect disparity")
            return nyu_disparity_to_metres(swap_bytes(raw)), 1.0
        return decode, encoding
    return _scale_decoder(1000.0), encoding


class NYURaw(Layout):
    name = "nyu_raw"
    description = ("NYU Depth v2 raw: r-<time>-<n>.ppm + d-<time>-<n>.pgm associated by "
                   "timestamp, or matching *.ppm/*.pgm pairs (e.g. NYU_color.ppm + "
                   "NYU_depth.pgm); PGM little-endian Kinect disparity, depth_m = "
                   "351.3 / (1092.5 - d), 2047 missing; depth not registered to colour; "
                   "NYU depth-camera intrinsics 582.62/582.69/313.04/238.44")
    options = {
        "max_dt_s": (0.05, "largest rgb/depth timestamp difference in seconds"),
        "encoding": ("auto", "PGM encoding: auto (by value range), disparity, mm"),
    }
    _color = re.compile(r"^r-(\d+(?:\.\d+)?)-(\d+)\.ppm$", re.I)
    _depth = re.compile(r"^d-(\d+(?:\.\d+)?)-(\d+)\.pgm$", re.I)

    @classmethod
    def detect(cls, path):
        files, _ = _listing(path)
        suffixes = {Path(f).suffix.lower() for f in files}
        return ".ppm" in suffixes and ".pgm" in suffixes

    @staticmethod
    def _key(stem):
        return re.sub(r"colou?r|rgb|image|depth", "", stem, flags=re.I).strip("-_. ")

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        max_dt = _max_dt_option(opts["max_dt_s"])
        files, _ = _listing(path)
        rs = sorted((float(m.group(1)), f) for f in files if (m := cls._color.match(f)))
        ds = sorted((float(m.group(1)), f) for f in files if (m := cls._depth.match(f)))
        if rs and ds:
            pairs = associate_timestamps([t for t, _ in ds], [t for t, _ in rs], max_dt)
            if not pairs:
                raise InputError(
                    f"NYU raw folder {str(path)!r}: no depth timestamp (span {ds[0][0]:.3f}-"
                    f"{ds[-1][0]:.3f} s) is within max_dt_s={max_dt} s of a colour timestamp "
                    f"(span {rs[0][0]:.3f}-{rs[-1][0]:.3f} s)")
            refs = [FrameRef(Path(ds[i][1]).stem, path / rs[j][1], path / ds[i][1],
                             timestamp=ds[i][0], meta={"color_timestamp": rs[j][0]})
                    for i, j in pairs]
        else:
            ppm = sorted((f for f in files if f.lower().endswith(".ppm")), key=_natural_key)
            pgm = sorted((f for f in files if f.lower().endswith(".pgm")), key=_natural_key)
            if len(ppm) == 1 and len(pgm) == 1:
                matched = [(ppm[0], pgm[0])]
            else:
                by_key = {cls._key(Path(f).stem).lower(): f for f in pgm}
                matched = [(c, by_key[cls._key(Path(c).stem).lower()]) for c in ppm
                           if cls._key(Path(c).stem).lower() in by_key]
            if not matched:
                raise InputError(f"NYU raw folder {str(path)!r} has {len(ppm)} .ppm and "
                                 f"{len(pgm)} .pgm files but no pair with matching names; "
                                 "expected r-<t>-<n>.ppm + d-<t>-<n>.pgm or X_color.ppm + X_depth.pgm")
            refs = [FrameRef(cls._key(Path(c).stem) or Path(c).stem, path / c, path / d)
                    for c, d in matched]
        decode, encoding = _pgm_decoder(opts["encoding"], refs, f"NYU raw {path.name}")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs, lambda: _json_intrinsics_in(path) or _default_intrinsics(NYU_DEPTH))
        log.info("NYU raw depth is in the depth camera's frame, not registered to colour")
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        registered=False, intrinsics_override=override)


def _subfolder_frames(path, color_dirs, depth_dir, depth_suffixes, stem_re=None):
    """Pair colour and depth images of two subfolders by file stem.

    Returns
    -------
    refs : list of FrameRef, sorted by name
    color_dir : str
    """
    _, dirs = _listing(path)
    cdir = next((d for d in color_dirs if d in dirs), None)
    if cdir is None or depth_dir not in dirs:
        raise InputError(f"folder {str(path)!r} needs a {' or '.join(d + '/' for d in color_dirs)} "
                         f"and a {depth_dir}/ subfolder; it holds {_describe_folder(path)}")
    colors = {p.stem: p for p in _files_with_suffix(path / cdir, _IMAGE_SUFFIXES)}
    depths = {p.stem: p for p in _files_with_suffix(path / depth_dir, depth_suffixes)}
    if stem_re is not None:
        colors = {k: v for k, v in colors.items() if stem_re.match(k)}
        depths = {k: v for k, v in depths.items() if stem_re.match(k)}
    if not colors or not depths:
        raise InputError(f"folder {str(path)!r} has {len(colors)} colour images in {cdir}/ and "
                         f"{len(depths)} depth images ({', '.join(depth_suffixes)}) in "
                         f"{depth_dir}/; expected at least one of each")
    common = set(colors) & set(depths)
    if common:
        stems = set(colors) | set(depths)
        if len(common) < len(stems):
            log.info("%s: %d colour and %d depth images; %d without a partner are listed and "
                     "will be skipped", path.name, len(colors), len(depths), len(stems) - len(common))
        refs = [FrameRef(s, colors.get(s, path / cdir / (s + ".png")),
                         depths.get(s, path / depth_dir / (s + ".png"))) for s in stems]
        return _sorted_refs(refs), cdir
    if len(colors) == len(depths):
        log.info("%s: colour and depth file names differ; pairing them in sorted order", path.name)
        cs = sorted(colors.values(), key=lambda p: _natural_key(p.name))
        ds = sorted(depths.values(), key=lambda p: _natural_key(p.name))
        return [FrameRef(c.stem, c, d) for c, d in zip(cs, ds)], cdir
    raise InputError(f"folder {str(path)!r}: the {len(colors)} colour and {len(depths)} depth "
                     "file names share no stem and their counts differ; expected matching names")


def _attach_index_poses(refs, poses, source):
    """Give ref ``k`` the pose of line/entry ``N - 1`` (``N`` its number, 1-based names) or ``N``."""
    nums = [int(r.name) if r.name.isdigit() else None for r in refs]
    if all(n is not None for n in nums):
        base = 1 if min(nums) >= 1 else 0
        idx = [n - base for n in nums]
    else:
        idx = list(range(len(refs)))
    missing = 0
    for ref, i in zip(refs, idx):
        if 0 <= i < len(poses):
            ref.pose = poses[i]
        else:
            missing += 1
    if missing:
        log.warning("%s has %d poses; %d of %d frames have none", source, len(poses), missing, len(refs))


class SlambookPGM(Layout):
    name = "slambook_pgm"
    description = ("slambook joinMap (NYU frames): color/N.png + depth/N.pgm (16-bit "
                   "big-endian mm, 0 missing), optional pose.txt 'tx ty tz qx qy qz qw' "
                   "per frame; intrinsics 518/519/325.5/253.5")
    options = {"encoding": ("auto", "PGM encoding: auto (by value range), mm, disparity")}

    @classmethod
    def detect(cls, path):
        _, dirs = _listing(path)
        if "color" not in dirs or "depth" not in dirs:
            return False
        files, _ = _listing(Path(path) / "depth")
        return any(f.lower().endswith(".pgm") for f in files)

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        refs, _ = _subfolder_frames(path, ("color",), "depth", (".pgm",))
        if (path / "pose.txt").is_file():
            _attach_index_poses(refs, _read_quaternion_poses(path / "pose.txt"), path / "pose.txt")
        decode, _ = _pgm_decoder(opts["encoding"], refs, f"slambook {path.name}")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: _json_intrinsics_in(path) or _default_intrinsics((518.0, 519.0, 325.5, 253.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        intrinsics_override=override)


class ICLNUIM(Layout):
    name = "icl_nuim"
    description = ("ICL-NUIM (slambook2 layout): color/N.png + depth/N.png (uint16 / 5000) + "
                   "pose.txt 'tx ty tz qx qy qz qw' (line k = frame k); intrinsics 481.2/-480.0/"
                   "319.5/239.5 (flipped y)")
    options = {"depth_scale": (5000.0, "depth units per metre")}
    _num = re.compile(r"^\d+$")

    @classmethod
    def detect(cls, path):
        path = Path(path)
        _, dirs = _listing(path)
        if "color" not in dirs or "depth" not in dirs or not (path / "pose.txt").is_file():
            return False
        files, _ = _listing(path / "depth")
        return (any(cls._num.match(Path(f).stem) and f.lower().endswith(".png") for f in files)
                and _looks_like_quaternion_poses(path / "pose.txt"))

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        refs, _ = _subfolder_frames(path, ("color",), "depth", (".png",), stem_re=cls._num)
        if (path / "pose.txt").is_file():
            _attach_index_poses(refs, _read_quaternion_poses(path / "pose.txt"), path / "pose.txt")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: _json_intrinsics_in(path) or _default_intrinsics((481.2, -480.0, 319.5, 239.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, _scale_decoder(scale),
                        intrinsics_override=override)


class Redwood(Layout):
    name = "redwood"
    description = ("Open3D / Redwood: color/ or image/ (or rgb/) + depth/ PNGs with matching "
                   "names, depth uint16 mm; optional *trajectory*.log (Redwood log: per frame a "
                   "line of 3 ints then a 4x4 camera-to-world matrix) and PinholeCameraIntrinsic "
                   "JSON; default intrinsics 525/525/319.5/239.5")
    options = {
        "depth_scale": (1000.0, "depth units per metre"),
        "trajectory": (None, "path of a .log trajectory (default: *trajectory*.log in the folder)"),
    }
    _color_dirs = ("color", "image", "rgb")

    @classmethod
    def detect(cls, path):
        path = Path(path)
        _, dirs = _listing(path)
        cdir = next((d for d in cls._color_dirs if d in dirs), None)
        if cdir is None or "depth" not in dirs:
            return False
        files, _ = _listing(path / "depth")
        return any(f.lower().endswith(".png") for f in files)

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        refs, _ = _subfolder_frames(path, cls._color_dirs, "depth", (".png",))
        traj = opts["trajectory"]
        if traj is None:
            files, _ = _listing(path)
            logs = sorted((f for f in files if f.lower().endswith(".log") and "traj" in f.lower()),
                          key=_natural_key)
            if len(logs) > 1:
                log.info("redwood %s: several trajectories %s; using %s", path.name, logs, logs[0])
            traj = path / logs[0] if logs else None
        if traj is not None:
            traj = Path(traj)
            if not traj.is_file():
                raise InputError(f"trajectory file {str(traj)!r} does not exist")
            poses = read_redwood_log(traj)
            by_int = all(r.name.isdigit() for r in refs)
            missing = 0
            for k, ref in enumerate(refs):
                ref.pose = poses.get(int(ref.name) if by_int else k)
                missing += ref.pose is None
            if missing:
                log.warning("trajectory %s: %d of %d frames have no pose", traj, missing, len(refs))
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: _json_intrinsics_in(path) or _default_intrinsics((525.0, 525.0, 319.5, 239.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, _scale_decoder(scale),
                        intrinsics_override=override)


class SUNRGBD(Layout):
    name = "sunrgbd"
    description = ("SUN RGB-D: a frame folder (image/*.jpg, depth/*.png or depth_bfx/*.png, "
                   "intrinsics.txt 3x3) or a folder of such frame folders; depth PNG with its "
                   "16 bits rotated: mm = (v >> 3) | (v << 13) & 0xffff")
    options = {"depth_variant": ("raw", "raw (depth/) or filled (depth_bfx/)")}

    @staticmethod
    def _is_frame(folder):
        _, dirs = _listing(folder)
        return ("image" in dirs and ("depth" in dirs or "depth_bfx" in dirs)
                and (Path(folder) / "intrinsics.txt").is_file())

    @classmethod
    def detect(cls, path):
        if cls._is_frame(path):
            return True
        _, dirs = _listing(path)
        return any(cls._is_frame(Path(path) / d) for d in dirs)

    @classmethod
    def _frame_ref(cls, folder, variant):
        first = {"raw": ("depth", "depth_bfx"), "filled": ("depth_bfx", "depth")}[variant]
        color = _files_with_suffix(folder / "image", _IMAGE_SUFFIXES)
        depth = next((d for d in (_files_with_suffix(folder / sub, (".png",)) for sub in first) if d), [])
        name = folder.name
        return FrameRef(name, color[0] if color else folder / "image" / f"{name}.jpg",
                        depth[0] if depth else folder / first[0] / f"{name}.png",
                        intrinsics_path=folder / "intrinsics.txt")

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        variant = check_choice("SUN RGB-D depth_variant", opts["depth_variant"], ["raw", "filled"])
        if cls._is_frame(path):
            folders = [path]
        else:
            _, dirs = _listing(path)
            folders = [path / d for d in sorted(dirs, key=_natural_key) if cls._is_frame(path / d)]
            if not folders:
                raise InputError(f"SUN RGB-D folder {str(path)!r} is not a frame folder (image/, "
                                 "depth/ or depth_bfx/, intrinsics.txt) and holds none; it holds "
                                 f"{_describe_folder(path)}")
            if len(folders) < len(dirs):
                log.info("SUN RGB-D %s: %d of %d subfolders are frame folders", path.name,
                         len(folders), len(dirs))
        refs = [cls._frame_ref(f, variant) for f in folders]

        def decode(raw, ref):
            return sunrgbd_depth_mm(raw), 1000.0

        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs, lambda: _matrix_intrinsics(refs[0].intrinsics_path, *_first_size(refs)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        same_size=False, intrinsics_override=override)


class Folders(Layout):
    name = "folders"
    description = ("any colour and depth images: two globs (color_glob, depth_glob; default "
                   "color|rgb|image/* and depth/*) paired by name or order, with an explicit "
                   "depth_scale and intrinsics; never auto-detected")
    options = {
        "color_glob": (None, "glob of colour images, relative to the folder or absolute"),
        "depth_glob": (None, "glob of depth images, relative to the folder or absolute"),
        "depth_scale": (None, "depth units per metre (required)"),
        "byteswap": (False, "swap the bytes of 16-bit depth (little-endian PGM)"),
    }

    @classmethod
    def detect(cls, path):
        return False

    @staticmethod
    def _glob(path, pattern, suffixes):
        pattern = str(pattern if os.path.isabs(str(pattern)) else Path(path) / pattern)
        return sorted((Path(p) for p in _glob.glob(pattern)
                       if Path(p).is_file() and Path(p).suffix.lower() in suffixes),
                      key=lambda p: _natural_key(str(p)))

    @classmethod
    def _open(cls, path, depth_max_m, intrinsics, opts):
        if opts["depth_scale"] is None:
            raise InputError("format 'folders' needs depth_scale (depth units per metre: 1000 "
                             "for mm, 5000 for TUM, 1 for float metres)")
        scale = _scale_option(opts["depth_scale"], "depth units per metre")
        if intrinsics is None:
            raise InputError("format 'folders' needs intrinsics (an Intrinsics, an Open3D JSON "
                             "path, a 3x3 matrix file or (fx, fy, cx, cy))")
        cglob, dglob = opts["color_glob"], opts["depth_glob"]
        _, dirs = _listing(path)
        if cglob is None:
            cdir = next((d for d in ("color", "rgb", "image") if d in dirs), None)
            if cdir is None:
                raise InputError(f"folder {str(path)!r} has no color/, rgb/ or image/ subfolder; "
                                 "pass color_glob")
            cglob = f"{cdir}/*"
        if dglob is None:
            if "depth" not in dirs:
                raise InputError(f"folder {str(path)!r} has no depth/ subfolder; pass depth_glob")
            dglob = "depth/*"
        colors = cls._glob(path, cglob, COLOR_SUFFIXES)
        depths = cls._glob(path, dglob, DEPTH_SUFFIXES)
        if not colors or not depths:
            raise InputError(f"color_glob {cglob!r} matches {len(colors)} colour images and "
                             f"depth_glob {dglob!r} {len(depths)} depth images (under "
                             f"{str(path)!r}); expected at least one of each")
        dstems = {p.stem: p for p in depths}
        if all(c.stem in dstems for c in colors):
            pairs = [(c, dstems[c.stem]) for c in colors]
        elif len(colors) == len(depths):
            log.info("folders: pairing %d colour and depth images in sorted order", len(colors))
            pairs = list(zip(colors, depths))
        else:
            raise InputError(f"color_glob {cglob!r} matches {len(colors)} images and depth_glob "
                             f"{dglob!r} {len(depths)}; expected the same names or the same count")
        refs = [FrameRef(c.stem, c, d) for c, d in pairs]
        if len({r.name for r in refs}) < len(refs):
            for k, r in enumerate(refs):
                r.name = f"{k:06d}_{r.name}"
        user = _user_intrinsics(intrinsics, refs)
        if opts["byteswap"]:
            def decode(raw, ref):
                return swap_bytes(raw) if raw.dtype == np.uint16 else raw, scale
        else:
            decode = _scale_decoder(scale)
        return Sequence(Path(path).name, cls.name, user, refs, depth_max_m, decode,
                        intrinsics_override=user)


#: Registry: format name -> reader class, in auto-detection order (most specific first).
FORMATS: dict[str, type[Layout]] = {
    cls.name: cls for cls in (TUM, SevenScenes, NYUSync, NYURaw, SUNRGBD, SlambookPGM,
                              ICLNUIM, Redwood, Folders)
}


def list_formats():
    """The supported layouts.

    Returns
    -------
    formats : list of (str, str)
        (name, description of what the layout expects), in auto-detection order.
    """
    return [(name, cls.description) for name, cls in FORMATS.items()]


def _check_folder(path):
    if path is None:
        raise InputError("sequence path is None; expected a folder")
    path = Path(path)
    if not path.exists():
        raise InputError(f"sequence folder {str(path)!r} does not exist")
    if not path.is_dir():
        raise InputError(f"sequence path {str(path)!r} is a file; expected a folder holding a "
                         "sequence (see list_formats())")
    return path


def detect_format(path):
    """Name of the first layout in :data:`FORMATS` whose ``detect`` accepts ``path``.

    Raises
    ------
    InputError
        If none does; the message lists every layout and what it expects.
    """
    path = _check_folder(path)
    matches = [name for name, cls in FORMATS.items() if cls.detect(path)]
    if not matches:
        expected = "; ".join(f"{name}: {cls.description}" for name, cls in FORMATS.items())
        raise InputError(f"folder {str(path)!r} matches no known RGB-D layout; it holds "
                         f"{_describe_folder(path)}. Expected one of: {expected}. "
                         "Pass format=... (e.g. 'folders' with globs) to choose one")
    if len(matches) > 1:
        log.info("%s looks like %s; using %s (pass format= to choose)", path,
                 " and ".join(matches), matches[0])
    return matches[0]


def open_sequence(path, format="auto", depth_max_m=10.0, intrinsics=None, **options) -> Sequence:
    """Open an RGB-D sequence folder.

    Parameters
    ----------
    path : str or Path
        The sequence folder.
    format : str
        A key of :data:`FORMATS`, or ``"auto"`` to detect it.
    depth_max_m : float
        Depths beyond this many metres are treated as missing.
    intrinsics : Intrinsics or str or Path or (4,) float, optional
        Overrides the layout's intrinsics: an Intrinsics, an Open3D PinholeCameraIntrinsic
        JSON, a text file holding a 3x3 matrix, or (fx, fy, cx, cy) in pixels.
    **options
        Layout options (``FORMATS[name].options``), e.g. ``max_dt_s=0.02`` and
        ``camera="fr1"`` for ``tum``, ``color_glob``, ``depth_glob``, ``depth_scale`` for
        ``folders``. An unknown option raises :class:`InputError` listing the valid ones.

    Returns
    -------
    Sequence
        Frames are read lazily while iterating.
    """
    check_choice("format", format, ["auto", *FORMATS])
    path = _check_folder(path)
    if format == "auto":
        format = detect_format(path)
        log.info("%s: detected format %s", path, format)
    seq = FORMATS[format].open(path, depth_max_m=depth_max_m, intrinsics=intrinsics, **options)
    log.info("opened %s (%s): %d frames", seq.name, seq.format, len(seq))
    return seq
