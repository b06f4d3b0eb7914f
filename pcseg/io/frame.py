"""Reading one RGB-D frame: colour, depth in metres, and pinhole intrinsics.

Everything read from disk is validated here, once: a missing or unreadable file, a wrong
dtype, NaN or negative depth, a map with no valid pixel, colour and depth of different
sizes, non-positive focal lengths. Each raises :class:`pcseg.errors.InputError` naming
the input and what was expected.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError

log = logging.getLogger(__name__)

COLOR_SUFFIXES = (".png", ".jpg", ".jpeg", ".ppm", ".bmp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".png", ".pgm", ".npy", ".tif", ".tiff")


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics in pixels.

    Attributes
    ----------
    width, height : int
        Image size the intrinsics belong to.
    fx, fy : float
        Focal lengths in pixels. ``fy`` may be negative (ICL-NUIM's flipped-y
        convention): the cloud's y axis then points up instead of down.
    cx, cy : float
        Principal point in pixels.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            number = isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
            try:
                f = float(v) if number else float("nan")
            except OverflowError:
                f = float("nan")
            if not np.isfinite(f):
                raise InputError(f"intrinsics {name} is {v!r}; expected a finite number")
            object.__setattr__(self, name, f)
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InputError(f"intrinsics {name} is {v!r}; expected a whole number of pixels")
            object.__setattr__(self, name, int(v))
        if self.fx <= 0:
            raise InputError(f"intrinsics fx is {self.fx}; expected a positive focal length")
        if self.fy == 0:
            raise InputError("intrinsics fy is 0; expected a non-zero focal length")
        if self.width <= 0 or self.height <= 0:
            raise InputError(f"intrinsics size is {self.width}x{self.height}; expected positive")

    @property
    def matrix(self):
        """(3, 3) float64 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width, height):
        """Intrinsics for the same camera at another image size."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy,
                          (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)

    def to_json(self):
        """Open3D PinholeCameraIntrinsic JSON (column-major ``intrinsic_matrix``)."""
        return {"width": self.width, "height": self.height,
                "intrinsic_matrix": [self.fx, 0.0, 0.0, 0.0, self.fy, 0.0,
                                     self.cx, self.cy, 1.0]}


@dataclass
class Frame:
    """One RGB-D frame with depth in metres.

    Attributes
    ----------
    color : (H, W, 3) uint8
        RGB colour.
    depth_m : (H, W) float32
        Depth in metres; 0 where there is no measurement.
    intrinsics : Intrinsics
    timestamp : float or None
    pose : (4, 4) float64 or None
        Camera-to-world pose, where the source gives one.
    name : str
    """

    color: np.ndarray
    depth_m: np.ndarray
    intrinsics: Intrinsics
    timestamp: float | None = None
    pose: np.ndarray | None = None
    name: str = "frame"
    meta: dict = field(default_factory=dict)

    @property
    def shape(self):
        return self.depth_m.shape


def _existing(path, what, suffixes):
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} file {str(path)!r} does not exist")
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r} is not a file")
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{what} file {str(path)!r} has suffix {path.suffix!r}; "
                         f"expected one of {', '.join(suffixes)}")
    return path


def _imread(path, flags, what):
    data = np.fromfile(str(path), dtype=np.uint8)
    try:
        img = cv2.imdecode(data, flags) if data.size else None
    except cv2.error:  # e.g. a header claiming more than CV_IO_MAX_IMAGE_PIXELS pixels
        img = None
    if img is None:
        raise InputError(f"{what} file {str(path)!r} could not be decoded as an image")
    return img


def read_color(path):
    """Read a colour image as RGB.

    Parameters
    ----------
    path : str or Path
        PNG, JPEG, PPM, BMP or TIFF; 8-bit grey or colour (16-bit is scaled to 8 bits).

    Returns
    -------
    color : (H, W, 3) uint8
        RGB order.
    """
    path = _existing(path, "color", COLOR_SUFFIXES)
    img = _imread(path, cv2.IMREAD_UNCHANGED, "color")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.dtype != np.uint8:
        raise InputError(f"color file {str(path)!r} has dtype {img.dtype}; expected 8-bit")
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    else:
        raise InputError(f"color file {str(path)!r} has {img.shape[2]} channels; expected 1, 3 or 4")
    return np.ascontiguousarray(img)


def read_depth_raw(path):
    """Read a depth file's samples without converting units.

    16-bit PNG/PGM/TIFF are read as stored (PGM in the standard big-endian order; see
    :func:`swap_bytes` for NYU's little-endian files). ``.npy`` arrays are returned as
    float32 (assumed to be in metres unless a ``depth_scale`` says otherwise).

    Returns
    -------
    raw : (H, W) uint16 or float32
    """
    path = _existing(path, "depth", DEPTH_SUFFIXES)
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:  # ValueError, OSError, MemoryError, tokenize.TokenError...
            raise InputError(f"depth file {str(path)!r} is not a readable .npy array ({exc})") from None
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if arr.ndim != 2:
            raise InputError(f"depth file {str(path)!r} has shape {arr.shape}; expected (H, W)")
        if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
            raise InputError(f"depth file {str(path)!r} has dtype {arr.dtype}; expected a number type")
        return arr.astype(np.float32) if np.issubdtype(arr.dtype, np.floating) else arr
    img = _imread(path, cv2.IMREAD_UNCHANGED, "depth")
    if img.ndim == 3:
        # Some tools save depth with three equal channels.
        if img.shape[2] >= 3 and np.array_equal(img[:, :, 0], img[:, :, 1]):
            img = img[:, :, 0]
        else:
            raise InputError(f"depth file {str(path)!r} has {img.shape[2]} different channels; "
                             "expected a single-channel depth image")
    if img.dtype not in (np.uint16, np.float32):
        raise InputError(f"depth file {str(path)!r} has dtype {img.dtype}; expected 16-bit "
                         "unsigned (or float32 metres); an 8-bit image is not a depth map")
    return img


def swap_bytes(raw):
    """Swap the byte order of 16-bit samples (NYU raw PGM files are little-endian)."""
    return raw.byteswap()


def depth_to_metres(raw, depth_scale=1000.0, depth_max_m=10.0, name="depth"):
    """Convert stored depth samples to metres and validate them.

    Parameters
    ----------
    raw : (H, W) uint16 or float
        Stored samples; 0 means no measurement.
    depth_scale : float
        Stored units per metre (1000 for millimetres, 5000 for TUM, 10000 for NYU's
        0.1 mm labeled set, 1 for float metres).
    depth_max_m : float
        Depths beyond this are treated as invalid (set to 0).
    name : str
        Name of the input for messages.

    Returns
    -------
    depth_m : (H, W) float32
        Metres, 0 where invalid.
    """
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"depth_scale is {depth_scale}; expected a positive number of units per metre")
    if not depth_max_m > 0:
        raise InputError(f"depth_max_m is {depth_max_m}; expected a positive distance in metres")
    raw = np.asarray(raw)
    if raw.ndim != 2:
        raise InputError(f"{name} has shape {raw.shape}; expected (H, W)")
    if np.issubdtype(raw.dtype, np.floating):
        if np.isnan(raw).any():
            raise InputError(f"{name} contains {int(np.isnan(raw).sum())} NaN values; "
                             "expected finite depths (use 0 for missing)")
        if np.isinf(raw).any():
            raise InputError(f"{name} contains infinite values; expected finite depths (0 for missing)")
    if (raw < 0).any():
        raise InputError(f"{name} contains {int((raw < 0).sum())} negative values "
                         f"(minimum {raw.min()}); expected depths >= 0 (0 for missing)")
    # A depth_scale below float32's range, huge raw values or a depth_max_m beyond it
    # overflow: those pixels come out non-finite and are dropped here, so numpy's
    # warnings would say nothing new.
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        depth = raw.astype(np.float32) / np.float32(depth_scale)
        depth[~np.isfinite(depth) | (depth > depth_max_m)] = 0.0
    if not (depth > 0).any():
        raise InputError(f"{name} has no valid pixel (all zero or beyond depth_max_m="
                         f"{depth_max_m} m with depth_scale={depth_scale})")
    return depth


def read_depth(path, depth_scale=1000.0, depth_max_m=10.0, byteswap=False):
    """Read a depth file and return metres.

    Parameters
    ----------
    path : str or Path
        16-bit PNG, PGM or TIFF, or a float ``.npy``.
    depth_scale : float
        Stored units per metre.
    depth_max_m : float
        Farther depths become invalid.
    byteswap : bool
        Swap the byte order of 16-bit samples first.

    Returns
    -------
    depth_m : (H, W) float32
    """
    raw = read_depth_raw(path)
    if byteswap:
        raw = swap_bytes(raw)
    return depth_to_metres(raw, depth_scale, depth_max_m, name=f"depth file {str(path)!r}")


def read_intrinsics(path):
    """Read Open3D PinholeCameraIntrinsic JSON.

    Parameters
    ----------
    path : str or Path
        JSON with ``width``, ``height`` and a column-major 9-element ``intrinsic_matrix``.

    Returns
    -------
    Intrinsics
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"intrinsics file {str(path)!r} does not exist")
    if not path.is_file():
        raise InputError(f"intrinsics {str(path)!r} is not a regular file")
    try:
        data = json.loads(path.read_text())
        matrix = data["intrinsic_matrix"]
        if not isinstance(matrix, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in matrix):
            raise ValueError("intrinsic_matrix must be a list of numbers")
        m = [float(v) for v in matrix]
        if not all(isinstance(data[k], int) and not isinstance(data[k], bool)
                   for k in ("width", "height")):
            raise ValueError("width and height must be whole numbers")
        width, height = data["width"], data["height"]
    except (ValueError, KeyError, TypeError, OverflowError, RecursionError) as exc:
        raise InputError(f"intrinsics file {str(path)!r} is not Open3D PinholeCameraIntrinsic "
                         "JSON (expected width, height and a 9-element column-major "
                         f"intrinsic_matrix): {exc}") from None
    if len(m) != 9:
        raise InputError(f"intrinsics file {str(path)!r} has an intrinsic_matrix of {len(m)} "
                         "elements; expected 9")
    return Intrinsics(width, height, m[0], m[4], m[6], m[7])


def check_frame(color, depth_m, intrinsics, color_name="color", depth_name="depth"):
    """Check that colour, depth and intrinsics fit together.

    Intrinsics given for another image size with the same aspect ratio are rescaled.

    Returns
    -------
    intrinsics : Intrinsics
        Matching the depth size.
    """
    if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
        raise InputError(f"{color_name} has shape {color.shape} and dtype {color.dtype}; "
                         "expected (H, W, 3) uint8")
    if depth_m.ndim != 2:
        raise InputError(f"{depth_name} has shape {depth_m.shape}; expected (H, W)")
    (hd, wd), (hc, wc) = depth_m.shape, color.shape[:2]
    if (hd, wd) != (hc, wc):
        raise InputError(f"{depth_name} is {wd}x{hd} but {color_name} is {wc}x{hc}; "
                         "expected the same size (register and resize them first)")
    if (intrinsics.width, intrinsics.height) != (wd, hd):
        if abs(intrinsics.width * hd - intrinsics.height * wd) > max(wd, hd) * 0.01 * hd:
            raise InputError(f"intrinsics are for {intrinsics.width}x{intrinsics.height} but "
                             f"the images are {wd}x{hd}; expected the same size or aspect ratio")
        log.info("rescaling intrinsics from %dx%d to %dx%d", intrinsics.width,
                 intrinsics.height, wd, hd)
        intrinsics = intrinsics.scaled(wd, hd)
    return intrinsics


def load_frame(color_path, depth_path, intrinsics, depth_scale=1000.0, depth_max_m=10.0,
               byteswap=False):
    """Read and validate one RGB-D frame.

    Parameters
    ----------
    color_path, depth_path : str or Path
    intrinsics : Intrinsics or str or Path
        Intrinsics, or the path of an Open3D PinholeCameraIntrinsic JSON file.
    depth_scale : float
        Stored depth units per metre.
    depth_max_m : float
    byteswap : bool

    Returns
    -------
    Frame
    """
    color = read_color(color_path)
    depth = read_depth(depth_path, depth_scale, depth_max_m, byteswap)
    if not isinstance(intrinsics, Intrinsics):
        intrinsics = read_intrinsics(intrinsics)
    intrinsics = check_frame(color, depth, intrinsics, f"color {str(color_path)!r}",
                             f"depth {str(depth_path)!r}")
    return Frame(color, depth, intrinsics, name=Path(color_path).stem)
