"""Microsoft 7-Scenes: one ``seq-NN`` folder of ``frame-NNNNNN.color.(jpg|png)``,
``.depth.png`` (mm, 65535 invalid) and ``.pose.txt``; colour and depth not registered.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any

from pcseg.errors import InputError
from pcseg.io.layouts.base import FrameRef, Sequence, scale_decoder, scale_option
from pcseg.io.layouts.camera import default_intrinsics, first_size, matrix_intrinsics
from pcseg.io.layouts.files import describe_folder, note_read
from pcseg.io.layouts.pairing import NumberedPairs

__all__ = ["SevenScenes"]

log = logging.getLogger(__name__)


class SevenScenes(NumberedPairs):
    """Microsoft 7-Scenes reader (see :attr:`description`)."""

    name = "sevenscenes"
    description = ("Microsoft 7-Scenes (one seq-NN folder): frame-NNNNNN.color.jpg/.png, "
                   "frame-NNNNNN.depth.png (uint16 mm, 65535 invalid), frame-NNNNNN.pose.txt "
                   "(4x4 camera-to-world); camera-intrinsics.txt 3x3 here or in the parent, "
                   "else 585/585/320/240")
    options = {"depth_scale": (1000.0, "depth units per metre")}
    _color = re.compile(r"^frame-(\d+)\.color\.(jpg|png)$", re.I)
    _depth = re.compile(r"^frame-(\d+)\.depth\.png$", re.I)

    @classmethod
    def _open(cls, path: Path, depth_max_m: float, intrinsics: object,
              opts: dict[str, Any]) -> Sequence:
        scale = scale_option(opts["depth_scale"], "depth units per metre")
        colors, depths = cls._numbered(path)
        refs = []
        for num in sorted(set(colors) | set(depths), key=int):
            # A frame with one of its files missing is listed, then skipped when read.
            color = path / colors.get(num, f"frame-{num}.color.jpg")
            depth = path / depths.get(num, f"frame-{num}.depth.png")
            pose = path / f"frame-{num}.pose.txt"
            refs.append(FrameRef(f"frame-{num}", color, depth, pose_path=pose))
        if not refs:
            raise InputError(f"7-Scenes folder {str(path)!r} has no frame-NNNNNN.color/.depth "
                             f"files; it holds {describe_folder(path)}")

        def fallback():
            for folder in (path, path.parent):
                note_read(folder / "camera-intrinsics.txt")  # its appearing counts too
                if (folder / "camera-intrinsics.txt").is_file():
                    return matrix_intrinsics(folder / "camera-intrinsics.txt",
                                             *first_size(refs))
            log.info("7-Scenes %s: no camera-intrinsics.txt; using 585/585/320/240", path.name)
            return default_intrinsics((585.0, 585.0, 320.0, 240.0))

        seq_intr, override = cls._intrinsics_for(intrinsics, refs, fallback)
        log.info("7-Scenes colour and depth come from two cameras and are not registered")
        return Sequence(path.name, cls.name, seq_intr, refs, depth_max_m, scale_decoder(scale),
                        registered=False, intrinsics_override=override)
