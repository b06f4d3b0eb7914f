"""Rows of scores as tables: column order, GitHub markdown and CSV.

Headers and number formats default to :data:`pcseg.evaluation.report.scores.COLUMNS`.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from os import PathLike

import numpy as np

from pcseg.atomic import write_text
from pcseg.evaluation.report.scores import COLUMNS

__all__ = ["columns_of", "csv_text", "markdown_table", "write_csv"]


def _fmt(value: object, fmt: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, str):
        return value
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    return fmt.format(value)


def columns_of(rows: list[dict], first: Sequence[str] = ()) -> list[str]:
    """Column keys for a table: ``first``, then the :data:`~.scores.COLUMNS` present, then the rest.

    Parameters
    ----------
    rows : list of dict
        Table rows; only keys present in some row are returned.
    first : sequence of str
        Keys wanted first, in this order.

    Returns
    -------
    list of str
    """
    present = []
    for r in rows:
        present += [k for k in r if k not in present]
    ordered = [k for k in first if k in present]
    ordered += [k for k in COLUMNS if k in present and k not in ordered]
    ordered += [k for k in present if k not in ordered]
    return ordered


def markdown_table(rows: list[dict], columns: list[str] | None = None,
                   headers: dict[str, str] | None = None,
                   formats: dict[str, str] | None = None) -> str:
    """A GitHub markdown table.

    Parameters
    ----------
    rows : list of dict
        One dict per table row, column key -> value.
    columns : list of str, optional
        Keys to show (default :func:`columns_of`).
    headers, formats : dict, optional
        Header text and format string per key (default from :data:`COLUMNS`; other keys
        show their name and ``{:.3f}`` for numbers).

    Returns
    -------
    str
    """
    columns = columns or columns_of(rows)
    headers, formats = dict(headers or {}), dict(formats or {})
    head = [headers.get(c, COLUMNS.get(c, (c,))[0]) for c in columns]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(columns))) + "|"]
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            fmt = formats.get(c) or COLUMNS.get(c, (None, None))[1]
            if fmt is None:
                fmt = "{}" if isinstance(v, (int, np.integer)) else "{:.3f}"
            cells.append(_fmt(v, fmt))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def csv_text(rows: list[dict], columns: list[str] | None = None) -> str:
    """CSV of the rows (full precision; ``nan`` as an empty cell)."""
    columns = columns or columns_of(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("")
            elif isinstance(v, float):
                cells.append(repr(v) if math.isfinite(v) else str(v))
            else:
                cells.append(str(v))
        w.writerow(cells)
    return buf.getvalue()


def write_csv(path: str | PathLike, rows: list[dict],
              columns: list[str] | None = None) -> None:
    """Write :func:`csv_text` atomically."""
    write_text(path, csv_text(rows, columns))
