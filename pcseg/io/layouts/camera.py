"""Where a layout's intrinsics come from: the caller's ``intrinsics=`` argument, a 3x3
camera-matrix text file, an Open3D JSON file in the folder, or the layout's default camera.

Files that hold only a camera matrix give no image size; it is read from the sequence's
first readable colour image (:func:`first_size`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence as SequenceType
from pathlib import Path

import numpy as np

from pcseg.errors import InputError
from pcseg.io.intrinsics import Intrinsics, read_intrinsics
from pcseg.io.layouts.files import image_size, listing, natural_key, note_read, read_numbers

__all__ = ["matrix_intrinsics", "first_size", "user_intrinsics", "default_intrinsics",
           "json_intrinsics_in"]

log = logging.getLogger(__name__)


def matrix_intrinsics(path: str | Path, width: int, height: int) -> Intrinsics:
    """Intrinsics from a text file holding a 3x3 camera matrix (row-major).

    Parameters
    ----------
    path : str or Path
    width, height : int
        Image size the matrix belongs to.

    Returns
    -------
    Intrinsics
    """
    vals = read_numbers(path, "intrinsics")
    if len(vals) != 9:
        raise InputError(f"intrinsics file {str(path)!r} has {len(vals)} numbers; expected a "
                         "3x3 camera matrix (9 numbers)")
    k = np.array(vals).reshape(3, 3)
    if abs(k[0, 1]) > 1e-6 * abs(k[0, 0]) or np.any(np.abs(k[2] - [0, 0, 1]) > 1e-6):
        raise InputError(f"intrinsics file {str(path)!r} is not a pinhole camera matrix "
                         f"[[fx 0 cx] [0 fy cy] [0 0 1]]: {vals}")
    return Intrinsics(int(width), int(height), float(k[0, 0]), float(k[1, 1]), float(k[0, 2]),
                      float(k[1, 2]))


def first_size(refs: SequenceType, n: int = 5) -> tuple[int, int]:
    """(width, height) of the first readable colour image among the first ``n`` frames.

    Parameters
    ----------
    refs : list of FrameRef
    n : int
        How many frames to try.

    Returns
    -------
    width, height : int
    """
    if not refs:
        raise InputError("the sequence has no frames to learn the image size from")
    for ref in refs[:n]:
        size = image_size(ref.color_path)
        if size:
            return size
    raise InputError(f"none of the first {min(n, len(refs))} colour images (first "
                     f"{str(refs[0].color_path)!r}) could be read to learn the image size")


def user_intrinsics(intrinsics: object, refs: SequenceType) -> Intrinsics | None:
    """The ``intrinsics=`` argument of :func:`pcseg.io.open_sequence` as Intrinsics.

    Parameters
    ----------
    intrinsics : Intrinsics or str or Path or (4,) float or None
        An Intrinsics, an Open3D PinholeCameraIntrinsic JSON, a text file holding a 3x3
        matrix, or (fx, fy, cx, cy) in pixels.
    refs : list of FrameRef
        The sequence's frames, for the image size when ``intrinsics`` gives none.

    Returns
    -------
    Intrinsics or None
        None stays None.
    """
    if intrinsics is None or isinstance(intrinsics, Intrinsics):
        return intrinsics
    if isinstance(intrinsics, (str, Path)):
        p = Path(intrinsics)
        note_read(p)
        if p.suffix.lower() == ".json":
            return read_intrinsics(p)
        if not p.is_file():
            raise InputError(f"intrinsics file {str(p)!r} does not exist")
        return matrix_intrinsics(p, *first_size(refs))
    try:
        vals = [float(v) for v in intrinsics]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 4:
        raise InputError(f"intrinsics {intrinsics!r} is not understood; expected an Intrinsics, "
                         "an Open3D JSON path, a 3x3 matrix text file or (fx, fy, cx, cy)")
    return Intrinsics(*first_size(refs), *vals)


def default_intrinsics(values: tuple[float, float, float, float],
                       size: tuple[int, int] = (640, 480)) -> Intrinsics:
    """A layout's default camera: ``values`` (fx, fy, cx, cy) at ``size`` (width, height)."""
    return Intrinsics(size[0], size[1], *values)


def json_intrinsics_in(folder: str | Path) -> Intrinsics | None:
    """The first readable Open3D PinholeCameraIntrinsic JSON in ``folder``, or None.

    Files named ``intrinsic*`` or ``camera*`` are tried first, then the other ``.json``
    files in natural order; files that are not such JSON are passed over.
    """
    files, _ = listing(folder)
    jsons = sorted((f for f in files if f.lower().endswith(".json")),
                   key=lambda f: (not re.search(r"intrinsic|camera", f, re.I), natural_key(f)))
    for f in jsons:
        note_read(Path(folder) / f)  # every one tried: one becoming readable changes the answer
        if not (Path(folder) / f).is_file():  # reading a FIFO would block forever
            continue
        try:
            intr = read_intrinsics(Path(folder) / f)
        except InputError:
            continue
        log.info("using intrinsics from %s", Path(folder) / f)
        return intr
    return None
