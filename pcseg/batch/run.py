"""Run a batch: the items of a manifest that need running, each outcome recorded.

:func:`run_batch` locks the output folder, lists every item's input files
(:mod:`pcseg.batch.inputs`; an item whose inputs are refused fails there, without
running) and hashes them (:mod:`pcseg.batch.hashing`), decides what to run from the
results of earlier runs, runs those items on an engine (:mod:`pcseg.batch.engines`) and
records each outcome as it arrives (:mod:`pcseg.batch.results`), then writes
``report.md`` (:mod:`pcseg.batch.report`).

Bounded work
------------
Every item has a time limit: by default :data:`ITEM_TIMEOUT_S` plus
:data:`ITEM_TIMEOUT_PER_FRAME_S` for each frame it labels (``timeout_s`` sets one limit
for every item; 0: none). An item over its limit fails (``timed out after ... s``).

Interrupting
------------
Ctrl-C (or SIGTERM turned into an exception by the command) stops hashing within one
read, stops the engine (the pool's processes and their item processes, or the Ray
cluster), removes the temporary folders and raises again; items already recorded stay
done, and a rerun resumes.

Resuming
--------
A rerun runs the items that are new, whose hash changed, or whose output folder is
missing; items done with the same hash are kept, and so are items that failed with the
same hash (they would fail again) unless ``retry_failed``, which reruns the failed items
and only those. When a rerun of a done item fails, its earlier outputs leave ``items/``
before the failure is recorded. An item folder that a killed run renamed into place but
did not record is adopted from its ``item.json`` instead of being run again; an
interrupted run adopts those of its own workers before it stops (a worker past its
run-token check when the run stopped). A worker left over from a killed run never renames
an item into place (it checks the run token first).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pcseg.atomic import write_text
from pcseg.batch.engines import ENGINES, LocalEngine, RayEngine, start_engine, stop_ray
from pcseg.batch.folder import (
    ITEMS,
    REPORT,
    RESULTS,
    STATE,
    STOPPED,
    FolderLock,
    clean_stale,
    read_item_json,
    retire_item,
    write_run_token,
)
from pcseg.batch.hashing import HASH_MODES, hash_items
from pcseg.batch.manifest import BatchItem
from pcseg.batch.report import BatchRun, report_markdown
from pcseg.batch.results import ResultsLog, latest_records, read_results
from pcseg.batch.worker import refused_record
from pcseg.errors import InputError, check_choice

log = logging.getLogger(__name__)

__all__ = ["run_batch", "ITEM_TIMEOUT_S", "ITEM_TIMEOUT_PER_FRAME_S", "item_timeout_s"]

#: Seconds between looks at the engine.
POLL_S = 0.2
#: Default time limit of an item: this many seconds, plus ...
ITEM_TIMEOUT_S = 600.0
#: ... this many for each frame it labels.
ITEM_TIMEOUT_PER_FRAME_S = 60.0


def item_timeout_s(frames: int, timeout_s: float | None = None) -> float | None:
    """The time limit of an item of ``frames`` frames: ``timeout_s`` when given (0: none,
    returned as None), else :data:`ITEM_TIMEOUT_S` + :data:`ITEM_TIMEOUT_PER_FRAME_S` a frame."""
    if timeout_s is None:
        return ITEM_TIMEOUT_S + ITEM_TIMEOUT_PER_FRAME_S * max(1, frames)
    return float(timeout_s) or None
Engine = LocalEngine | RayEngine


def run_batch(items: list[BatchItem], out: str | Path, engine: str = "local",
              workers: int | None = None, address: str | None = None,
              retry_failed: bool = False, hash_mode: str = "content",
              timeout_s: float | None = None, memory_limit_mb: float | None = None,
              threads: int | None = None, progress: bool = True,
              item_command: Sequence[str] | None = None) -> BatchRun:
    """Run the items of a manifest that need running and record every outcome.

    Parameters
    ----------
    items : list of BatchItem
        From :func:`pcseg.batch.read_manifest`.
    out : str or Path
        Batch output folder (created).
    engine : str
        ``"local"`` (process pool) or ``"ray"``.
    workers : int, optional
        Items run at once; default: the CPU count (with ``address``: the cluster's CPUs).
    address : str, optional
        Ray cluster to connect to (``engine="ray"``); default: a local cluster for the run.
    retry_failed : bool
        Run only the items whose last record is ``failed``.
    hash_mode : str
        ``"content"`` or ``"stat"`` (see :func:`pcseg.batch.item_hash`).
    timeout_s : float, optional
        Seconds an item may run before it fails; 0: no limit. Default
        :func:`item_timeout_s`: :data:`ITEM_TIMEOUT_S` + :data:`ITEM_TIMEOUT_PER_FRAME_S`
        per frame of the item.
    memory_limit_mb : float, optional
        An item process whose resident memory exceeds this fails.
    threads : int, optional
        Threads per item (OpenMP, numba, OpenCV); default: CPUs / workers, 1 on a cluster.
    progress : bool
        tqdm progress bars (items, and frames) on stderr.
    item_command : sequence of str, optional
        The item processes' arguments after the Python interpreter; default
        :data:`pcseg.batch.item_process.ITEM_COMMAND`. Another command must serve the same
        protocol (:func:`pcseg.batch.serve`); the tests run one that fails on purpose.

    Returns
    -------
    BatchRun
    """
    t_start = time.perf_counter()
    check_choice("engine", engine, ENGINES)
    check_choice("hash mode", hash_mode, HASH_MODES)
    if address and engine != "ray":
        raise InputError("--address is a Ray cluster address; it needs --engine ray")
    for name, value in (("workers", workers), ("threads", threads)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or value < 1):
            raise InputError(f"{name} is {value!r}; expected an integer >= 1")
    for name, value, low in (("timeout", timeout_s, 0), ("memory limit", memory_limit_mb, 1e-9)):
        if value is not None and not (isinstance(value, (int, float))
                                      and not isinstance(value, bool) and value >= low
                                      and math.isfinite(value)):
            raise InputError(f"{name} is {value!r}; expected a finite number "
                             + ("of seconds >= 0 (0: no limit)" if low == 0 else "> 0"))
    if not items:
        raise InputError("the batch has no items")
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file; expected a folder")
    cpus = os.cpu_count() or 1
    n_workers = workers or (None if address else cpus)
    if threads is None:
        threads = 1 if address else max(1, cpus // (n_workers or 1))

    out.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(out / STATE)
    results = None
    eng = None
    try:
        clean_stale(out)
        results = ResultsLog(out / RESULTS)
        records = latest_records(read_results(out / RESULTS))
        listed = hash_items(items, hash_mode, exclude=out, stop=threading.Event())
        hashes = {k: v[0] for k, v in listed.items()}
        run_id = uuid.uuid4().hex
        write_run_token(out, run_id)

        # Adopt item folders that a killed run put in place but did not record.
        recovered = _adopt(items, records, results, out)
        # An item whose latest attempt failed has no folder saying done (older runs left one).
        for item in items:
            prev = records.get(item.id)
            if prev is not None and prev["status"] == "failed":
                retire_item(out, item.id, run_id[:12])

        todo, reasons = [], {}
        for item in items:
            prev, h = records.get(item.id), hashes[item.id]
            folder_ok = prev is not None and prev["status"] == "done" and \
                (read_item_json(out / ITEMS / item.id) or {}).get("attempt") == prev.get("attempt")
            if retry_failed:
                run = prev is not None and prev["status"] == "failed"
                reason = "retry failed" if run else ("kept" if prev and prev["status"] == "done"
                                                     else "not run (--retry-failed)")
            elif prev is None:
                run, reason = True, "new"
            elif prev.get("hash") != h:
                run, reason = True, "inputs or options changed"
            elif prev["status"] == "done":
                run, reason = (False, "kept") if folder_ok else (True, "output folder missing")
            else:
                run, reason = False, "kept (failed before; --retry-failed reruns it)"
            reasons[item.id] = reason
            if run:
                todo.append(item)
        log.info("%d items: %d to run, %d kept", len(items), len(todo), len(items) - len(todo))

        specs, ran = [], []
        for item in todo:
            _, inputs, refused = listed[item.id]
            spec = {"id": item.id, "kind": item.kind, "job": item.app,
                    "job_options": item.job_options(), "hash": hashes[item.id],
                    "hash_mode": hash_mode, "inputs": item.inputs,
                    "options": item.options, "out_dir": str(out), "run": run_id,
                    "attempt": uuid.uuid4().hex, "engine": engine,
                    "timeout_s": item_timeout_s(inputs.frames if inputs else 1, timeout_s),
                    "memory_limit_mb": memory_limit_mb, "threads": threads,
                    "item_command": list(item_command) if item_command else None}
            if refused is None:
                specs.append(spec)
                continue
            # Refused before running (a system folder, a FIFO, no layout...): fails here.
            rec = refused_record(spec, refused)
            _record(results, records, out, rec, run_id)
            ran.append(item.id)
            log.warning("%s failed: %s", item.id, refused)
        t_engine = time.perf_counter()
        engine_start_s = items_s = 0.0
        if specs:
            eng = start_engine(engine, n_workers, address)
            n_workers = eng.capacity
            engine_start_s = time.perf_counter() - t_engine
            t_items = time.perf_counter()
            ran += _drive(eng, specs, results, records, out, progress, run_id)
            items_s = time.perf_counter() - t_items
            eng.close()
            eng = None
        run = BatchRun(items, {i.id: records[i.id] for i in items if i.id in records}, ran,
                       reasons, engine, n_workers or 0, engine_start_s, items_s,
                       time.perf_counter() - t_start, out, recovered)
        write_text(out / REPORT, report_markdown(run))
        return run
    finally:
        # A second Ctrl-C must not cut the cleanup short: it is delivered once done.
        masked = _block_signals()
        try:
            if results is not None:  # a worker that outlives the run must not commit anything
                write_run_token(out, STOPPED)
            if eng is not None:  # interrupted: stop the workers, drop their temporary folders
                eng.close(kill=True)
                clean_stale(out)
                # A worker past its run-token check when the token changed has put its
                # item in place: recorded now, so that folders and records agree.
                _adopt(items, records, results, out)
            elif engine == "ray":  # interrupted while the cluster was starting
                stop_ray()
            if results is not None:
                results.close()
            lock.release()
        finally:
            if masked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, masked)


def _adopt(items: list[BatchItem], records: dict[str, dict[str, Any]], results: ResultsLog,
           out: Path) -> list[str]:
    """Record the done item folders under ``items/`` that no record (or an older one) names:
    their ``item.json`` becomes their record, marked ``recovered``; their ids."""
    recovered = []
    for item in items:
        found = read_item_json(out / ITEMS / item.id)
        if not found or found.get("id") != item.id:
            continue
        prev = records.get(item.id)
        if prev is None or (prev.get("attempt") != found.get("attempt")
                            and str(found.get("finished", "")) > str(prev.get("finished", ""))):
            found["recovered"] = True
            results.append(found)
            records[item.id] = found
            recovered.append(item.id)
            log.info("%s: adopted items/%s, finished by an interrupted run", item.id, item.id)
    return recovered


def _block_signals() -> set[int]:
    """Block SIGINT and SIGTERM in this thread; the ones that were not blocked before."""
    wanted = {signal.SIGINT, signal.SIGTERM}
    try:
        before = signal.pthread_sigmask(signal.SIG_BLOCK, wanted)
    except (AttributeError, OSError, ValueError):
        return set()
    return wanted - set(before)


def _record(results: ResultsLog, records: dict[str, dict[str, Any]], out: Path,
            rec: dict[str, Any], run_id: str) -> None:
    """Record an item's outcome; a failed item's earlier outputs leave ``items/`` first
    (so that a kill in between leaves a missing folder, never a stale ``done`` one)."""
    if rec["status"] == "failed":
        retire_item(out, rec["id"], run_id[:12])
    results.append(rec)
    records[rec["id"]] = rec


def _drive(eng: Engine, specs: list[dict[str, Any]], results: ResultsLog,
           records: dict[str, dict[str, Any]], out: Path, progress: bool,
           run_id: str) -> list[str]:
    """Submit ``specs`` keeping the engine full; record results as they arrive."""
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm
    with logging_redirect_tqdm():
        return _drive_loop(tqdm, eng, specs, results, records, out, progress, run_id)


def _drive_loop(tqdm: Any, eng: Engine, specs: list[dict[str, Any]], results: ResultsLog,
                records: dict[str, dict[str, Any]], out: Path, progress: bool,
                run_id: str) -> list[str]:
    queue = list(specs)
    ran = []
    bar = tqdm(total=len(specs), unit="item", desc="pcseg batch", file=sys.stderr,
               disable=not progress, position=0)
    fbar = tqdm(unit="frame", desc="frames", file=sys.stderr, disable=not progress, position=1)
    frames_done = 0
    try:
        while queue or eng.pending:
            while queue and len(eng.pending) < eng.capacity:
                eng.submit(queue.pop(0))
            for _spec, rec in eng.wait(POLL_S):
                _record(results, records, out, rec, run_id)
                ran.append(rec["id"])
                frames_done += int(rec.get("frames") or 0)
                bar.update(1)
                if rec["status"] == "failed":
                    log.warning("%s failed: %s", rec["id"], rec.get("error"))
                    bar.set_postfix(failed=sum(records[i]["status"] == "failed" for i in ran))
                else:
                    log.info("%s done (%d frames, %.1f s)", rec["id"], rec.get("frames", 0),
                             rec.get("seconds") or 0)
            if progress:
                running = 0
                for tmp in (out / ITEMS).glob(".tmp-*/labels"):
                    try:
                        running += len(os.listdir(tmp))
                    except OSError:
                        pass
                if frames_done + running != fbar.n:
                    fbar.n = frames_done + running
                    fbar.refresh()
    finally:
        fbar.close()
        bar.close()
    return ran
