"""The engine worker's side of an item: run it in an item process, put its folder in place.

:func:`run_item` runs on an engine worker (a pool process or a Ray task). The item's job
writes into ``items/.tmp-<id>-<attempt>/``; a done item's folder is renamed to
``items/<id>/`` (only while the run that started it is still on: the run token), a failed
item's log goes to ``failed/<id>/log.txt``; either way the result is a record (see
:mod:`pcseg.batch.results`). Each worker keeps one item process
(:class:`pcseg.batch.item_process.ItemProcess`) for its items and replaces it after a
crash, a change of threads or command, or :data:`ITEMS_PER_PROCESS` items.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pcseg.atomic import write_text
from pcseg.batch.folder import FAILED, ITEM_JSON, ITEM_LOG, ITEMS, read_run_token, replace_dir
from pcseg.batch.item_process import ItemProcess, die_with_parent
from pcseg.batch.results import utc_now

__all__ = ["run_item", "worker_init", "failed_record", "refused_record", "ITEMS_PER_PROCESS"]

#: Item processes are replaced after this many items (bounds any slow memory growth).
ITEMS_PER_PROCESS = 25
#: Fields of an item's spec copied into its record.
RECORD_FIELDS = ("id", "kind", "hash", "hash_mode", "inputs", "options", "run", "attempt",
                 "engine")

_PROCESS: ItemProcess | None = None


def _item_process(threads: int | None, command: Sequence[str] | None) -> ItemProcess:
    """This worker's item process, started or replaced as needed."""
    global _PROCESS
    p = _PROCESS
    wanted = ItemProcess.command_of(command)
    if p is not None and (not p.alive() or p.threads != threads or p.command != wanted
                          or p.items >= ITEMS_PER_PROCESS):
        p.close()
        p = None
    if p is None:
        p = ItemProcess(threads, command)
    _PROCESS = p
    return p


def _drop_item_process() -> None:
    global _PROCESS
    if _PROCESS is not None:
        _PROCESS.close()
        _PROCESS = None


def _log_error(path: Path, limit: int = 500) -> str | None:
    """The error line of an item's log: its last 'error:' line, else its last line."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 65536))
            lines = [ln.strip() for ln in fh.read().decode("utf-8", "replace").splitlines()
                     if ln.strip()]
    except OSError:
        return None
    errors = [ln for ln in lines if "error:" in ln.lower() or "Error" in ln.split(":")[0]]
    line = (errors or lines or [None])[-1]
    return None if line is None else line[:limit]


def _tree_stats(folder: Path) -> tuple[int, int]:
    files = [p for p in Path(folder).rglob("*") if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


def run_item(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one item in this worker's item process and put its folder in place.

    Runs on an engine worker (a pool process or a Ray task). The command writes into
    ``items/.tmp-<id>-<attempt>/``; a done item's folder is renamed to ``items/<id>/``,
    a failed item's log goes to ``failed/<id>/log.txt``.

    Parameters
    ----------
    spec : dict
        Built by :func:`pcseg.batch.run_batch`: ``id``, ``kind``, ``job``,
        ``job_options``, ``hash``, ``out_dir``, ``run``, ``attempt``, ``timeout_s``,
        ``memory_limit_mb``, ``threads``, ``item_command`` and the fields copied into the
        record.

    Returns
    -------
    record : dict
        The result record (``status`` ``"done"`` or ``"failed"``).
    """
    out = Path(spec["out_dir"])
    item_id, attempt = spec["id"], spec["attempt"]
    tmp = out / ITEMS / f".tmp-{item_id}-{attempt[:12]}"
    record = {k: spec[k] for k in RECORD_FIELDS}
    record.update(started=utc_now(), worker=f"{socket.gethostname()}:{os.getpid()}",
                  frames=0, skipped_frames=0, outputs=None, error=None, exit=None)
    t0 = time.perf_counter()
    try:
        tmp.mkdir(parents=True)
        log_path = tmp / ITEM_LOG
        proc = _item_process(spec.get("threads"), spec.get("item_command"))
        rc, error, clean = proc.run({"id": item_id, "job": spec["job"],
                                     "options": spec["job_options"], "out": str(tmp),
                                     "log": str(log_path)},
                                    spec.get("timeout_s"), spec.get("memory_limit_mb"))
        if not clean:
            _drop_item_process()
        record["exit"] = rc
        record["seconds"] = time.perf_counter() - t0
        if rc == 0:
            summary = json.loads((tmp / "summary.json").read_text())
            if spec["kind"] == "sequence":
                record["frames"] = int(summary.get("frames_labeled", 0))
                record["skipped_frames"] = len(summary.get("skipped", []))
            else:
                record["frames"] = 1
            files, size = _tree_stats(tmp)
            record["outputs"] = {"dir": f"{ITEMS}/{item_id}", "files": files + 1, "bytes": size,
                                 "summary": f"{ITEMS}/{item_id}/summary.json",
                                 "log": f"{ITEMS}/{item_id}/{ITEM_LOG}"}
            record["status"] = "done"
            record["finished"] = utc_now()
            write_text(tmp / ITEM_JSON, json.dumps(record, indent=1, default=str) + "\n")
            if read_run_token(out) != spec["run"]:
                raise RuntimeError("the batch run that started this item is over; not "
                                   "putting its folder in place")
            replace_dir(tmp, out / ITEMS / item_id, attempt[:12])
            shutil.rmtree(out / FAILED / item_id, ignore_errors=True)
        else:
            record["status"] = "failed"
            record["error"] = (error if error and not clean else None) or \
                _log_error(log_path) or error or f"exit status {rc}"
            fail = out / FAILED / item_id
            staging = out / FAILED / f".tmp-{item_id}-{attempt[:12]}"
            staging.mkdir(parents=True)
            if log_path.exists():
                os.replace(log_path, staging / ITEM_LOG)
            replace_dir(staging, fail, attempt[:12])
            record["outputs"] = {"log": f"{FAILED}/{item_id}/{ITEM_LOG}"}
    except Exception as exc:  # the supervisor itself: record it, never lose the item
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500])
        record.setdefault("seconds", time.perf_counter() - t0)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    record["finished"] = record.get("finished") or utc_now()
    return record


def worker_init(batch_pid: int | None = None) -> None:
    """Initializer of a pool worker: die with the batch, leave Ctrl-C to the batch.

    A spawned worker starts a new interpreter before it gets here: a batch killed in that
    time has already died, and the death signal asked for after it never comes, so a
    worker whose parent is no longer ``batch_pid`` exits at once (else it would wait on
    the pool's queue for ever, holding the batch's stderr open).
    """
    die_with_parent()
    if batch_pid is not None and os.getppid() != batch_pid:
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def failed_record(spec: dict[str, Any], error: str) -> dict[str, Any]:
    """The record of an item whose worker failed before it could make one."""
    return {**{k: spec[k] for k in RECORD_FIELDS},
            "status": "failed", "error": error[:500], "frames": 0, "skipped_frames": 0,
            "outputs": None, "exit": None, "started": None, "finished": utc_now(),
            "seconds": None, "worker": None}


def refused_record(spec: dict[str, Any], error: str) -> dict[str, Any]:
    """Fail an item whose inputs were refused before it ran: ``failed/<id>/log.txt`` holds
    the error line; the record is returned (exit status 2, bad input)."""
    out = Path(spec["out_dir"])
    item_id, attempt = spec["id"], spec["attempt"]
    rec = failed_record(spec, error)
    rec.update(exit=2, started=rec["finished"], seconds=0.0)
    staging = out / FAILED / f".tmp-{item_id}-{attempt[:12]}"
    staging.mkdir(parents=True)
    write_text(staging / ITEM_LOG, f"pcseg {spec['job']}: error: {error}\n")
    replace_dir(staging, out / FAILED / item_id, attempt[:12])
    rec["outputs"] = {"log": f"{FAILED}/{item_id}/{ITEM_LOG}"}
    return rec
