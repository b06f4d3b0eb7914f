"""Reading colour and depth images, and converting stored depth samples to metres.

Every file is validated here, once: a missing or unreadable file, a wrong suffix or
dtype, an image larger than ``--max-pixels`` (from its header, before decoding:
:mod:`pcseg.io.headers`), NaN or negative depth, a map with no valid pixel each raise
:class:`pcseg.errors.InputError` naming the file and what was expected.
:func:`read_depth` is :func:`read_depth_raw` (samples as stored), an optional
:func:`swap_bytes`, then :func:`depth_to_metres`.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError
from pcseg.io.headers import check_image_size, jpeg_components

__all__ = ["COLOR_SUFFIXES", "DEPTH_SUFFIXES", "INVALID_DEPTH", "read_color", "read_depth_raw",
           "swap_bytes", "invalid_depth_values", "depth_to_metres", "read_depth"]

#: File suffixes accepted for colour images.
COLOR_SUFFIXES = (".png", ".jpg", ".jpeg", ".ppm", ".bmp", ".tif", ".tiff")
#: File suffixes accepted for depth maps.
DEPTH_SUFFIXES = (".png", ".pgm", ".npy", ".tif", ".tiff")
#: Stored depth samples that mean "no measurement" (holes), whatever the depth scale: 0 and
#: the 16-bit maximum, which Kinect v2 and Azure Kinect drivers write where depth failed.
INVALID_DEPTH = (0.0, 65535.0)


def invalid_depth_values(text: str | float | tuple | list | None) -> tuple[float, ...]:
    """Invalid-depth sentinels from ``"0,65535"`` (or a number or a sequence of them).

    Parameters
    ----------
    text : str, float or sequence of float, optional
        Comma-separated stored sample values; None gives :data:`INVALID_DEPTH`.

    Returns
    -------
    tuple of float
        0 is always included (no measurement).
    """
    if text is None:
        return INVALID_DEPTH
    items = str(text).replace(";", ",").split(",") if isinstance(text, str) else \
        list(np.atleast_1d(text))
    try:
        values = {float(v) for v in items if str(v).strip()}
    except ValueError:
        raise InputError(f"invalid depth values {text!r}; expected stored sample values "
                         "separated by commas, such as 0,65535") from None
    if not all(np.isfinite(v) and v >= 0 for v in values):
        raise InputError(f"invalid depth values {text!r}; expected finite values >= 0")
    return tuple(sorted(values | {0.0}))


def _existing(path: str | Path, what: str, suffixes: tuple[str, ...]) -> Path:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} file {str(path)!r} does not exist")
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r} is not a file")
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{what} file {str(path)!r} has suffix {path.suffix!r}; "
                         f"expected one of {', '.join(suffixes)}")
    return path


@contextlib.contextmanager
def _decoder_messages() -> Iterator[list[str]]:
    """Collect what C decoders print on stderr (``libpng error: ...``) during the block.

    The codecs write straight to file descriptor 2, which would add lines of their own to
    the command's one-line error; the text goes into the error message instead. Anything
    else written to stderr meanwhile (another thread's log line) is passed on after.
    Decodes in several threads share one redirection (the last one out restores fd 2).
    The capture file is made once per process and emptied after each use: a new
    temporary file per decode was about 0.03 ms, twice a frame of a sequence.
    """
    messages: list[str] = []
    with _redirect_lock:
        if _redirect["depth"] == 0:
            try:
                saved = os.dup(2)
            except OSError:  # no stderr at all
                saved = None
            if saved is not None:
                os.dup2(_capture_fd(), 2)
                _redirect["saved"] = saved
        _redirect["depth"] += 1
    try:
        yield messages
    finally:
        with _redirect_lock:
            _redirect["depth"] -= 1
            if _redirect["depth"] == 0 and _redirect.get("saved") is not None:
                saved = _redirect.pop("saved")
                os.dup2(saved, 2)
                os.close(saved)
                text = _take_captured()
                lines = [ln for ln in text.splitlines() if ln]
                messages += [ln for ln in lines if ln.startswith(_CODEC_PREFIXES)]
                rest = [ln for ln in lines if not ln.startswith(_CODEC_PREFIXES)]
                if rest:
                    sys.stderr.write("\n".join(rest) + "\n")


def _capture_fd() -> int:
    """The descriptor of this process's capture file (made at the first use, and again in
    a forked child: a parent's file would be shared, offset and all)."""
    capture = _redirect.get("capture")
    if capture is None or _redirect.get("pid") != os.getpid():
        capture = tempfile.TemporaryFile(buffering=0)
        if "pid" not in _redirect:
            atexit.register(_close_capture)
        _redirect.update(capture=capture, pid=os.getpid())
    return capture.fileno()


def _close_capture() -> None:
    with _redirect_lock:
        capture = _redirect.pop("capture", None)
        if capture is not None and _redirect["depth"] == 0:
            capture.close()


def _take_captured() -> str:
    """What the capture file holds, which is then emptied (offset back to 0)."""
    fd = _redirect["capture"].fileno()
    size = os.lseek(fd, 0, os.SEEK_CUR)  # the codecs' writes advance the shared offset
    if not size:
        return ""
    os.lseek(fd, 0, os.SEEK_SET)
    chunks, left = [], size
    while left > 0:
        chunk = os.read(fd, left)
        if not chunk:
            break
        chunks.append(chunk)
        left -= len(chunk)
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    return b"".join(chunks).decode("utf-8", "replace")


log = logging.getLogger(__name__)
_redirect_lock = threading.Lock()
_redirect: dict = {"depth": 0}


#: How the image codecs start their stderr lines.
_CODEC_PREFIXES = ("libpng", "libtiff", "TIFF", "Corrupt JPEG", "Premature end of JPEG",
                   "Invalid SOS", "Bogus", "Not a JPEG", "JPEG", "[ WARN", "[ERROR",
                   "imread_", "OpenCV")


#: How a JPEG of 1 or 3 components is decoded: straight into RGB (libjpeg-turbo writes
#: either order; a grey one has its grey in all three channels, as :func:`read_color`
#: gives), without EXIF rotation, as ``IMREAD_UNCHANGED`` (which does not rotate either).
_JPEG_RGB = cv2.IMREAD_COLOR_RGB | cv2.IMREAD_IGNORE_ORIENTATION


def _imread(path: Path, flags: int, what: str,
            rgb_jpeg: bool = False) -> tuple[np.ndarray, bool]:
    """The decoded image and whether it is (H, W, 3) RGB already: with ``rgb_jpeg``, a
    JPEG of 1 or 3 components is decoded straight into RGB (:data:`_JPEG_RGB`: one
    colour-order pass less a frame); anything else as ``flags`` say."""
    # The header's size against --max-pixels first: decoding is what costs the memory.
    check_image_size(path, what)
    data = np.fromfile(str(path), dtype=np.uint8)
    rgb = rgb_jpeg and jpeg_components(data) in (1, 3)
    if rgb:
        flags = _JPEG_RGB
    with _decoder_messages() as messages:
        try:
            img = cv2.imdecode(data, flags) if data.size else None
        except cv2.error:  # e.g. a header claiming more than CV_IO_MAX_IMAGE_PIXELS pixels
            img = None
    if img is None:
        why = f" ({'; '.join(dict.fromkeys(messages))[:200]})" if messages else ""
        raise InputError(f"{what} file {str(path)!r} could not be decoded as an image{why}")
    if messages:
        log.debug("%s file %r: %s", what, str(path), "; ".join(dict.fromkeys(messages)))
    return img, rgb


def read_color(path: str | Path) -> np.ndarray:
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
    img, rgb = _imread(path, cv2.IMREAD_UNCHANGED, "color", rgb_jpeg=True)
    if rgb:  # decoded as RGB already: no conversion pass
        return img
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
        raise InputError(f"color file {str(path)!r} has {img.shape[2]} channels; "
                         "expected 1, 3 or 4")
    return np.ascontiguousarray(img)


def read_depth_raw(path: str | Path) -> np.ndarray:
    """Read a depth file's samples without converting units.

    16-bit PNG/PGM/TIFF are read as stored (PGM in the standard big-endian order; see
    :func:`swap_bytes` for NYU's little-endian files). ``.npy`` arrays are returned as
    float32 (assumed to be in metres unless a ``depth_scale`` says otherwise).

    Parameters
    ----------
    path : str or Path
        16-bit PNG, PGM or TIFF, float32 TIFF, or a numeric ``.npy`` array.

    Returns
    -------
    raw : (H, W) uint16 or float32
        Integer ``.npy`` arrays keep their integer dtype.
    """
    path = _existing(path, "depth", DEPTH_SUFFIXES)
    if path.suffix.lower() == ".npy":
        check_image_size(path, "depth")
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:  # ValueError, OSError, MemoryError, tokenize.TokenError...
            raise InputError(f"depth file {str(path)!r} is not a readable .npy array "
                             f"({exc})") from None
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if arr.ndim != 2:
            raise InputError(f"depth file {str(path)!r} has shape {arr.shape}; "
                             "expected (H, W)")
        if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
            raise InputError(f"depth file {str(path)!r} has dtype {arr.dtype}; "
                             "expected a number type")
        if not np.issubdtype(arr.dtype, np.floating):
            return arr
        with np.errstate(over="ignore"):  # said below, in words, not as a warning
            out = arr.astype(np.float32)
        huge = np.isfinite(arr) & ~np.isfinite(out)
        if huge.any():
            raise InputError(f"depth file {str(path)!r} holds {int(huge.sum())} values beyond "
                             f"float32's range (up to {float(np.abs(arr[huge]).max()):.3g}); "
                             "expected depths")
        return out
    img, _ = _imread(path, cv2.IMREAD_UNCHANGED, "depth")
    if img.ndim == 3:
        # Some tools save depth with three equal channels.
        if img.shape[2] >= 3 and np.array_equal(img[:, :, 0], img[:, :, 1]):
            img = img[:, :, 0]
        else:
            raise InputError(f"depth file {str(path)!r} has {img.shape[2]} different "
                             "channels; expected a single-channel depth image")
    if img.dtype not in (np.uint16, np.float32):
        raise InputError(f"depth file {str(path)!r} has dtype {img.dtype}; expected 16-bit "
                         "unsigned (or float32 metres); an 8-bit image is not a depth map")
    return img


def swap_bytes(raw: np.ndarray) -> np.ndarray:
    """Swap the byte order of 16-bit samples (NYU raw PGM files are little-endian).

    Parameters
    ----------
    raw : (H, W) uint16

    Returns
    -------
    swapped : (H, W) uint16
        A new array.
    """
    return raw.byteswap()


def depth_to_metres(raw: np.ndarray, depth_scale: float = 1000.0, depth_max_m: float = 10.0,
                    name: str = "depth",
                    invalid_values: tuple[float, ...] = INVALID_DEPTH) -> np.ndarray:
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
    invalid_values : tuple of float
        Stored samples that are holes (:data:`INVALID_DEPTH`), compared before scaling.

    Returns
    -------
    depth_m : (H, W) float32
        Metres, 0 where invalid.
    """
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"depth_scale is {depth_scale}; expected a positive number of "
                         "units per metre")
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
            raise InputError(f"{name} contains infinite values; expected finite depths "
                             "(0 for missing)")
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        scale = np.float32(depth_scale)
        small_unsigned = raw.dtype.kind == "u" and raw.dtype.itemsize <= 2 and \
            bool(np.isfinite(np.float32(np.iinfo(raw.dtype).max) / scale))
    if small_unsigned:
        # 8- and 16-bit samples (every depth PNG): none is negative and none overflows
        # at this scale, so no sign or finiteness pass; the holes are compared as
        # integers (against a float the samples are cast to float64 first, 5 times
        # slower) and zeroed in one masked pass. About 0.36 -> 0.2 ms at 640x480, the
        # same bits: the samples are exact in float32 and divided in float32 either way.
        depth = raw.astype(np.float32)
        np.divide(depth, scale, out=depth)
        with np.errstate(over="ignore"):  # a depth_max_m beyond float32's range: none
            holes = depth > depth_max_m
        top = np.iinfo(raw.dtype).max
        for value in invalid_values:
            # A value that is not a whole number in the samples' range matches none.
            if value and float(value).is_integer() and 0 < value <= top:
                holes |= raw == int(value)
        depth[holes] = 0.0
    else:
        if (raw < 0).any():
            raise InputError(f"{name} contains {int((raw < 0).sum())} negative values "
                             f"(minimum {raw.min()}); expected depths >= 0 (0 for missing)")
        # A depth_scale below float32's range, huge raw values or a depth_max_m beyond it
        # overflow: those pixels come out non-finite and are dropped here, so numpy's
        # warnings would say nothing new.
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            depth = raw.astype(np.float32) / scale
            depth[~np.isfinite(depth) | (depth > depth_max_m)] = 0.0
        for value in invalid_values:
            if value:
                depth[raw == value] = 0.0
    if not (depth > 0).any():
        raise InputError(f"{name} has no valid pixel (all zero or beyond depth_max_m="
                         f"{depth_max_m} m with depth_scale={depth_scale})")
    return depth


def read_depth(path: str | Path, depth_scale: float = 1000.0, depth_max_m: float = 10.0,
               byteswap: bool = False,
               invalid_values: tuple[float, ...] = INVALID_DEPTH) -> np.ndarray:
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
    invalid_values : tuple of float
        Stored samples that are holes (after the byte swap).

    Returns
    -------
    depth_m : (H, W) float32
        Metres, 0 where invalid.
    """
    raw = read_depth_raw(path)
    if byteswap:
        raw = swap_bytes(raw)
    return depth_to_metres(raw, depth_scale, depth_max_m, name=f"depth file {str(path)!r}",
                           invalid_values=invalid_values)
