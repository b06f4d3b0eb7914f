"""NYU Depth v2 "sync" (BTS): ``rgb_NNNNN.jpg`` + ``sync_depth_NNNNN.png`` in mm,
registered to colour; the NYU RGB camera's intrinsics.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pcseg.io.layouts.base import FrameRef, Sequence, scale_decoder, scale_option
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.pairing import NumberedPairs

__all__ = ["NYU_RGB", "NYUSync"]

#: NYU Depth v2 RGB camera (fx, fy, cx, cy) (NYU toolbox camera_params.m).
NYU_RGB = (518.8579, 519.4696, 325.5824, 253.7362)


class NYUSync(NumberedPairs):
    """NYU Depth v2 "sync" reader (see :attr:`description`)."""

    name = "nyu_sync"
    description = ("NYU Depth v2 'sync' (BTS): rgb_NNNNN.jpg + sync_depth_NNNNN.png (uint16 mm, "
                   "registered); NYU RGB intrinsics 518.86/519.47/325.58/253.74")
    options = {"depth_scale": (1000.0, "depth units per metre")}
    _color = re.compile(r"^rgb_(\d+)\.(jpg|png)$", re.I)
    _depth = re.compile(r"^sync_depth_(\d+)\.png$", re.I)

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        colors, depths = cls._numbered(path)
        refs = [FrameRef(f"rgb_{n}", path / colors.get(n, f"rgb_{n}.jpg"),
                         path / depths.get(n, f"sync_depth_{n}.png"))
                for n in sorted(set(colors) | set(depths), key=int)]
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs, lambda: json_intrinsics_in(path) or default_intrinsics(NYU_RGB))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, scale_decoder(scale),
                        intrinsics_override=override)
