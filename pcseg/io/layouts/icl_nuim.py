"""ICL-NUIM in the slambook2 layout: ``color/N.png`` + ``depth/N.png`` (/ 5000) +
``pose.txt`` (line k = frame k); its camera has a negative ``fy`` (flipped y).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pcseg.io.layouts.base import Layout, Sequence, scale_decoder, scale_option
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.files import listing, note_read
from pcseg.io.layouts.pairing import subfolder_frames
from pcseg.io.layouts.poses import (
    attach_index_poses,
    looks_like_quaternion_poses,
    read_quaternion_poses,
)

__all__ = ["ICLNUIM"]


class ICLNUIM(Layout):
    """ICL-NUIM reader (see :attr:`description`)."""

    name = "icl_nuim"
    description = ("ICL-NUIM (slambook2 layout): color/N.png + depth/N.png (uint16 / 5000) + "
                   "pose.txt 'tx ty tz qx qy qz qw' (line k = frame k); intrinsics 481.2/-480.0/"
                   "319.5/239.5 (flipped y)")
    options = {"depth_scale": (5000.0, "depth units per metre")}
    _num = re.compile(r"^\d+$")

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        path = Path(path)
        _, dirs = listing(path)
        if "color" not in dirs or "depth" not in dirs or not (path / "pose.txt").is_file():
            return False
        files, _ = listing(path / "depth")
        return (any(cls._num.match(Path(f).stem) and f.lower().endswith(".png") for f in files)
                and looks_like_quaternion_poses(path / "pose.txt"))

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        refs, _ = subfolder_frames(path, ("color",), "depth", (".png",), stem_re=cls._num)
        note_read(path / "pose.txt")  # its appearing counts too
        if (path / "pose.txt").is_file():
            attach_index_poses(refs, read_quaternion_poses(path / "pose.txt"), path / "pose.txt")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: json_intrinsics_in(path) or default_intrinsics((481.2, -480.0, 319.5, 239.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, scale_decoder(scale),
                        intrinsics_override=override)
