"""Scoring labeled frames and writing the result tables: CSV, markdown and a bar chart.

Modules in data-flow order: :mod:`~pcseg.evaluation.report.scores` (one frame's metrics
as a flat row, means of rows), :mod:`~pcseg.evaluation.report.tables` (markdown and CSV
tables of rows) and :mod:`~pcseg.evaluation.report.chart` (bar charts). Used by
``pcseg eval`` and ``pcseg ablation``.
"""

from pcseg.evaluation.report.chart import bar_chart
from pcseg.evaluation.report.scores import (
    COLUMNS,
    class_name,
    mean_row,
    per_class_rows,
    score_frame,
)
from pcseg.evaluation.report.tables import columns_of, csv_text, markdown_table, write_csv

__all__ = [
    "COLUMNS",
    "bar_chart",
    "class_name",
    "columns_of",
    "csv_text",
    "markdown_table",
    "mean_row",
    "per_class_rows",
    "score_frame",
    "write_csv",
]
