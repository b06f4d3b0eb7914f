"""slambook joinMap (NYU frames): ``color/N.png`` + big-endian 16-bit ``depth/N.pgm`` in mm
and an optional ``pose.txt`` of one ``tx ty tz qx qy qz qw`` line per frame.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pcseg.io.layouts.base import Layout, Sequence
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.files import listing, note_read
from pcseg.io.layouts.pairing import subfolder_frames
from pcseg.io.layouts.pgm import pgm_decoder
from pcseg.io.layouts.poses import attach_index_poses, read_quaternion_poses

__all__ = ["SlambookPGM"]


class SlambookPGM(Layout):
    """slambook joinMap reader (see :attr:`description`)."""

    name = "slambook_pgm"
    description = ("slambook joinMap (NYU frames): color/N.png + depth/N.pgm (16-bit "
                   "big-endian mm, 0 missing), optional pose.txt 'tx ty tz qx qy qz qw' "
                   "per frame; intrinsics 518/519/325.5/253.5")
    options = {"encoding": ("auto", "PGM encoding: auto (by value range), mm, disparity")}

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        _, dirs = listing(path)
        if "color" not in dirs or "depth" not in dirs:
            return False
        files, _ = listing(Path(path) / "depth")
        return any(f.lower().endswith(".pgm") for f in files)

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        refs, _ = subfolder_frames(path, ("color",), "depth", (".pgm",))
        note_read(path / "pose.txt")  # its appearing counts too
        if (path / "pose.txt").is_file():
            attach_index_poses(refs, read_quaternion_poses(path / "pose.txt"), path / "pose.txt")
        decode, _ = pgm_decoder(opts["encoding"], refs, f"slambook {path.name}")
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: json_intrinsics_in(path) or default_intrinsics((518.0, 519.0, 325.5, 253.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, decode,
                        intrinsics_override=override)
