"""Image dimensions from a file's header, read before decoding, and the pixel limit.

A small file can declare a huge image (a 2.6 MB PNG of 30000 x 30000 pixels costs seconds
and gigabytes to decode before OpenCV refuses it). :func:`check_image_size` reads only the
few header bytes of PNG (IHDR), JPEG (SOF), PGM / PPM / PBM, BMP, TIFF (first IFD) and
``.npy`` files and refuses, with :class:`pcseg.errors.InputError`, an image of more than
:func:`max_pixels` pixels before any decoding. The limit is ``--max-pixels``
(:data:`DEFAULT_MAX_PIXELS` unless set by :func:`pixel_limit` / :func:`set_max_pixels`).
Formats not recognized here are left to the decoder. Only the standard library is used.
"""

from __future__ import annotations

import ast
import contextlib
import io
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from pcseg.errors import InputError

__all__ = ["DEFAULT_MAX_PIXELS", "image_size", "jpeg_components", "max_pixels", "set_max_pixels",
           "pixel_limit", "check_image_size"]

#: The default limit: 40 million pixels (7300 x 5500), far above any RGB-D camera.
DEFAULT_MAX_PIXELS = 40_000_000

_limit = DEFAULT_MAX_PIXELS

# JPEG start-of-frame markers (baseline, progressive, lossless...; not DHT/JPG/DAC).
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
# Markers without a length field.
_STANDALONE = {0x01, *range(0xD0, 0xD9)}
_PNM_MAGIC = (b"P1", b"P2", b"P3", b"P4", b"P5", b"P6")


def max_pixels() -> int:
    """The current limit on an image's pixels (width x height)."""
    return _limit


def set_max_pixels(limit: int | None) -> None:
    """Set the limit on an image's pixels (None: :data:`DEFAULT_MAX_PIXELS`).

    Parameters
    ----------
    limit : int or None
        At least 1.
    """
    global _limit
    limit = DEFAULT_MAX_PIXELS if limit is None else limit
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise InputError(f"max_pixels is {limit!r}; expected a whole number >= 1")
    _limit = limit


@contextlib.contextmanager
def pixel_limit(limit: int | None) -> Iterator[None]:
    """Within the block, images of more than ``limit`` pixels are refused.

    Parameters
    ----------
    limit : int or None
        None: :data:`DEFAULT_MAX_PIXELS`.
    """
    old = _limit
    set_max_pixels(limit)
    try:
        yield
    finally:
        set_max_pixels(old)


def _png(f: BinaryIO) -> tuple[int, int] | None:
    head = f.read(24)
    if len(head) < 24 or head[12:16] != b"IHDR":
        return None
    return struct.unpack(">II", head[16:24])


def _jpeg(f: BinaryIO) -> tuple[int, int] | None:
    sof = _jpeg_frame(f)
    return None if sof is None else sof[:2]


def _jpeg_frame(f: BinaryIO) -> tuple[int, int, int] | None:
    """(width, height, components) from a JPEG's start-of-frame header."""
    f.seek(2)
    for _ in range(10000):  # a bound on the segments walked: no loop on a hostile file
        byte = f.read(1)
        while byte == b"\xff":  # fill bytes before a marker
            byte = f.read(1)
        if not byte:
            return None
        marker = byte[0]
        if marker in _STANDALONE:
            continue
        if marker in (0xD9, 0xDA):  # end of image / start of scan before any frame header
            return None
        raw = f.read(2)
        if len(raw) < 2:
            return None
        length = struct.unpack(">H", raw)[0]
        if length < 2:
            return None
        if marker in _SOF:
            body = f.read(6)
            if len(body) < 5:
                return None
            height, width = struct.unpack(">HH", body[1:5])
            return width, height, body[5] if len(body) > 5 else 0
        f.seek(length - 2, 1)
    return None


def _pnm(f: BinaryIO) -> tuple[int, int] | None:
    head = f.read(1024)
    tokens: list[bytes] = []
    for line in head[2:].split(b"\n"):
        tokens += line.split(b"#", 1)[0].split()
        if len(tokens) >= 2:
            break
    try:
        width, height = int(tokens[0]), int(tokens[1])
    except (IndexError, ValueError):
        return None
    return width, height


def _bmp(f: BinaryIO) -> tuple[int, int] | None:
    head = f.read(26)
    if len(head) < 26:
        return None
    header_size = struct.unpack("<I", head[14:18])[0]
    if header_size == 12:  # OS/2 BITMAPCOREHEADER: 16-bit sizes
        width, height = struct.unpack("<HH", head[18:22])
    else:
        width, height = struct.unpack("<ii", head[18:26])
    return abs(width), abs(height)


def _tiff(f: BinaryIO) -> tuple[int, int] | None:
    head = f.read(8)
    if len(head) < 8:
        return None
    order = "<" if head[:2] == b"II" else ">"
    magic = struct.unpack(order + "H", head[2:4])[0]
    if magic != 42:  # 43 is BigTIFF: left to the decoder
        return None
    f.seek(struct.unpack(order + "I", head[4:8])[0])
    raw = f.read(2)
    if len(raw) < 2:
        return None
    n = min(struct.unpack(order + "H", raw)[0], 4096)
    size: dict[int, int] = {}
    for _ in range(n):
        entry = f.read(12)
        if len(entry) < 12:
            break
        tag, kind = struct.unpack(order + "HH", entry[:4])
        if tag in (256, 257):  # ImageWidth, ImageLength: SHORT (3) or LONG (4)
            fmt = order + ("H" if kind == 3 else "I")
            size[tag] = struct.unpack(fmt, entry[8:8 + struct.calcsize(fmt)])[0]
    if 256 in size and 257 in size:
        return size[256], size[257]
    return None


def _npy(f: BinaryIO) -> tuple[int, int] | None:
    head = f.read(10)
    if len(head) < 10:
        return None
    if head[6] == 1:
        length = struct.unpack("<H", head[8:10])[0]
    else:
        rest = f.read(2)
        if len(rest) < 2:
            return None
        length = struct.unpack("<I", head[8:10] + rest)[0]
    if length > 65536:
        return None
    try:
        header = ast.literal_eval(f.read(length).decode("latin1"))
        shape = tuple(int(v) for v in header["shape"])
    except (ValueError, SyntaxError, TypeError, KeyError, MemoryError, RecursionError):
        return None
    if len(shape) < 2:
        return None
    return shape[1], shape[0]


def jpeg_components(data: bytes | memoryview) -> int | None:
    """The number of colour components a JPEG's frame header declares (1 grey, 3 YCbCr or
    RGB, 4 CMYK), or None when ``data`` is not a JPEG or its header cannot be read.

    Parameters
    ----------
    data : bytes
        The file's contents (only the header is read).

    Returns
    -------
    int or None
    """
    if bytes(data[:2]) != b"\xff\xd8":
        return None
    try:
        sof = _jpeg_frame(io.BytesIO(data))
    except (struct.error, OverflowError, ValueError):
        return None
    return None if sof is None or sof[2] == 0 else sof[2]


def image_size(path: str | Path) -> tuple[int, int] | None:
    """An image's (width, height) from its file's header, without decoding it.

    Parameters
    ----------
    path : str or Path
        PNG, JPEG, PGM / PPM / PBM, BMP, TIFF or ``.npy`` (recognized by content).

    Returns
    -------
    (width, height) or None
        None when the header is not one of these formats or too short to tell (the
        decoder then decides); an ``.npy`` array gives its first two dimensions.

    Raises
    ------
    OSError
        When the file cannot be opened.
    """
    with open(path, "rb") as f:
        magic = f.read(8)
        f.seek(0)
        try:
            if magic.startswith(b"\x89PNG\r\n\x1a\n"):
                return _png(f)
            if magic.startswith(b"\xff\xd8"):
                return _jpeg(f)
            if magic[:2] in _PNM_MAGIC:
                return _pnm(f)
            if magic.startswith(b"BM"):
                return _bmp(f)
            if magic[:4] in (b"II*\x00", b"MM\x00*"):
                return _tiff(f)
            if magic.startswith(b"\x93NUMPY"):
                return _npy(f)
        except (struct.error, OSError, OverflowError, ValueError):
            return None
    return None


def check_image_size(path: str | Path, what: str = "image",
                     limit: int | None = None) -> tuple[int, int] | None:
    """Refuse an image whose header declares more than ``limit`` pixels, before decoding.

    Parameters
    ----------
    path : str or Path
    what : str
        The input's name in the message (``"color"``, ``"depth"``).
    limit : int, optional
        Default: :func:`max_pixels`.

    Returns
    -------
    (width, height) or None
        As :func:`image_size`.

    Raises
    ------
    InputError
        When the header declares too many pixels, or a zero size.
    """
    limit = max_pixels() if limit is None else limit
    try:
        size = image_size(path)
    except OSError as exc:
        raise InputError(f"{what} file {str(path)!r} cannot be read ({exc.strerror or exc})"
                         ) from None
    if size is None:
        return None
    width, height = size
    if width <= 0 or height <= 0:
        raise InputError(f"{what} file {str(path)!r} declares a size of {width}x{height}; "
                         "expected a non-empty image")
    if width * height > limit:
        raise InputError(f"{what} file {str(path)!r} declares {width}x{height} = "
                         f"{width * height:,} pixels; the limit is {limit:,} (--max-pixels)")
    return size
