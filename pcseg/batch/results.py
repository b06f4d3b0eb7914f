"""The results file of a batch: one JSON record per finished item attempt.

``results.jsonl`` is append-only: :class:`ResultsLog` writes each record as one line with
one ``write()`` and fsyncs it, so a killed run leaves at most a partial last line, which
:func:`read_results` ignores and :class:`ResultsLog` cuts off before appending. The last
record of an item id is its state (:func:`latest_records`). A record holds the item's id,
kind, hash, options and inputs, ``status`` (``done`` or ``failed``), ``error``, ``exit``,
``frames``, ``outputs``, the attempt and run ids, the worker and the times
(:func:`utc_now`).
"""

from __future__ import annotations

import json
import logging
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pcseg.atomic import fsync_dir
from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["read_results", "ResultsLog", "latest_records", "utc_now"]


def utc_now() -> str:
    """The time now, as an ISO 8601 UTC string with milliseconds (the records' times)."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """Records of a results file, in order.

    A last line without its newline (a run killed while appending) and lines that are not
    JSON objects with an ``id`` and a ``status`` are ignored (with a warning).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    records : list of dict
    """
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise InputError(f"results file {str(path)!r} could not be read ({exc})") from None
    lines = data.split(b"\n")
    if lines and lines[-1]:
        log.warning("%s: ignoring a partial last line (%d bytes)", path, len(lines[-1]))
    records = []
    for no, line in enumerate(lines[:-1], 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode("utf-8"))
        except (ValueError, RecursionError):
            rec = None
        if not isinstance(rec, dict) or not isinstance(rec.get("id"), str) or \
                rec.get("status") not in ("done", "failed"):
            log.warning("%s line %d is not a result record; ignored", path, no)
            continue
        records.append(rec)
    return records


class ResultsLog:
    """The results file, open for appending: JSON lines, each written with one write() and
    fsync'd.

    Parameters
    ----------
    path : str or Path
        Created if missing; a partial last line (a killed run) is cut off first.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_file():
            raise InputError(f"results file {str(self.path)!r} is not a regular file")
        self._repair()
        created = not self.path.exists()
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if created:
            fsync_dir(self.path.parent)

    def _repair(self) -> None:
        """Cut a partial last line so that the next record starts on its own line."""
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return
        if data and not data.endswith(b"\n"):
            keep = data.rfind(b"\n") + 1
            log.warning("%s: cutting a partial last line (%d bytes) left by a killed run",
                        self.path, len(data) - keep)
            with open(self.path, "r+b") as fh:
                fh.truncate(keep)
                fh.flush()
                os.fsync(fh.fileno())

    def append(self, record: dict[str, Any]) -> None:
        """Append one record and fsync it."""
        line = (json.dumps(record, sort_keys=True, default=str) + "\n").encode("utf-8")
        n = os.write(self.fd, line)
        if n != len(line):  # a short write on a full disk: make the tail a partial line
            raise OSError(f"short write to {self.path} ({n} of {len(line)} bytes)")
        os.fsync(self.fd)

    def close(self) -> None:
        os.close(self.fd)


def latest_records(records: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The last record of each item id."""
    latest = {}
    for rec in records:
        latest[rec["id"]] = rec
    return latest
