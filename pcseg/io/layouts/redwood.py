"""Open3D / Redwood: ``color/`` or ``image/`` (or ``rgb/``) + ``depth/`` PNGs in mm, an
optional ``*trajectory*.log`` (Redwood log format) and PinholeCameraIntrinsic JSON.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError
from pcseg.io.layouts.base import Layout, Sequence, scale_decoder, scale_option
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.files import listing, natural_key, note_read
from pcseg.io.layouts.pairing import subfolder_frames
from pcseg.io.layouts.poses import check_pose

__all__ = ["read_redwood_log", "Redwood"]

log = logging.getLogger(__name__)


def read_redwood_log(path: str | Path) -> dict[int, np.ndarray | None]:
    """Read a Redwood / Open3D ``.log`` trajectory.

    Each entry is a line of three integers (the first is the frame id) followed by four
    lines of a 4x4 camera-to-world matrix.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    poses : dict of int -> (4, 4) float64 or None
        Frame id -> pose.
    """
    note_read(path)
    if not Path(path).is_file():  # reading a FIFO would block forever
        raise InputError(f"trajectory file {str(path)!r} is not a regular file")
    try:
        lines = [(no, ln.split()) for no, ln in
                 enumerate(Path(path).read_text().splitlines(), 1) if ln.strip()]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"trajectory file {str(path)!r} could not be read ({exc})") from None
    if len(lines) % 5:
        raise InputError(f"trajectory file {str(path)!r} has {len(lines)} non-empty lines; "
                         "expected 5 per frame (a line of 3 ints, then 4 rows of a 4x4 matrix)")
    poses = {}
    for k in range(0, len(lines), 5):
        no, meta = lines[k]
        try:
            ids = [int(v) for v in meta]
            rows = [[float(v) for v in lines[k + i][1]] for i in range(1, 5)]
        except ValueError:
            ids, rows = [], []
        if len(ids) != 3 or any(len(r) != 4 for r in rows) or len(rows) != 4:
            raise InputError(f"trajectory file {str(path)!r} entry at line {no} is malformed; "
                             "expected a line of 3 integers, then 4 lines of 4 numbers")
        poses[ids[0]] = check_pose(rows, f"{path} frame {ids[0]}")
    return poses


class Redwood(Layout):
    """Open3D / Redwood reader (see :attr:`description`)."""

    name = "redwood"
    description = ("Open3D / Redwood: color/ or image/ (or rgb/) + depth/ PNGs with matching "
                   "names, depth uint16 mm; optional *trajectory*.log (Redwood log: per frame a "
                   "line of 3 ints then a 4x4 camera-to-world matrix) and PinholeCameraIntrinsic "
                   "JSON; default intrinsics 525/525/319.5/239.5")
    options = {
        "depth_scale": (1000.0, "depth units per metre"),
        "trajectory": (None, "path of a .log trajectory (default: *trajectory*.log in the folder)"),
    }
    _color_dirs = ("color", "image", "rgb")

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        path = Path(path)
        _, dirs = listing(path)
        cdir = next((d for d in cls._color_dirs if d in dirs), None)
        if cdir is None or "depth" not in dirs:
            return False
        files, _ = listing(path / "depth")
        return any(f.lower().endswith(".png") for f in files)

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        refs, _ = subfolder_frames(path, cls._color_dirs, "depth", (".png",))
        traj = opts["trajectory"]
        if traj is None:
            files, _ = listing(path)
            logs = sorted((f for f in files if f.lower().endswith(".log") and "traj" in f.lower()),
                          key=natural_key)
            if len(logs) > 1:
                log.info("redwood %s: several trajectories %s; using %s", path.name, logs, logs[0])
            traj = path / logs[0] if logs else None
        if traj is not None:
            traj = Path(traj)
            if not traj.is_file():
                raise InputError(f"trajectory file {str(traj)!r} does not exist")
            poses = read_redwood_log(traj)
            by_int = all(r.name.isdigit() for r in refs)
            missing = 0
            for k, ref in enumerate(refs):
                ref.pose = poses.get(int(ref.name) if by_int else k)
                missing += ref.pose is None
            if missing:
                log.warning("trajectory %s: %d of %d frames have no pose", traj, missing,
                            len(refs))
        seq_intr, override = cls._intrinsics_for(
            intrinsics, refs,
            lambda: json_intrinsics_in(path) or default_intrinsics((525.0, 525.0, 319.5, 239.5)))
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, scale_decoder(scale),
                        intrinsics_override=override)
