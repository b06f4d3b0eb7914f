"""Any two folders or globs of colour and depth images, paired by name or order, with an
explicit depth scale and intrinsics; never auto-detected.
"""

from __future__ import annotations

import glob as _glob
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError
from pcseg.io.images import COLOR_SUFFIXES, DEPTH_SUFFIXES, swap_bytes
from pcseg.io.layouts.base import FrameRef, Layout, Sequence, scale_decoder, scale_option
from pcseg.io.layouts.camera import user_intrinsics
from pcseg.io.layouts.files import listing, natural_key

__all__ = ["Folders"]

log = logging.getLogger(__name__)


class Folders(Layout):
    """Reader of any colour and depth globs (see :attr:`description`)."""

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
    def detect(cls, path: str | Path) -> bool:
        return False

    @staticmethod
    def _glob(path, pattern, suffixes):
        pattern = str(pattern if os.path.isabs(str(pattern)) else Path(path) / pattern)
        return sorted((Path(p) for p in _glob.glob(pattern)
                       if Path(p).is_file() and Path(p).suffix.lower() in suffixes),
                      key=lambda p: natural_key(str(p)))

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        if opts["depth_scale"] is None:
            raise InputError("format 'folders' needs depth_scale (depth units per metre: 1000 "
                             "for mm, 5000 for TUM, 1 for float metres)")
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        if intrinsics is None:
            raise InputError("format 'folders' needs intrinsics (an Intrinsics, an Open3D JSON "
                             "path, a 3x3 matrix file or (fx, fy, cx, cy))")
        cglob, dglob = opts["color_glob"], opts["depth_glob"]
        _, dirs = listing(path)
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
        user = user_intrinsics(intrinsics, refs)
        if opts["byteswap"]:
            def decode(raw, ref):
                return swap_bytes(raw) if raw.dtype == np.uint16 else raw, scale
        else:
            decode = scale_decoder(scale)
        return Sequence(Path(path).name, cls.name, user, refs, depth_max_m, decode,
                        intrinsics_override=user)
