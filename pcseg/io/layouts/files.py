"""What the layout readers ask of the file system: folder listings in natural order, small
text files of numbers, the size of an image, and the check that a sequence path is a folder.

Listing never follows into a subfolder and never raises for an unreadable entry, so
detection of a layout (:mod:`pcseg.io.layouts.registry`) is safe on any folder.

Every file a reader reads while a sequence is detected and opened (lists, pose files,
intrinsics, a probed image) is noted (:func:`note_read`) into the list of the innermost
:func:`recording_reads`, which becomes :attr:`pcseg.io.layouts.base.Sequence.sources`: with
the frames' own files, every file the labels of the sequence depend on.
"""

from __future__ import annotations

import contextvars
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError
from pcseg.io.headers import image_size as header_size

__all__ = ["natural_key", "listing", "files_with_suffix", "describe_folder", "read_numbers",
           "image_size", "check_folder", "recording_reads", "note_read"]

# The list the files read are noted into (None: nobody records).
_READS: contextvars.ContextVar[list[Path] | None] = contextvars.ContextVar(
    "pcseg_layout_reads", default=None)


@contextmanager
def recording_reads() -> Iterator[list[Path]]:
    """Collect the paths of the files the layout helpers read inside the ``with`` block.

    Yields
    ------
    reads : list of Path
        In the order read, repeats included. Nested blocks share the outermost list, so a
        layout opened inside :func:`pcseg.io.open_sequence` also lists what detection read.
    """
    current = _READS.get()
    if current is not None:
        yield current
        return
    reads: list[Path] = []
    token = _READS.set(reads)
    try:
        yield reads
    finally:
        _READS.reset(token)


def note_read(path: str | Path) -> None:
    """Note that ``path`` is read (a no-op outside :func:`recording_reads`)."""
    reads = _READS.get()
    if reads is not None:
        reads.append(Path(path))


def natural_key(text: object) -> list[int | str]:
    """Sort key ordering ``frame2`` before ``frame10``.

    Parameters
    ----------
    text : str or Path

    Returns
    -------
    key : list of int or str
        Digit runs as numbers, the rest lower-cased.
    """
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", str(text))]


def listing(path: str | Path) -> tuple[set[str], set[str]]:
    """The names in folder ``path``.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    files, dirs : set of str
        Empty sets if ``path`` is not a readable folder.
    """
    files, dirs = set(), set()
    try:
        with os.scandir(path) as it:
            for entry in it:
                try:
                    (dirs if entry.is_dir() else files).add(entry.name)
                except OSError:
                    continue
    except OSError:
        pass
    return files, dirs


def files_with_suffix(folder: str | Path, suffixes: tuple[str, ...]) -> list[Path]:
    """Files in ``folder`` whose (lower-cased) suffix is one of ``suffixes``.

    Returns
    -------
    paths : list of Path
        In natural order of their names.
    """
    files, _ = listing(folder)
    return sorted((Path(folder) / f for f in files if Path(f).suffix.lower() in suffixes),
                  key=lambda p: natural_key(p.name))


def describe_folder(path: str | Path, limit: int = 8) -> str:
    """The first ``limit`` entries of a folder (subfolders with a ``/``), for messages."""
    files, dirs = listing(path)
    names = sorted([d + "/" for d in dirs] + sorted(files), key=natural_key)
    if not names:
        return "nothing (the folder is empty)"
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} entries)" if len(names) > limit else "")


def read_numbers(path: str | Path, what: str) -> list[float]:
    """All whitespace- or comma-separated numbers of a small text file.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file holds, for messages (``"pose"``, ``"intrinsics"``).

    Returns
    -------
    values : list of float
    """
    note_read(path)
    if not Path(path).is_file():  # reading a FIFO would block forever
        raise InputError(f"{what} file {str(path)!r} is not a regular file")
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{what} file {str(path)!r} could not be read ({exc})") from None
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"{what} file {str(path)!r} holds text that is not a number; "
                         "expected whitespace-separated numbers") from None


def image_size(path: str | Path) -> tuple[int, int] | None:
    """(width, height) of an image file, or None if it cannot be read.

    Read from the file's header (:func:`pcseg.io.headers.image_size`) when its format is
    known there, so a huge image is not decoded to learn its size; decoded otherwise.
    """
    note_read(path)
    if not Path(path).is_file():
        return None
    try:
        size = header_size(path)
    except OSError:
        return None
    if size is not None:
        return size if min(size) > 0 else None
    data = np.fromfile(str(path), dtype=np.uint8) if Path(path).is_file() else np.zeros(0)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except cv2.error:  # e.g. a header claiming more than CV_IO_MAX_IMAGE_PIXELS pixels
        img = None
    return None if img is None else (img.shape[1], img.shape[0])


def check_folder(path: str | Path | None) -> Path:
    """``path`` as a Path, after checking that it is an existing folder."""
    if path is None:
        raise InputError("sequence path is None; expected a folder")
    path = Path(path)
    if not path.exists():
        raise InputError(f"sequence folder {str(path)!r} does not exist")
    if not path.is_dir():
        raise InputError(f"sequence path {str(path)!r} is a file; expected a folder holding a "
                         "sequence (see list_formats())")
    return path
