"""What tells a changed item: the hash of its kind, options, input files and output format.

An item's hash covers its kind, its options, the version of the outputs it makes
(:data:`OUTPUT_FORMAT`) and exactly the files it reads, as :func:`pcseg.batch.list_inputs`
lists them (wherever they are: a TUM list entry outside the folder, an absolute glob),
each under its name (relative to the sequence folder, or its manifest key): with
``"content"`` (the default) the SHA-256 of every file's bytes, so an item is kept exactly
when nothing it reads has changed, wherever the data has been moved; with ``"stat"`` each
file's name, size and modification time (fast on large data, but a copy or ``touch``
counts as a change). Files that are listed but missing hash to a marker, so the hash
changes once they appear.

Hashing stops within one read of 1 MiB when its ``stop`` event is set (an interrupted
batch), raising :class:`HashingStopped`.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import stat
import threading
from pathlib import Path

from pcseg.batch.inputs import ItemInputs, list_inputs
from pcseg.batch.manifest import PATH_KEYS, BatchItem
from pcseg.errors import check_choice

__all__ = ["HASH_MODES", "OUTPUT_FORMAT", "HashingStopped", "item_hash", "inputs_hash",
           "hash_items"]

HASH_MODES = ("content", "stat")
#: Version of what an item's folder holds: pcseg's major.minor version and the batch's
#: own item-folder version. A new one reruns every item.
OUTPUT_FORMAT = "pcseg-{version}/items-2"
_CHUNK = 2 ** 20


class HashingStopped(Exception):
    """Hashing was stopped (the batch is being interrupted)."""


def output_format() -> str:
    """:data:`OUTPUT_FORMAT` with pcseg's major.minor version."""
    from pcseg import __version__
    return OUTPUT_FORMAT.format(version=".".join(__version__.split(".")[:2]))


def _file_digest(path: str, mode: str, stop: threading.Event | None = None) -> str:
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
        # O_NONBLOCK: a file swapped for a FIFO since the listing must not block the open.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        return f"unreadable:{type(exc).__name__}"
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return "not-a-regular-file"
        while True:
            if stop is not None and stop.is_set():
                raise HashingStopped(path)
            chunk = os.read(fd, _CHUNK)
            if not chunk:
                break
            h.update(chunk)
    except OSError as exc:
        return f"unreadable:{type(exc).__name__}"
    finally:
        os.close(fd)
    return h.hexdigest()


def inputs_hash(item: BatchItem, inputs: ItemInputs | None, mode: str = "content",
                stop: threading.Event | None = None, refused: str | None = None) -> str:
    """Hash of an item's kind, options and listed input files.

    Parameters
    ----------
    item : BatchItem
    inputs : ItemInputs or None
        From :func:`pcseg.batch.list_inputs`; None with ``refused``.
    mode : str
        ``"content"`` or ``"stat"``.
    stop : threading.Event, optional
        Set: stop hashing (:class:`HashingStopped`).
    refused : str, optional
        Why the inputs could not be listed: hashed instead of the files, so that the item
        is run again (and its inputs listed again) once the answer changes.

    Returns
    -------
    hex : str
        64 hex digits.
    """
    check_choice("hash mode", mode, HASH_MODES)
    h = hashlib.sha256()
    plain = {k: v for k, v in item.options.items() if k not in PATH_KEYS}
    h.update(json.dumps({"kind": item.kind, "options": plain, "paths": sorted(item.inputs),
                         "output_format": output_format(),
                         "format": None if inputs is None else inputs.format,
                         "refused": refused}, sort_keys=True).encode())
    for name, path in () if inputs is None else inputs.files:
        h.update(f"\0{name}\0{_file_digest(path, mode, stop)}".encode("utf-8", "surrogateescape"))
    return h.hexdigest()


def item_hash(item: BatchItem, mode: str = "content") -> str:
    """Hash of an item's kind, options and input files (listed by
    :func:`pcseg.batch.list_inputs`).

    Parameters
    ----------
    item : BatchItem
    mode : str
        ``"content"``: SHA-256 of every input file's bytes. ``"stat"``: each file's name,
        size and mtime.

    Returns
    -------
    hex : str
        64 hex digits.

    Raises
    ------
    InputError
        When the inputs are refused (see :mod:`pcseg.batch.inputs`).
    """
    return inputs_hash(item, list_inputs(item), mode)


def hash_items(items: list[BatchItem], mode: str, exclude: str | Path | None = None,
               stop: threading.Event | None = None
               ) -> dict[str, tuple[str, ItemInputs | None, str | None]]:
    """List and hash every item's inputs, in threads (reading files).

    Parameters
    ----------
    items : list of BatchItem
    mode : str
    exclude : str or Path, optional
        The batch's output folder (left out of the listings).
    stop : threading.Event, optional
        Set it to stop: every thread ends within one read; :class:`HashingStopped`.
        An interrupt in the calling thread (KeyboardInterrupt, a signal's exception) sets
        it too and is raised again once the threads are told.

    Returns
    -------
    hashes : dict of str -> (str, ItemInputs or None, str or None)
        By item id: the hash, the inputs, and why the inputs were refused (None: listed).
    """
    from pcseg.errors import InputError

    stop = stop or threading.Event()

    def one(item):
        try:
            inputs = list_inputs(item, exclude)
        except InputError as exc:
            why = str(exc)
        except Exception as exc:  # the item fails with it; the batch goes on
            why = f"its inputs could not be listed ({type(exc).__name__}: {exc})"
        else:
            return inputs_hash(item, inputs, mode, stop), inputs, None
        return inputs_hash(item, None, mode, refused=why), None, why

    ex = cf.ThreadPoolExecutor(max_workers=max(1, min(8, len(items))))
    try:
        futures = [ex.submit(one, i) for i in items]
        return {i.id: f.result() for i, f in zip(items, futures)}
    except BaseException:
        stop.set()  # the threads stop at their next read instead of hashing on
        raise
    finally:
        ex.shutdown(wait=not stop.is_set(), cancel_futures=True)
