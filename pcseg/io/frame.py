"""One RGB-D frame: colour, depth in float metres and the intrinsics that fit them.

:class:`Frame` is the boundary every reader, the synthetic renderer and a caller's own
arrays go through: it accepts depth only as floating-point metres, and raises
:class:`pcseg.errors.InputError` for integer depth (raw sensor units such as uint16
millimetres) or depths beyond :data:`MAX_DEPTH_M`. :func:`check_frame` checks that colour,
depth and intrinsics fit together; :func:`load_frame` reads the three files
(:mod:`pcseg.io.images`, :mod:`pcseg.io.intrinsics`) and returns a checked :class:`Frame`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError
from pcseg.io.images import invalid_depth_values, read_color, read_depth
from pcseg.io.intrinsics import Intrinsics, read_intrinsics

__all__ = ["MAX_DEPTH_M", "Frame", "check_frame", "check_metres", "load_frame"]

log = logging.getLogger(__name__)

#: Deeper than any room a depth camera sees: finite depths beyond this many metres mean
#: the map is in other units (millimetres reach thousands).
MAX_DEPTH_M = 100.0

_CONVERT = ("divide by the depth scale (e.g. depth / 1000 for millimetres) or read the file "
            "with pcseg.io.read_depth")


def check_metres(depth_m: Any, how: str = _CONVERT) -> None:
    """Raise InputError unless ``depth_m`` is floating point with no finite value too far.

    ``how`` ends the message: how to convert the depth to metres.
    """
    depth = np.asarray(depth_m)
    if not np.issubdtype(depth.dtype, np.floating):
        raise InputError(f"depth is {depth.dtype}; expected float32 metres: {how}")
    # One comparison in the common case; NaN compares False and inf is left to the readers.
    if depth.size and (depth > MAX_DEPTH_M).any():
        finite = depth[np.isfinite(depth)]
        if finite.size and float(finite.max()) > MAX_DEPTH_M:
            raise InputError(f"depth values reach {float(finite.max()):.6g} m; expected metres "
                             f"(no room is deeper than {MAX_DEPTH_M:g} m): this looks like "
                             f"millimetres or another unit; {how}")


@dataclass
class Frame:
    """One RGB-D frame with depth in metres.

    Attributes
    ----------
    color : (H, W, 3) uint8
        RGB colour.
    depth_m : (H, W) float32
        Depth in metres; 0 where there is no measurement. Integer depth, or finite
        depths beyond :data:`MAX_DEPTH_M`, raise :class:`pcseg.errors.InputError`.
    intrinsics : Intrinsics
    timestamp : float or None
    pose : (4, 4) float64 or None
        Camera-to-world pose, where the source gives one.
    name : str
    meta : dict
        Where the frame came from (file paths, registration, timestamps of the source).
    sources : tuple of Path
        Every file the frame was read from (colour, depth, intrinsics, pose and the
        sequence's lists); empty for a frame built from arrays.
    """

    color: np.ndarray
    depth_m: np.ndarray
    intrinsics: Intrinsics
    timestamp: float | None = None
    pose: np.ndarray | None = None
    name: str = "frame"
    meta: dict = field(default_factory=dict)
    sources: tuple[Path, ...] = ()

    def __post_init__(self) -> None:
        check_metres(self.depth_m)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the depth map."""
        return self.depth_m.shape


def check_frame(color: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                color_name: str = "color", depth_name: str = "depth") -> Intrinsics:
    """Check that colour, depth and intrinsics fit together.

    Intrinsics given for another image size with the same aspect ratio are rescaled.

    Parameters
    ----------
    color : (H, W, 3) uint8
    depth_m : (H, W) float32
    intrinsics : Intrinsics
    color_name, depth_name : str
        Names of the inputs for messages.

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
                             f"the images are {wd}x{hd}; expected the same size or aspect "
                             "ratio")
        log.info("rescaling intrinsics from %dx%d to %dx%d", intrinsics.width,
                 intrinsics.height, wd, hd)
        intrinsics = intrinsics.scaled(wd, hd)
    return intrinsics


def load_frame(color_path: str | Path, depth_path: str | Path,
               intrinsics: Intrinsics | str | Path, depth_scale: float = 1000.0,
               depth_max_m: float = 10.0, byteswap: bool = False,
               invalid_depth: tuple[float, ...] | None = None) -> Frame:
    """Read and validate one RGB-D frame.

    Parameters
    ----------
    color_path, depth_path : str or Path
    intrinsics : Intrinsics or str or Path
        Intrinsics, or the path of an Open3D PinholeCameraIntrinsic JSON file.
    depth_scale : float
        Stored depth units per metre.
    depth_max_m : float
        Farther depths become invalid.
    byteswap : bool
        Swap the byte order of 16-bit depth samples first.
    invalid_depth : tuple of float, optional
        Stored depth samples that are holes; default :data:`pcseg.io.images.INVALID_DEPTH`.

    Returns
    -------
    Frame
        Named after the colour file's stem.
    """
    sources = (Path(color_path), Path(depth_path)) if isinstance(intrinsics, Intrinsics) \
        else (Path(color_path), Path(depth_path), Path(intrinsics))
    color = read_color(color_path)
    depth = read_depth(depth_path, depth_scale, depth_max_m, byteswap,
                       invalid_depth_values(invalid_depth))
    if not isinstance(intrinsics, Intrinsics):
        intrinsics = read_intrinsics(intrinsics)
    intrinsics = check_frame(color, depth, intrinsics, f"color {str(color_path)!r}",
                             f"depth {str(depth_path)!r}")
    return Frame(color, depth, intrinsics, name=Path(color_path).stem, sources=sources)
