"""What tells a changed item: the hash of its kind, options and input files.

An item's hash covers its kind, its options and its input files: with ``"content"`` (the
default) the SHA-256 of every input file's bytes (for a sequence, every regular file under
its folder, by path relative to the folder; symbolic links followed), so an item is kept
exactly when nothing it reads has changed, wherever the data has been moved; with
``"stat"`` each file's name, size and modification time (fast on large data, but a copy or
``touch`` counts as a change). The pcseg version is not part of the hash.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import hashlib
import json
import os
import stat
from pathlib import Path

from pcseg.batch.manifest import PATH_KEYS, BatchItem
from pcseg.errors import check_choice

__all__ = ["HASH_MODES", "item_hash", "hash_items"]

HASH_MODES = ("content", "stat")


def _file_digest(path: str, mode: str) -> str:
    """Digest text of one file: its content's SHA-256 or its name, size and mtime."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:
        return f"missing:{type(exc).__name__}"
    if not stat.S_ISREG(st.st_mode):
        return "not-a-regular-file"
    if mode == "stat":
        return f"{Path(path).name}:{st.st_size}:{st.st_mtime_ns}"
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(functools.partial(fh.read, 2 ** 20), b""):
                h.update(chunk)
    except OSError as exc:
        return f"unreadable:{type(exc).__name__}"
    return h.hexdigest()


def _walk_files(root: str) -> list[tuple[str, str]]:
    """Regular files under ``root`` (relative path, absolute path), sorted; links followed."""
    out, seen = [], set()

    def visit(folder, rel):
        try:
            st = os.stat(folder)
            if (st.st_dev, st.st_ino) in seen:
                return
            seen.add((st.st_dev, st.st_ino))
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError:
            return
        for entry in entries:
            try:
                is_dir = entry.is_dir()
            except OSError:
                continue
            sub = f"{rel}/{entry.name}" if rel else entry.name
            if is_dir:
                visit(entry.path, sub)
            else:
                out.append((sub, entry.path))

    visit(root, "")
    return out


def item_hash(item: BatchItem, mode: str = "content") -> str:
    """Hash of an item's kind, options and input files.

    Parameters
    ----------
    item : BatchItem
    mode : str
        ``"content"``: SHA-256 of every input file's bytes (a sequence: every regular file
        under its folder, by relative path). ``"stat"``: each file's name, size and mtime.

    Returns
    -------
    hex : str
        64 hex digits. Missing or unreadable inputs hash to a marker, so the hash changes
        once they appear.
    """
    check_choice("hash mode", mode, HASH_MODES)
    h = hashlib.sha256()
    plain = {k: v for k, v in item.options.items() if k not in PATH_KEYS}
    h.update(json.dumps({"kind": item.kind, "options": plain, "paths": sorted(item.inputs)},
                        sort_keys=True).encode())
    for key in sorted(item.inputs):
        path = item.inputs[key]
        h.update(f"\0{key}\0".encode())
        if key == "input" and os.path.isdir(path):
            for rel, full in _walk_files(path):
                h.update(f"{rel}\0{_file_digest(full, mode)}\0".encode("utf-8", "surrogateescape"))
        else:
            h.update(_file_digest(path, mode).encode())
    return h.hexdigest()


def hash_items(items: list[BatchItem], mode: str) -> dict[str, str]:
    """:func:`item_hash` of every item (in threads: reading files), by item id."""
    with cf.ThreadPoolExecutor(max_workers=min(8, len(items))) as ex:
        return dict(zip((i.id for i in items), ex.map(lambda i: item_hash(i, mode), items)))
