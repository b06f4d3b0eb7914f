"""TUM RGB-D: ``rgb.txt`` and ``depth.txt`` associated by timestamp, optional
``groundtruth.txt`` poses, or a folder of ``N.png`` + ``N_depth.png`` pairs; depth / 5000.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io.intrinsics import Intrinsics
from pcseg.io.layouts.base import (
    FrameRef,
    Layout,
    Sequence,
    max_dt_option,
    scale_decoder,
    scale_option,
)
from pcseg.io.layouts.camera import default_intrinsics, json_intrinsics_in
from pcseg.io.layouts.files import describe_folder, listing, note_read
from pcseg.io.layouts.pairing import associate_timestamps, sorted_refs
from pcseg.io.layouts.poses import check_pose, quaternion_pose

__all__ = ["TUM_CAMERAS", "TUM"]

log = logging.getLogger(__name__)

#: TUM RGB-D calibrated intrinsics (fx, fy, cx, cy) of the three Kinects, and the ROS
#: default.
TUM_CAMERAS = {
    "default": (525.0, 525.0, 319.5, 239.5),
    "fr1": (517.3, 516.5, 318.6, 255.3),
    "fr2": (520.9, 521.0, 325.1, 249.7),
    "fr3": (535.4, 539.2, 320.1, 247.6),
}


class TUM(Layout):
    """TUM RGB-D reader (see :attr:`description`)."""

    name = "tum"
    description = ("TUM RGB-D: rgb.txt and depth.txt ('timestamp path' lines; rgb/ and depth/ "
                   "PNGs), optional groundtruth.txt; or a folder of N.png + N_depth.png pairs. "
                   "Depth uint16 / 5000")
    options = {
        "max_dt_s": (0.02, "largest rgb/depth timestamp difference in seconds"),
        "camera": ("auto", "intrinsics table: auto (from 'freiburgN' in the path), default, "
                   "fr1, fr2, fr3"),
        "depth_scale": (5000.0, "depth units per metre"),
    }

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        files, _ = listing(path)
        if "rgb.txt" in files and "depth.txt" in files:
            return True
        return any(f.endswith("_depth.png") and f[:-10] + ".png" in files for f in files)

    @staticmethod
    def _read_list(path):
        """[(timestamp, relative path)] of a TUM rgb.txt / depth.txt / groundtruth.txt."""
        out = []
        note_read(path)
        if not Path(path).is_file():  # reading a FIFO would block forever
            raise InputError(f"TUM list {str(path)!r} is not a regular file")
        try:
            lines = Path(path).read_text().splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"TUM list {str(path)!r} could not be read ({exc})") from None
        for no, line in enumerate(lines, 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.replace(",", " ").split()
            try:
                t = float(parts[0])
            except ValueError:
                t = None
            if t is None or len(parts) < 2:
                raise InputError(f"TUM list {str(path)!r} line {no} is {line[:60]!r}; expected "
                                 "'timestamp filename'")
            out.append((t, parts[1:]))
        return out

    @staticmethod
    def _time_order(refs: list[FrameRef]) -> list[FrameRef]:
        """N.png pairs in order of N as a number when every N is one (TUM names frames by
        timestamp: ``1305031102.2`` comes after ``1305031102.175304``), else by name."""
        try:
            keys = [float(r.name) for r in refs]
        except ValueError:
            keys = []
        if keys and all(np.isfinite(keys)):
            return [r for _, r in sorted(zip(keys, refs), key=lambda kr: kr[0])]
        return sorted_refs(refs)

    @classmethod
    def _camera(cls, path: Path, camera: str) -> Intrinsics:
        check_choice("TUM camera", camera, ["auto", *TUM_CAMERAS])
        if camera == "auto":
            m = re.search(r"freiburg([123])", str(path.resolve()), re.I)
            camera = f"fr{m.group(1)}" if m else "default"
            log.info("TUM camera %s (from the path %s)", camera, path)
        return default_intrinsics(TUM_CAMERAS[camera])

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        max_dt = max_dt_option(opts["max_dt_s"])
        files, _ = listing(path)
        if "rgb.txt" in files and "depth.txt" in files:
            refs = cls._associated(path, max_dt)
        else:
            refs = [FrameRef(f[:-10], path / (f[:-10] + ".png"), path / f) for f in files
                    if f.endswith("_depth.png") and f[:-10] + ".png" in files]
            if not refs:
                raise InputError(f"TUM folder {str(path)!r} has neither rgb.txt + depth.txt nor "
                                 f"N.png + N_depth.png pairs; it holds {describe_folder(path)}")
            refs = cls._time_order(refs)

        def fallback():
            return json_intrinsics_in(path) or cls._camera(path, opts["camera"])

        seq_intr, override = cls._intrinsics_for(intrinsics, refs, fallback)
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m,
                        scale_decoder(scale), intrinsics_override=override)

    @classmethod
    def _associated(cls, path, max_dt):
        rgb = cls._read_list(path / "rgb.txt")
        depth = cls._read_list(path / "depth.txt")
        if not rgb or not depth:
            raise InputError(f"TUM folder {str(path)!r}: rgb.txt has {len(rgb)} entries and "
                             f"depth.txt {len(depth)}; expected at least one each")
        pairs = associate_timestamps([t for t, _ in rgb], [t for t, _ in depth], max_dt)
        if not pairs:
            raise InputError(
                f"TUM folder {str(path)!r}: no rgb.txt timestamp (span {rgb[0][0]:.3f}-"
                f"{rgb[-1][0]:.3f} s) is within max_dt_s={max_dt} s of a depth.txt timestamp "
                f"(span {depth[0][0]:.3f}-{depth[-1][0]:.3f} s); expected the two lists to "
                "come from the same recording (or raise max_dt_s)")
        if len(pairs) < len(rgb):
            log.info("TUM %s: %d of %d rgb frames have a depth frame within %.3f s",
                     path.name, len(pairs), len(rgb), max_dt)
        gt = {}
        note_read(path / "groundtruth.txt")  # its appearing counts too
        if (path / "groundtruth.txt").is_file():
            gt = cls._groundtruth(path / "groundtruth.txt", [rgb[i][0] for i, _ in pairs], max_dt)
        refs = []
        for k, (i, j) in enumerate(pairs):
            t, (rel, *_) = rgb[i]
            refs.append(FrameRef(Path(rel).stem, path / rel, path / depth[j][1][0],
                                 timestamp=t, pose=gt.get(k),
                                 meta={"depth_timestamp": depth[j][0]}))
        return refs

    @classmethod
    def _groundtruth(cls, path, times, max_dt):
        rows = cls._read_list(path)
        if not rows:
            return {}
        gt_t = np.array([t for t, _ in rows])
        order = np.argsort(gt_t)
        gt_t = gt_t[order]
        out = {}
        for k, t in enumerate(times):
            j = int(np.searchsorted(gt_t, t))
            best = min((c for c in (j - 1, j) if 0 <= c < len(gt_t)),
                       key=lambda c: abs(gt_t[c] - t))
            if abs(gt_t[best] - t) < max_dt:
                _, vals = rows[order[best]]
                try:
                    nums = [float(v) for v in vals]
                except ValueError:
                    nums = []
                if len(nums) != 7:
                    raise InputError(f"groundtruth file {str(path)!r} row at t={gt_t[best]} has "
                                     f"{len(vals) + 1} fields; expected 'timestamp tx ty tz qx "
                                     "qy qz qw'")
                out[k] = check_pose(quaternion_pose(*nums), f"{path} t={gt_t[best]}")
        log.info("TUM %s: ground-truth poses for %d of %d frames", path.parent.name, len(out),
                 len(times))
        return out
