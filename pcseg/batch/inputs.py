"""What a batch item reads: every input file, listed before anything is hashed or run.

:func:`list_inputs` lists an item's files the way its job will read them: a frame item's
``color``, ``depth``, ``intrinsics``, ``model`` and ``prev_labels``; a sequence item's
folder is opened with its layout (detected, or the item's ``format``) and gives every file
the layout reads (:meth:`pcseg.io.layouts.base.Sequence.files`: the frames' colour, depth,
pose and intrinsics files wherever they are, e.g. TUM list entries such as ``../other/x.jpg``
or absolute ``color_glob`` / ``depth_glob`` matches, and the lists, trajectories and
intrinsics files the layout read), plus its ``intrinsics`` and ``model``. Nothing is read
but directory listings and the layout's small text files.

Refused with one line (:class:`pcseg.errors.InputError`), before any hashing: an input that
is a whole-system folder (``/``, ``/usr``, ... or a link to one, :data:`SYSTEM_ROOTS`) or
lies under ``/proc``, ``/sys`` or ``/dev`` (:data:`SYSTEM_TREES`); a file that is a FIFO, a
device or a socket; more than :data:`MAX_ITEM_FILES` files or :data:`MAX_ITEM_BYTES` bytes
for one item. Files under the batch's own output folder are left out of the listing (so
``--out`` inside an input folder does not make the item change on every run).
"""

from __future__ import annotations

import logging
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from pcseg.batch.manifest import BatchItem
from pcseg.errors import InputError

__all__ = ["ItemInputs", "list_inputs", "check_input_path", "SYSTEM_ROOTS", "SYSTEM_TREES",
           "MAX_ITEM_FILES", "MAX_ITEM_BYTES"]

log = logging.getLogger(__name__)

#: Folders that hold a whole system, never one sequence: refused as an item's input.
SYSTEM_ROOTS = ("/", "/bin", "/boot", "/dev", "/etc", "/home", "/lib", "/lib32", "/lib64",
                "/libx32", "/opt", "/proc", "/root", "/run", "/sbin", "/snap", "/srv", "/sys",
                "/usr", "/var")
#: Kernel file systems: nothing under them is an image (and reading may block or never end).
SYSTEM_TREES = ("/proc", "/sys", "/dev")
#: Most files one item may list.
MAX_ITEM_FILES = 100_000
#: Most bytes one item's files may hold (64 GiB: hashing that takes minutes).
MAX_ITEM_BYTES = 64 * 2 ** 30

_KINDS = {stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
          stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket"}


@dataclass(frozen=True)
class ItemInputs:
    """The files one item reads.

    Attributes
    ----------
    files : tuple of (str, str)
        (name, absolute path) in a fixed order. The name is what the hash records: the path
        relative to the sequence folder for a sequence's files (``../other/x.jpg`` for a
        file outside it), ``@`` and the manifest key for the other inputs (``@color``).
    format : str or None
        The layout of a sequence item.
    frames : int
        Frames the item labels (listed frames after ``start``, at most ``max_frames``).
    n_bytes : int
        Bytes in all (regular files that exist).
    """

    files: tuple[tuple[str, str], ...]
    format: str | None
    frames: int
    n_bytes: int


def _under(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip("/") + "/")


def check_input_path(path: str | Path, what: str, folder: bool = False) -> os.stat_result | None:
    """Refuse a system folder, a path under a kernel file system, or a special file.

    Parameters
    ----------
    path : str or Path
    what : str
        The input, for messages (``"input"``, ``"color"``...).
    folder : bool
        The path is a sequence folder (whole-system folders are refused).

    Returns
    -------
    st : os.stat_result or None
        None when the path does not exist (the job reports it).
    """
    real = os.path.realpath(path)
    shown = repr(str(path)) + (f" (a link to {real!r})" if real != os.path.abspath(path) else "")
    tree = next((t for t in SYSTEM_TREES if _under(real, t)), None)
    if tree is not None:
        raise InputError(f"{what} {shown} is under {tree}, a kernel file system; expected "
                         "image files and sequence folders")
    if folder and real in SYSTEM_ROOTS:
        raise InputError(f"{what} {shown} is a whole-system folder; expected a sequence folder")
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    kind = _KINDS.get(stat.S_IFMT(st.st_mode))
    if kind is not None:
        raise InputError(f"{what} {shown} is {kind}; expected a regular file")
    return st


def _sequence_files(item: BatchItem) -> tuple[list[tuple[str, str]], str, int]:
    from pcseg.io import open_sequence
    from pcseg.pipeline.options import resolve

    o = resolve("sequence", item.options)
    layout_opts = {k: v for k, v in (("depth_scale", o.depth_scale),
                                     ("color_glob", o.color_glob),
                                     ("depth_glob", o.depth_glob)) if v is not None}
    seq = open_sequence(o.input, o.format, depth_max_m=o.depth_max, intrinsics=o.intrinsics,
                        **layout_opts)
    root = os.path.abspath(o.input)
    files = []
    for p in seq.files():
        full = os.path.abspath(p)
        files.append((os.path.relpath(full, root), full))
    n = len(range(len(seq))[o.start:])
    frames = n if o.max_frames is None else min(n, o.max_frames)
    return files, seq.format, frames


def list_inputs(item: BatchItem, exclude: str | Path | None = None,
                max_files: int = MAX_ITEM_FILES, max_bytes: int = MAX_ITEM_BYTES) -> ItemInputs:
    """Every file item ``item`` reads, checked.

    Parameters
    ----------
    item : BatchItem
    exclude : str or Path, optional
        A folder whose files are left out (the batch's output folder).
    max_files, max_bytes : int
        Bounds on the item's files.

    Returns
    -------
    ItemInputs

    Raises
    ------
    InputError
        For a refused path (see the module documentation), a sequence folder that is not
        a folder of a known layout, or too many files.
    """
    if item.kind == "sequence":
        check_input_path(item.options["input"], "input", folder=True)
        if not os.path.isdir(item.options["input"]):
            raise InputError(f"input {item.options['input']!r} is not a folder; expected a "
                             "sequence folder")
    for key, path in item.inputs.items():
        if key != "input":
            check_input_path(path, key)
    files, fmt, frames = [], None, 1
    if item.kind == "sequence":
        files, fmt, frames = _sequence_files(item)
    files += [(f"@{key}", os.path.abspath(path)) for key, path in item.inputs.items()
              if key != "input"]
    skip = os.path.realpath(exclude) if exclude is not None else None
    kept, n_bytes, left_out = [], 0, 0
    for name, path in files:
        if skip is not None and _under(os.path.realpath(path), skip):
            left_out += 1
            continue
        st = check_input_path(path, f"{item.kind} file")
        if st is not None and stat.S_ISREG(st.st_mode):
            n_bytes += st.st_size
        kept.append((name, path))
        if len(kept) > max_files:
            raise InputError(f"item {item.id!r} reads more than {max_files} files; expected at "
                             "most that many per item (split the sequence into several items)")
    if left_out:
        log.warning("%s: %d input files under the batch's output folder are left out",
                    item.id, left_out)
    if n_bytes > max_bytes:
        raise InputError(f"item {item.id!r} reads {n_bytes / 2 ** 30:.1f} GiB in "
                         f"{len(kept)} files; expected at most {max_bytes / 2 ** 30:g} GiB per "
                         "item (split it into several items)")
    return ItemInputs(tuple(kept), fmt, frames, n_bytes)
