"""Atomic file output: write to a temporary name in the same folder, then rename.

A killed or failing run therefore never leaves a half-written file under the final name.
Every writer of pcseg (model files, batch logs, synthetic frames, reports, a frame's
files) goes through :func:`atomic_path`; like :mod:`pcseg.errors` this module is a
foundation that depends on no other part of pcseg.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "write_bytes", "write_text", "write_json", "finite_json", "fsync_dir"]


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : str or Path
        The final file name.
    suffix : str, optional
        Suffix of the temporary file (defaults to the final suffix, so that writers that
        pick a format by extension, such as OpenCV or Open3D, still work).

    Yields
    ------
    Path
        Where to write. On an exception the temporary file is removed and nothing
        appears under ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix,
                                    dir=path.parent)
    os.close(fd)
    # mkstemp creates the file 0600; outputs get the usual permissions (0666 less umask).
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_name, 0o666 & ~umask)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or Path
    data : bytes
    """
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, encoded as UTF-8.

    Parameters
    ----------
    path : str or Path
    text : str
        May hold the undecodable bytes of a path (``\udcff``, from a non-UTF-8 file
        name): they are written as ``\udcff`` escapes, so the file stays valid UTF-8.
    """
    write_bytes(path, text.encode("utf-8", "backslashreplace"))


def finite_json(value: object) -> object:
    """``value`` with every NaN or infinite float replaced by None (JSON's null).

    JSON has no NaN or Infinity; Python's ``json`` writes them as bare words that other
    readers refuse. A measurement that is not a number is written as null instead.

    Parameters
    ----------
    value : object
        Dicts, lists, tuples, numbers, strings (numpy scalars: use ``.item()`` first).

    Returns
    -------
    object
        A copy of the containers; other values as they are.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def write_json(path: str | Path, data: object, indent: int | None = 1) -> None:
    """Write ``data`` as JSON atomically, never with NaN or Infinity (:func:`finite_json`).

    Parameters
    ----------
    path : str or Path
    data : object
        JSON-ready data.
    indent : int or None
    """
    write_text(path, json.dumps(finite_json(data), indent=indent, allow_nan=False) + "\n")


def fsync_dir(path: str | Path) -> None:
    """fsync a folder, so that a rename or a new file in it survives a crash."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
