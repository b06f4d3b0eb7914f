"""The ablation's outputs: comparison with the paper's ordering, markdown, CSV and chart.

The paper's numbers are on NYU v1 in unstated units, so the results are compared by the
ordering of the rows (:func:`ordering_agreement`, :func:`paper_chain`), not by value.
:func:`write_outputs` writes one data set's ``ablation_<data>.csv``, ``_frames.csv``,
``.md`` and ``.png``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from pcseg.atomic import write_text
from pcseg.errors import InputError
from pcseg.evaluation.ablation.rows import BASELINE
from pcseg.evaluation.ablation.run import SE_KEYS, AblationResult
from pcseg.evaluation.report import bar_chart, columns_of, markdown_table, write_csv
from pcseg.pipeline.config import DEFAULT_TEMPERATURE

__all__ = ["CSV_COLUMNS", "ORDER_KEYS", "SETTING_TITLES", "TABLE_COLUMNS", "markdown",
           "ordering_agreement", "paper_chain", "write_outputs"]


def ordering_agreement(summaries: list[dict], key: str = "h95_px",
                       ) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """How many pairs of rows are ordered as in the paper.

    Parameters
    ----------
    summaries : list of dict
        :attr:`pcseg.evaluation.ablation.run.AblationResult.rows`.
    key : str
        Our column to compare with ``paper_hausdorff`` (lower is better in both).

    Returns
    -------
    agree : list of (str, str)
        (better, worse) method pairs ordered as in the paper.
    disagree : list of (str, str)
        (better in the paper, better here) pairs ordered the other way.
    """
    agree, disagree = [], []
    for i, a in enumerate(summaries):
        for b in summaries[i + 1:]:
            if a["paper_hausdorff"] == b["paper_hausdorff"]:
                continue
            pa, pb = (a, b) if a["paper_hausdorff"] < b["paper_hausdorff"] else (b, a)
            if pa[key] < pb[key]:
                agree.append((pa["method"], pb["method"]))
            else:
                disagree.append((pa["method"], pb["method"]))
    return agree, disagree


def paper_chain(summaries: list[dict], key: str = "h95_px") -> list[tuple[str, str, bool]]:
    """The paper's ranking worst to best, each step marked reproduced or not.

    Parameters
    ----------
    summaries : list of dict
        :attr:`pcseg.evaluation.ablation.run.AblationResult.rows`.
    key : str
        Our column to compare with ``paper_hausdorff``.

    Returns
    -------
    list of (str, str, bool)
        (worse method, next better method, whether ours also has worse > better).
    """
    order = sorted(summaries, key=lambda s: -s["paper_hausdorff"])
    return [(a["method"], b["method"], bool(a[key] > b[key])) for a, b in zip(order, order[1:])]



#: Columns of the markdown table.
TABLE_COLUMNS = ["method", "pairwise", "levels", "frame_term", "beta", "h95_px", "d_h95_px",
                 "h95_image_px", "d_h95_image_px", "mean_iou", "missed_classes", "ms",
                 "paper_hausdorff", "paper_rank"]
#: Columns of the CSV (the markdown table shows :data:`TABLE_COLUMNS`).
CSV_COLUMNS = ["setting", "key", "pairwise", "levels", "frame_term", "scale", "beta",
               "unary_temperature",
               "h95_px", "h95_px_se", "d_h95_px", "d_h95_px_se", "hmax_px", "h95_image_px",
               "h95_image_px_se", "d_h95_image_px", "d_h95_image_px_se", "h95_m", "mean_iou",
               "mean_iou_se", "pixel_accuracy", "boundary_f", "missed_classes", "ms", "frames",
               "rank", "rank_image", "paper_hausdorff", "paper_rank", "method"]
TABLE_HEADERS = {"method": "method", "pairwise": "pairwise", "levels": "levels",
                 "frame_term": "frame term", "beta": "beta", "d_h95_px": "ΔH95 vs CRF",
                 "d_h95_image_px": "ΔH95 all vs CRF", "rank": "rank (H95)",
                 "rank_image": "rank (H95 all)", "paper_hausdorff": "paper Table I",
                 "paper_rank": "paper rank"}
TABLE_FORMATS = {"paper_hausdorff": "{:.2f}", "rank": "{:d}", "rank_image": "{:d}",
                 "paper_rank": "{:d}", "beta": "{:g}"}
SETTING_TITLES = {"paper": "the paper's parameters (preset paper: beta 0.5, beta2 1, beta3 3, "
                           "unary temperature 1)",
                  "default": "the new defaults (preset default: the paper's weights, Gaussian "
                             f"unaries divided by the temperature {DEFAULT_TEMPERATURE:g})",
                  "tuned": "per-row smoothing scale chosen on validation sequences (paper "
                           "preset)"}
#: Our columns compared with the paper's Hausdorff (lower is better in all).
ORDER_KEYS = {"h95_px": "H95 per class", "h95_image_px": "H95 all boundaries"}


def _ordering_lines(summaries: list[dict]) -> list[str]:
    lines = []
    for key, label in ORDER_KEYS.items():
        agree, disagree = ordering_agreement(summaries, key)
        chain = paper_chain(summaries, key)
        steps = "; ".join(f"{a} > {b} {'yes' if ok else 'no'}" for a, b, ok in chain)
        lines.append(f"- by {label}: {len(agree)} of {len(agree) + len(disagree)} pairs of rows "
                     f"ordered as in the paper; the paper's chain worst to best: {steps}.")
    return lines


def markdown(results: AblationResult | Sequence[AblationResult], title: str | None = None,
             tuning: list[dict] | None = None) -> str:
    """One data set's results as a markdown section.

    Parameters
    ----------
    results : list of AblationResult
        Of one data set (e.g. the paper's and the tuned setting).
    title : str, optional
    tuning : list of dict, optional
        :func:`pcseg.evaluation.ablation.run.tune_scales` table, shown with the tuned
        setting.

    Returns
    -------
    str
    """
    results = [results] if isinstance(results, AblationResult) else list(results)
    data = results[0].data if results else ""
    lines = [f"## {title or data}\n"]
    for res in results:
        n_frames = res.rows[0]["frames"] if res.rows else 0
        rows = [dict(s) for s in res.rows]
        for s in rows:
            for key in SE_KEYS + tuple(f"d_{k}" for k in ORDER_KEYS):
                if key not in s or not math.isfinite(s[key]):
                    continue
                fmt = "{:.3f}" if key == "mean_iou" else (
                    "{:+.1f}" if key.startswith("d_") else "{:.1f}")
                se = s.get(f"{key}_se", math.nan)
                if s["key"] == BASELINE and key.startswith("d_"):
                    text = "0"
                else:
                    text = fmt.format(s[key])
                    if math.isfinite(se):
                        text += " ± " + fmt.replace("+", "").format(se)
                s[key] = text
        if res.pseudo:
            for s in rows:
                if s["frame_term"] == "yes":
                    s["method"] += " †"
        lines += [f"### {SETTING_TITLES.get(res.setting, res.setting)}\n",
                  f"{n_frames} scored frames per row; means over frames ± standard error over "
                  f"the {len({f['sequence'] for f in res.frames})} sequences; Δ: paired "
                  "difference to the CRF row on the same frames (negative = better).\n",
                  markdown_table(rows, TABLE_COLUMNS, TABLE_HEADERS, TABLE_FORMATS), ""]
        lines += _ordering_lines(res.rows)
        lines.append("")
    if tuning:
        grid = [k for k in tuning[0] if k.startswith("scale_")]
        lines += ["### Smoothing scales tried on the validation sequences (H95 per class, px)\n",
                  markdown_table(tuning, ["method"] + grid + ["chosen"],
                                        {"method": "method", "chosen": "chosen",
                                         **{g: f"x{g[6:]}" for g in grid}},
                                        {"chosen": "{:g}", **{g: "{:.1f}" for g in grid}}), ""]
    if any(r.pseudo for r in results):
        lines.append("† (* in the chart) NYU frames are single images: the frame term ties "
                     "each frame to the "
                     "labels of a pseudo-previous frame (the same image shifted by a few "
                     "pixels, labeled first and not scored), so these rows test the mechanism, "
                     "not real temporal evidence.\n")
    return "\n".join(lines)


def write_outputs(out_dir: str | PathLike, results: AblationResult | Sequence[AblationResult],
                  title: str | None = None, tuning: list[dict] | None = None) -> dict[str, Path]:
    """``ablation_<data>.csv``, ``_frames.csv``, ``.md`` and ``.png`` in ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
    results : list of AblationResult
        Of one data set.
    title : str, optional
    tuning : list of dict, optional

    Returns
    -------
    dict of str to Path
    """
    results = [results] if isinstance(results, AblationResult) else list(results)
    if not results:
        raise InputError("no ablation results to write")
    out = Path(out_dir)
    stem = f"ablation_{results[0].data or 'data'}"
    paths = {"csv": out / f"{stem}.csv", "frames_csv": out / f"{stem}_frames.csv",
             "md": out / f"{stem}.md", "png": out / f"{stem}.png"}
    summaries = [s for r in results for s in r.rows]
    frames = [f for r in results for f in r.frames]
    write_csv(paths["csv"], summaries, columns_of(summaries, first=CSV_COLUMNS))
    write_csv(paths["frames_csv"], frames,
              columns_of(frames, first=["setting", "row", "sequence", "frame"]))
    write_text(paths["md"], markdown(results, title, tuning))
    names = [s["method"] + (" *" if results[0].pseudo and s["frame_term"] == "yes" else "")
             for s in results[0].rows]
    panels = []
    for res in results:
        tag = {"paper": "paper preset", "default": "defaults"}.get(res.setting, res.setting)
        panels.append((f"H95 px ({tag})", [s["h95_px"] for s in res.rows]))
        panels.append((f"H95 all px ({tag})", [s["h95_image_px"] for s in res.rows]))
    panels.append(("paper Table I", [s["paper_hausdorff"] for s in results[0].rows]))
    bar_chart(paths["png"], names, panels, title=title or f"Table I ablation: {stem}",
              panel_px=(170, 26))
    return paths
