"""The registry of layouts: :data:`FORMATS` (name -> reader class, in auto-detection
order), :func:`list_formats`, :func:`detect_format` and :func:`open_sequence`.

Adding a layout is one module with a :class:`pcseg.io.layouts.base.Layout` subclass and one
entry in :data:`_LAYOUTS`, placed by how specific its ``detect`` is (most specific first).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from pcseg.errors import InputError, check_choice
from pcseg.io.layouts.base import Layout, Sequence
from pcseg.io.layouts.files import check_folder, describe_folder, recording_reads
from pcseg.io.layouts.folders import Folders
from pcseg.io.layouts.icl_nuim import ICLNUIM
from pcseg.io.layouts.nyu_raw import NYURaw
from pcseg.io.layouts.nyu_sync import NYUSync
from pcseg.io.layouts.redwood import Redwood
from pcseg.io.layouts.sevenscenes import SevenScenes
from pcseg.io.layouts.slambook import SlambookPGM
from pcseg.io.layouts.sunrgbd import SUNRGBD
from pcseg.io.layouts.tum import TUM

__all__ = ["FORMATS", "list_formats", "detect_format", "open_sequence"]

log = logging.getLogger(__name__)

# Auto-detection order, most specific first: an ICL-NUIM folder also passes Redwood's
# test, so ICL-NUIM comes before it; Folders never detects and comes last.
_LAYOUTS: tuple[type[Layout], ...] = (TUM, SevenScenes, NYUSync, NYURaw, SUNRGBD, SlambookPGM,
                                      ICLNUIM, Redwood, Folders)

#: Registry: format name -> reader class, in auto-detection order (most specific first).
FORMATS: dict[str, type[Layout]] = {cls.name: cls for cls in _LAYOUTS}


def list_formats() -> list[tuple[str, str]]:
    """The supported layouts.

    Returns
    -------
    formats : list of (str, str)
        (name, description of what the layout expects), in auto-detection order.
    """
    return [(name, cls.description) for name, cls in FORMATS.items()]


def detect_format(path: str | Path) -> str:
    """Name of the first layout in :data:`FORMATS` whose ``detect`` accepts ``path``.

    Parameters
    ----------
    path : str or Path
        A sequence folder.

    Returns
    -------
    name : str
        A key of :data:`FORMATS`.

    Raises
    ------
    InputError
        If none does; the message lists every layout and what it expects.
    """
    path = check_folder(path)
    matches = [name for name, cls in FORMATS.items() if cls.detect(path)]
    if not matches:
        expected = "; ".join(f"{name}: {cls.description}" for name, cls in FORMATS.items())
        raise InputError(f"folder {str(path)!r} matches no known RGB-D layout; it holds "
                         f"{describe_folder(path)}. Expected one of: {expected}. "
                         "Pass format=... (e.g. 'folders' with globs) to choose one")
    if len(matches) > 1:
        log.info("%s looks like %s; using %s (pass format= to choose)", path,
                 " and ".join(matches), matches[0])
    return matches[0]


def open_sequence(path: str | Path, format: str = "auto", depth_max_m: float = 10.0,
                  intrinsics: object = None, **options: Any) -> Sequence:
    """Open an RGB-D sequence folder.

    Parameters
    ----------
    path : str or Path
        The sequence folder.
    format : str
        A key of :data:`FORMATS`, or ``"auto"`` to detect it.
    depth_max_m : float
        Depths beyond this many metres are treated as missing.
    intrinsics : Intrinsics or str or Path or (4,) float, optional
        Overrides the layout's intrinsics: an Intrinsics, an Open3D PinholeCameraIntrinsic
        JSON, a text file holding a 3x3 matrix, or (fx, fy, cx, cy) in pixels.
    **options
        Layout options (``FORMATS[name].options``), e.g. ``max_dt_s=0.02`` and
        ``camera="fr1"`` for ``tum``, ``color_glob``, ``depth_glob``, ``depth_scale`` for
        ``folders``. An unknown option raises :class:`InputError` listing the valid ones.

    Returns
    -------
    Sequence
        Frames are read lazily while iterating.
    """
    check_choice("format", format, ["auto", *FORMATS])
    path = check_folder(path)
    with recording_reads():  # what detection reads is a source of the sequence too
        if format == "auto":
            format = detect_format(path)
            log.info("%s: detected format %s", path, format)
        seq = FORMATS[format].open(path, depth_max_m=depth_max_m, intrinsics=intrinsics,
                                   **options)
    log.info("opened %s (%s): %d frames", seq.name, seq.format, len(seq))
    return seq
