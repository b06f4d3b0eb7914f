"""What a batch run did: :class:`BatchRun`, its table and ``report.md``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pcseg.batch.manifest import BatchItem
from pcseg.batch.results import utc_now

__all__ = ["BatchRun", "COLUMNS", "format_table", "report_markdown"]


@dataclass
class BatchRun:
    """What :func:`run_batch` did.

    Attributes
    ----------
    items : list of BatchItem
        The manifest.
    records : dict of str -> dict
        Latest record per item id (items never run have none).
    ran : list of str
        Ids run this time, in completion order.
    reasons : dict of str -> str
        Why each item was run or kept (``new``, ``inputs or options changed``, ``done``...).
    engine, workers : str, int
    engine_start_s, items_s, wall_s : float
        Seconds to start the engine, to run the items, and in all.
    out : Path
    recovered : list of str
        Ids of item folders a killed run put in place, adopted this time.
    """

    items: list[BatchItem]
    records: dict[str, dict[str, Any]]
    ran: list[str]
    reasons: dict[str, str]
    engine: str
    workers: int
    engine_start_s: float = 0.0
    items_s: float = 0.0
    wall_s: float = 0.0
    out: Path | None = None
    recovered: list[str] = field(default_factory=list)

    def status(self, item_id: str) -> str:
        """``done``, ``failed`` or ``pending`` (never run)."""
        rec = self.records.get(item_id)
        return rec["status"] if rec else "pending"

    @property
    def counts(self) -> dict[str, int]:
        """Items per status."""
        counts = {"done": 0, "failed": 0, "pending": 0}
        for item in self.items:
            counts[self.status(item.id)] += 1
        return counts

    @property
    def exit_status(self) -> int:
        """0 when every item is done, 1 otherwise."""
        return 0 if self.counts["done"] == len(self.items) else 1

    @property
    def items_per_minute(self) -> float:
        """Items run per minute of running items."""
        return 60.0 * len(self.ran) / self.items_s if self.items_s > 0 and self.ran else 0.0

    def rows(self) -> list[dict[str, str]]:
        """One row per item: item, kind, status, this run, seconds, frames, error."""
        ran = set(self.ran)
        rows = []
        for item in self.items:
            rec = self.records.get(item.id) or {}
            secs = rec.get("seconds")
            rows.append({"item": item.id, "kind": item.kind, "status": self.status(item.id),
                         "run": "ran" if item.id in ran else self.reasons.get(item.id, ""),
                         "seconds": "" if secs is None else f"{secs:.1f}",
                         "frames": str(rec.get("frames", "")) if rec else "",
                         "error": (rec.get("error") or "").splitlines()[0][:300]
                         if rec.get("error") else ""})
        return rows


COLUMNS = ("item", "kind", "status", "run", "seconds", "frames", "error")


def format_table(rows: list[dict[str, str]]) -> str:
    """The report table as fixed-width text.

    Parameters
    ----------
    rows : list of dict
        :meth:`BatchRun.rows`.
    """
    widths = {c: max([len(c)] + [len(str(r[c])) for r in rows]) for c in COLUMNS}
    line = "  ".join(f"{c:<{widths[c]}}" for c in COLUMNS).rstrip()
    out = [line, "  ".join("-" * widths[c] for c in COLUMNS)]
    for r in rows:
        out.append("  ".join(f"{str(r[c]):<{widths[c]}}" for c in COLUMNS).rstrip())
    return "\n".join(out)


def report_markdown(run: BatchRun) -> str:
    """``report.md`` of a :class:`BatchRun`."""
    c = run.counts
    esc = {c: str.maketrans({"|": "\\|"}) for c in COLUMNS}
    lines = [
        "# pcseg batch report", "",
        f"- output: `{run.out}`",
        f"- engine: {run.engine}, {run.workers} worker(s)",
        f"- items: {len(run.items)} ({c['done']} done, {c['failed']} failed, "
        f"{c['pending']} pending); {len(run.ran)} run now, {len(run.recovered)} recovered",
        f"- time: {run.wall_s:.1f} s in all, engine start {run.engine_start_s:.1f} s, "
        f"items {run.items_s:.1f} s ({run.items_per_minute:.1f} items/min)",
        f"- finished: {utc_now()}", "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    for r in run.rows():
        lines.append("| " + " | ".join(str(r[k]).translate(esc[k]) for k in COLUMNS) + " |")
    return "\n".join(lines) + "\n"
