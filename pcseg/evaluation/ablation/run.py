"""Running the rows of Table I: label every sequence, score every frame, summarise.

Parameter settings (:func:`run_ablation`, :func:`tune_scales`): every row under a preset
of :class:`~pcseg.pipeline.LabelConfig` (``paper``: the paper's betas on the plain Gaussian
unaries; ``default``: the same betas with the Gaussian unaries tempered); and, since the
paper's betas make the pairwise terms small next to the Gaussian unaries, each row at the
smoothing scale (beta, beta2 and beta3 multiplied by one factor) that suits it best on
separate synthetic validation sequences.

The frame term is the paper's: ``beta3 [L_s != P_s]`` with ``P`` the previous frame's
labels at the same pixel, and the previous frame's class model carried forward (so that
label k means the same segment in both frames). Without a previous frame (the first frame
of a sequence) a frame-term row labels like its no-frame twin.

Scores (:func:`pcseg.evaluation.report.score_frame`): segments are matched to the
ground-truth classes by the Hungarian algorithm, then the per-class Hausdorff distances
(95th percentile and maximum), the 95th percentile between all boundaries, mIoU, pixel
accuracy; plus the wall time of :func:`pcseg.pipeline.label_frame` per frame, and every
row's paired difference to the CRF row on the same frames.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pcseg.errors import InputError
from pcseg.evaluation.ablation.data import CLASS_NAMES, AblationSequence
from pcseg.evaluation.ablation.rows import BASELINE, ROWS, AblationRow
from pcseg.evaluation.report import mean_row, score_frame
from pcseg.pipeline import LabelConfig, label_frame

log = logging.getLogger(__name__)

__all__ = ["SE_KEYS", "AblationResult", "paired_difference", "run_ablation", "run_row",
           "sequence_se", "tune_scales"]


@dataclass
class AblationResult:
    """Scores of every row.

    Attributes
    ----------
    rows : list of dict
        One summary per row (in :data:`~pcseg.evaluation.ablation.rows.ROWS` order): the
        row's settings, the mean of every :func:`pcseg.evaluation.report.score_frame`
        column over the scored frames, ``ms`` and ``paper_hausdorff``.
    frames : list of dict
        One line per (row, scored frame).
    data : str
        Data set name.
    pseudo : bool
        Whether the frame-term rows used pseudo-previous frames.
    setting : str
        Name of the parameter setting (``"paper"``: the paper's betas; ``"tuned"``:
        per-row smoothing scales).
    """

    rows: list[dict]
    frames: list[dict] = field(default_factory=list)
    data: str = ""
    pseudo: bool = False
    setting: str = "paper"



def run_row(row: AblationRow, sequences: Sequence[AblationSequence],
            base: LabelConfig | None = None, scale: float = 1.0) -> list[dict]:
    """Label and score every sequence with one row's configuration.

    Parameters
    ----------
    row : AblationRow
    sequences : list of AblationSequence
    base : LabelConfig, optional
        Everything but pairwise, levels and beta3 (default: the paper's parameters,
        ``LabelConfig.paper()``).
    scale : float
        Smoothing scale (:meth:`AblationRow.config`).

    Returns
    -------
    list of dict
        One :func:`pcseg.evaluation.report.score_frame` line per scored frame, with
        ``frame``, ``sequence`` and ``ms`` (wall time of :func:`pcseg.pipeline.label_frame`).
    """
    config = row.config(base, scale)
    lines = []
    for seq in sequences:
        prev_labels = prev_model = None
        for item in seq.items:
            if item.gt is None and not row.frame_term:
                continue   # only a frame-term row needs the unscored previous frame
            t0 = time.perf_counter()
            if row.frame_term and prev_labels is not None:
                res = label_frame(item.frame, config, model=prev_model, prev_labels=prev_labels,
                                  init=prev_labels)
            else:
                res = label_frame(item.frame, config)
            ms = (time.perf_counter() - t0) * 1e3
            prev_labels, prev_model = res.labels, res.model
            if item.gt is None:
                continue
            line = {"row": row.key, "sequence": seq.name, "frame": item.frame.name}
            line.update(score_frame(res.labels, item.gt, res.cloud.points, match=True,
                                           names=item.names or CLASS_NAMES))
            line["ms"] = ms
            lines.append(line)
            log.info("%s %s: H95 %.1f px, mIoU %.3f, %.0f ms", row.key, item.frame.name,
                     line["h95_px"], line["mean_iou"], ms)
    return lines


def run_ablation(sequences: Sequence[AblationSequence], rows: Sequence[AblationRow] | None = None,
                 base: LabelConfig | None = None, data: str = "",
                 scales: dict[str, float] | None = None,
                 setting: str = "paper") -> AblationResult:
    """Run rows of Table I on sequences.

    Parameters
    ----------
    sequences : list of AblationSequence
    rows : list of AblationRow, optional
        Default :data:`~pcseg.evaluation.ablation.rows.ROWS`.
    base : LabelConfig, optional
        Everything but pairwise, levels and beta3 (default: the paper's parameters,
        ``LabelConfig.paper()``).
    data : str
        Name of the data set, for the outputs.
    scales : dict of str to float, optional
        Smoothing scale per row key (:func:`tune_scales`); default 1 (the paper's betas).
    setting : str
        Name of the parameter setting, for the outputs.

    Returns
    -------
    AblationResult
    """
    rows = list(ROWS) if rows is None else list(rows)
    scales = dict(scales or {})
    if not sequences or not any(it.gt is not None for s in sequences for it in s.items):
        raise InputError("no scored frame in the ablation data; expected frames with ground truth")
    # One untimed labeling first: the first call pays one-off start-up costs (Open3D's
    # first tensor operations take ~0.3 s) that would be charged to the first row.
    warm = next(it for s in sequences for it in s.items if it.gt is not None)
    label_frame(warm.frame, LabelConfig.paper(rounds=1))
    summaries, frames = [], []
    for row in rows:
        t0 = time.perf_counter()
        scale = float(scales.get(row.key, 1.0))
        lines = run_row(row, sequences, base, scale)
        for line in lines:
            line["setting"] = setting
        frames += lines
        cfg = row.config(base, scale)
        summary = {"setting": setting, "key": row.key, "method": row.name,
                   "pairwise": row.pairwise, "levels": row.levels,
                   "frame_term": "yes" if row.frame_term else "no", "scale": scale,
                   "beta": cfg.beta, "unary_temperature": cfg.unary_temperature}
        summary.update(mean_row(lines))
        for key in SE_KEYS:
            summary[f"{key}_se"] = sequence_se(lines, key)
        summary["frames"] = len(lines)
        summary["paper_hausdorff"] = row.paper_hausdorff
        summaries.append(summary)
        log.info("%s row %s (scale %g) done in %.1f s: H95 %.1f px, mIoU %.3f", data, row.key,
                 scale, time.perf_counter() - t0, summary["h95_px"], summary["mean_iou"])
    _add_ranks(summaries)
    _add_paired(summaries, frames)
    return AblationResult(summaries, frames, data, any(s.pseudo for s in sequences), setting)


def paired_difference(lines: list[dict], base_lines: list[dict], key: str) -> tuple[float, float]:
    """Mean of ``key`` minus the baseline's on the same frames, and its standard error.

    The difference is averaged per sequence first; the standard error is over sequences.

    Parameters
    ----------
    lines, base_lines : list of dict
        :func:`run_row` lines of a row and of the baseline row.
    key : str
        Column compared.

    Returns
    -------
    mean, se : float
        ``nan`` without common frames (``se`` also with one sequence).
    """
    base = {(b["sequence"], b["frame"]): b[key] for b in base_lines}
    per_seq = {}
    for line in lines:
        b = base.get((line["sequence"], line["frame"]))
        if b is None or math.isnan(b) or math.isnan(line[key]):
            continue
        per_seq.setdefault(line["sequence"], []).append(line[key] - b)
    means = [float(np.mean(v)) for v in per_seq.values()]
    if not means:
        return math.nan, math.nan
    se = float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else math.nan
    return float(np.mean(means)), se


def _add_paired(summaries: list[dict], frames: list[dict]) -> None:
    base_lines = [f for f in frames if f["row"] == BASELINE]
    if not base_lines:
        return
    for s in summaries:
        lines = [f for f in frames if f["row"] == s["key"]]
        for key in ("h95_px", "h95_image_px"):
            s[f"d_{key}"], s[f"d_{key}_se"] = paired_difference(lines, base_lines, key)


#: Columns whose standard error over sequences the summaries carry (``<key>_se``).
SE_KEYS = ("h95_px", "h95_image_px", "mean_iou")


def sequence_se(lines: list[dict], key: str) -> float:
    """Standard error of a column's mean over sequences.

    Frames of one sequence are not independent, so each sequence's mean is one sample.

    Parameters
    ----------
    lines : list of dict
        :func:`run_row` lines (with ``sequence``).
    key : str
        Column.

    Returns
    -------
    float
        ``nan`` with fewer than two sequences.
    """
    per_seq = {}
    for line in lines:
        v = line.get(key, math.nan)
        if not math.isnan(v):
            per_seq.setdefault(line["sequence"], []).append(v)
    means = [float(np.mean(v)) for v in per_seq.values()]
    if len(means) < 2:
        return math.nan
    return float(np.std(means, ddof=1) / math.sqrt(len(means)))


def tune_scales(sequences: Sequence[AblationSequence], rows: Sequence[AblationRow] | None = None,
                base: LabelConfig | None = None,
                grid: Sequence[float] = (1.0, 4.0, 16.0, 64.0, 256.0),
                key: str = "h95_px") -> tuple[dict[str, float], list[dict]]:
    """Each row's best smoothing scale on validation sequences.

    With the paper's betas the pairwise terms are small next to the Gaussian unaries
    (a few units against tens to hundreds), so every pairwise model is also run at the
    scale that suits it best. Choose it on sequences that are not scored afterwards.

    Parameters
    ----------
    sequences : list of AblationSequence
        Validation data.
    rows : list of AblationRow, optional
        Default :data:`~pcseg.evaluation.ablation.rows.ROWS`.
    base : LabelConfig, optional
        Everything but pairwise, levels and beta3 (default: the paper's parameters,
        ``LabelConfig.paper()``).
    grid : sequence of float
        Scales tried (beta, beta2 and beta3 are multiplied by each).
    key : str
        Column minimised (mean over the validation frames).

    Returns
    -------
    best : dict of str to float
        Row key -> chosen scale (ties: the smaller scale).
    table : list of dict
        ``key``, ``method``, and the ``key`` value at every scale (``scale_<s>``).
    """
    rows = list(ROWS) if rows is None else list(rows)
    grid = sorted(float(g) for g in grid)
    if not grid or min(grid) <= 0:
        raise InputError(f"scale grid {grid}; expected positive scales")
    best, table = {}, []
    for row in rows:
        entry = {"key": row.key, "method": row.name}
        for g in grid:
            lines = run_row(row, sequences, base, g)
            entry[f"scale_{g:g}"] = mean_row(lines)[key]
        vals = [entry[f"scale_{g:g}"] for g in grid]
        best[row.key] = grid[int(np.nanargmin(vals))]
        entry["chosen"] = best[row.key]
        table.append(entry)
        log.info("tuned %s: scale %g (%s)", row.key, best[row.key],
                 ", ".join(f"{g:g}: {v:.1f}" for g, v in zip(grid, vals)))
    return best, table

def _add_ranks(summaries: list[dict]) -> None:
    for key, rank_key in (("h95_px", "rank"), ("h95_image_px", "rank_image"),
                          ("paper_hausdorff", "paper_rank")):
        vals = [s.get(key, math.nan) for s in summaries]
        order = np.argsort([v if math.isfinite(v) else np.inf for v in vals], kind="stable")
        for r, i in enumerate(order):
            summaries[i][rank_key] = r + 1
