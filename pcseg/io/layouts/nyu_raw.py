"""NYU Depth v2 raw: PPM colour + little-endian PGM Kinect disparity, associated by
timestamp (``r-<t>-<n>.ppm`` + ``d-<t>-<n>.pgm``) or by name; not registered to colour.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

from pcseg.errors import InputError
from pcseg.io.layouts.base import FrameRef, Layout, Sequence, max_dt_option
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.files import listing, natural_key
from pcseg.io.layouts.pairing import associate_timestamps
from pcseg.io.layouts.pgm import pgm_decoder

__all__ = ["NYU_DEPTH", "NYURaw"]

log = logging.getLogger(__name__)

#: NYU Depth v2 depth camera (fx, fy, cx, cy) (NYU toolbox camera_params.m).
NYU_DEPTH = (582.6245, 582.6910, 313.0448, 238.4439)


class NYURaw(Layout):
    """NYU Depth v2 raw reader (see :attr:`description`)."""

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
    def detect(cls, path: str | Path) -> bool:
        files, _ = listing(path)
        suffixes = {Path(f).suffix.lower() for f in files}
        return ".ppm" in suffixes and ".pgm" in suffixes

    @staticmethod
    def _key(stem):
        return re.sub(r"colou?r|rgb|image|depth", "", stem, flags=re.I).strip("-_. ")

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        max_dt = max_dt_option(opts["max_dt_s"])
        files, _ = listing(path)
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
            ppm = sorted((f for f in files if f.lower().endswith(".ppm")), key=natural_key)
            pgm = sorted((f for f in files if f.lower().endswith(".pgm")), key=natural_key)
            if len(ppm) == 1 and len(pgm) == 1:
                matched = [(ppm[0], pgm[0])]
            else:
                by_key = {cls._key(Path(f).stem).lower(): f for f in pgm}
                matched = [(c, by_key[cls._key(Path(c).stem).lower()]) for c in ppm
                           if cls._key(Path(c).stem).lower() in by_key]
            if not matched:
                raise InputError(f"NYU raw folder {str(path)!r} has {len(ppm)} .ppm and "
                                 f"{len(pgm)} .pgm files but no pair with matching names; "
                                 "expected r-<t>-<n>.ppm + d-<t>-<n>.pgm or X_color.ppm + "
                                 "X_depth.pgm")
            refs = [FrameRef(cls._key(Path(c).stem) or Path(c).stem, path / c, path / d)
                    for c, d in matched]
        decode, encoding = pgm_decoder(opts["encoding"], refs, f"NYU raw {path.name}")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs, lambda: json_intrinsics_in(path) or default_intrinsics(NYU_DEPTH))
        log.info("NYU raw depth is in the depth camera's frame, not registered to colour")
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        registered=False, intrinsics_override=override)
