"""SUN RGB-D: a frame folder (``image/``, ``depth/`` or ``depth_bfx/``, ``intrinsics.txt``)
or a folder of such frame folders; depth PNGs store millimetres with the bits rotated by 3.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io.layouts.base import FrameRef, Layout, Sequence
from pcseg.io.layouts.camera import first_size, matrix_intrinsics
from pcseg.io.layouts.files import describe_folder, files_with_suffix, listing, natural_key
from pcseg.io.layouts.pairing import IMAGE_SUFFIXES

__all__ = ["sunrgbd_depth_mm", "SUNRGBD"]

log = logging.getLogger(__name__)


def sunrgbd_depth_mm(raw: np.ndarray) -> np.ndarray:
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


class SUNRGBD(Layout):
    """SUN RGB-D reader (see :attr:`description`); frames may differ in size."""

    name = "sunrgbd"
    description = ("SUN RGB-D: a frame folder (image/*.jpg, depth/*.png or depth_bfx/*.png, "
                   "intrinsics.txt 3x3) or a folder of such frame folders; depth PNG with its "
                   "16 bits rotated: mm = (v >> 3) | (v << 13) & 0xffff")
    options = {"depth_variant": ("raw", "raw (depth/) or filled (depth_bfx/)")}

    @staticmethod
    def _is_frame(folder):
        _, dirs = listing(folder)
        return ("image" in dirs and ("depth" in dirs or "depth_bfx" in dirs)
                and (Path(folder) / "intrinsics.txt").is_file())

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        if cls._is_frame(path):
            return True
        _, dirs = listing(path)
        return any(cls._is_frame(Path(path) / d) for d in dirs)

    @classmethod
    def _frame_ref(cls, folder, variant):
        first = {"raw": ("depth", "depth_bfx"), "filled": ("depth_bfx", "depth")}[variant]
        color = files_with_suffix(folder / "image", IMAGE_SUFFIXES)
        depth = next((d for d in (files_with_suffix(folder / sub, (".png",)) for sub in first)
                      if d), [])
        name = folder.name
        return FrameRef(name, color[0] if color else folder / "image" / f"{name}.jpg",
                        depth[0] if depth else folder / first[0] / f"{name}.png",
                        intrinsics_path=folder / "intrinsics.txt")

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        variant = check_choice("SUN RGB-D depth_variant", opts["depth_variant"], ["raw", "filled"])
        if cls._is_frame(path):
            folders = [path]
        else:
            _, dirs = listing(path)
            folders = [path / d for d in sorted(dirs, key=natural_key) if cls._is_frame(path / d)]
            if not folders:
                raise InputError(f"SUN RGB-D folder {str(path)!r} is not a frame folder (image/, "
                                 "depth/ or depth_bfx/, intrinsics.txt) and holds none; it holds "
                                 f"{describe_folder(path)}")
            if len(folders) < len(dirs):
                log.info("SUN RGB-D %s: %d of %d subfolders are frame folders", path.name,
                         len(folders), len(dirs))
        refs = [cls._frame_ref(f, variant) for f in folders]

        def decode(raw, ref):
            return sunrgbd_depth_mm(raw), 1000.0

        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: matrix_intrinsics(refs[0].intrinsics_path, *first_size(refs)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        same_size=False, intrinsics_override=override)
