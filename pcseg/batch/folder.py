"""The batch output folder: its layout, the lock of a run, the run token, folder moves.

``results.jsonl`` (:mod:`pcseg.batch.results`), ``items/<id>/`` (a done item's outputs,
with ``item.json`` and ``log.txt``), ``failed/<id>/log.txt``, ``report.md`` and
``.batch/`` (the ``lock`` held while a run uses the folder, and ``run``, the token of the
run allowed to put item folders in place). Item folders are written under temporary names
(``.tmp-...``) and renamed into place when complete; :func:`clean_stale` removes those a
killed run left behind. When an item's latest attempt fails, its earlier outputs leave
``items/`` (:func:`retire_item`), so every folder there is a done item's.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path
from typing import Any

from pcseg.atomic import fsync_dir, write_text
from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["RESULTS", "REPORT", "ITEMS", "FAILED", "STATE", "ITEM_JSON", "ITEM_LOG",
           "FolderLock", "clean_stale", "read_item_json", "write_run_token", "read_run_token",
           "replace_dir", "fsync_dir", "retire_item"]

RESULTS = "results.jsonl"
REPORT = "report.md"
ITEMS = "items"
FAILED = "failed"
STATE = ".batch"
ITEM_JSON = "item.json"
ITEM_LOG = "log.txt"
#: Written as the run token when a run is over: no worker may put a folder in place.
STOPPED = "stopped"


class FolderLock:
    """An exclusive lock on an output folder (``flock`` on ``.batch/lock``, with the pid).

    Parameters
    ----------
    folder : Path
        The ``.batch`` folder of the output folder (created).

    Raises
    ------
    InputError
        When another run holds the lock.
    """

    def __init__(self, folder: Path):
        import fcntl
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / "lock"
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self.fd, 64, 0).decode(errors="replace").strip()
            os.close(self.fd)
            raise InputError(f"output folder {str(folder.parent)!r} is in use by another "
                             f"pcseg batch (pid {holder or '?'}); wait for it or pick another "
                             "--out") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        os.close(self.fd)


def clean_stale(out: Path) -> None:
    """Remove the temporary folders of killed runs (the lock says none is running)."""
    for sub in (ITEMS, FAILED):
        folder = out / sub
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if p.name.startswith((".tmp-", ".old-")):
                log.info("removing %s left by an interrupted run", p)
                shutil.rmtree(p, ignore_errors=True)


def read_item_json(folder: Path) -> dict[str, Any] | None:
    """The record in an item folder's item.json, if it is a done item's."""
    try:
        rec = json.loads((folder / ITEM_JSON).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return rec if isinstance(rec, dict) and rec.get("status") == "done" else None


def write_run_token(out: Path, token: str) -> None:
    """Make ``token`` the run allowed to put item folders in place (:data:`STOPPED`: none)."""
    write_text(out / STATE / "run", token + "\n")


def read_run_token(out: str | Path) -> str | None:
    """The token of the run allowed to put item folders in place."""
    try:
        return (Path(out) / STATE / "run").read_text().strip()
    except OSError:
        return None


def replace_dir(src: Path, dst: Path, tag: str) -> None:
    """Rename folder ``src`` onto ``dst``, moving an existing ``dst`` away first."""
    old = None
    if dst.exists():
        old = dst.with_name(f".old-{dst.name}-{tag}")
        os.rename(dst, old)
    os.rename(src, dst)
    fsync_dir(dst.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def retire_item(out: Path, item_id: str, tag: str) -> bool:
    """Remove ``items/<item_id>/`` (renamed aside first, so it goes as a whole).

    Called when the item's latest attempt failed: no folder under ``items/`` may say
    ``done`` for an item that is not. Returns True if there was one.
    """
    folder = out / ITEMS / item_id
    if not folder.exists():
        return False
    old = folder.with_name(f".old-{item_id}-{tag}")
    os.rename(folder, old)
    fsync_dir(folder.parent)
    log.info("%s: removed items/%s, the outputs of an earlier attempt", item_id, item_id)
    shutil.rmtree(old, ignore_errors=True)
    return True
