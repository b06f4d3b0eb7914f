"""Segment quality at beta 0, the paper preset and the defaults, and how the default
unary temperature was chosen.

Per frame (the labeled NYU frames beside the project at their stored sizes, and a synthetic
room that the choice never saw) it prints, for three settings -- beta 0 (the paper preset
without the region Potts term), the paper preset, the defaults -- the percentage of labeled
pixels in components under 50 px ("specks"), the number of components, the purity against
the ground-truth classes (NYU: 13 classes; synthetic: floor, ceiling, other, each wall) and
the boundary F. Then the temperature choice (:mod:`pcseg.evaluation.ablation.quality`):
leave-one-frame-out over the NYU frames (chosen on the other NYU frames and synthetic
validation rooms, reported on the held-out frame) and the choice on all of them.

    .venv/bin/python benchmarks/segments_quality.py
    .venv/bin/python benchmarks/segments_quality.py --solver expansion --json out/sq.json

About a minute with ICM on two cores (ten labelings per frame for the choice).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path

from pcseg.atomic import write_text
from pcseg.evaluation.ablation.quality import (
    MAX_SPECKS_PCT,
    TEMPERATURE_GRID,
    leave_one_out,
    nyu_frames,
    quality_table,
    settings,
    synth_frames,
)
from pcseg.evaluation.ablation.study import DEFAULT_NYU
from pcseg.pipeline import LabelConfig
from pcseg.pipeline.config import DEFAULT_TEMPERATURE

SETTINGS = ("beta0", "paper", "default")


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()]


def _finite(x: object) -> object:
    """``x`` with every NaN float as None (strict JSON)."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def _table(lines: list[dict]) -> str:
    by = {(ln["frame"], ln["setting"]): ln for ln in lines}
    frames = list(dict.fromkeys(ln["frame"] for ln in lines))
    head = f"{'frame':<12}" + "".join(f" | {s + ': specks %  comps  purity  bF':<36}"
                                      for s in SETTINGS)
    out = [head, "-" * len(head)]
    for f in frames:
        cells = []
        for s in SETTINGS:
            ln = by[(f, s)]
            cells.append(f" | {ln['specks_pct']:>{len(s) + 10}.2f} {ln['components']:>6d} "
                         f"{ln['purity']:>7.3f} {ln['boundary_f']:>5.2f}")
        out.append(f"{f:<12}" + "".join(f"{c:<39}" for c in cells))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--nyu-dir", default=str(DEFAULT_NYU), help="the nyuv2_labeled folder")
    p.add_argument("--report-seeds", default="1",
                   help="synthetic rooms reported in the table (not used by the choice)")
    p.add_argument("--val-seeds", default="201,202,203,204",
                   help="synthetic validation rooms of the temperature choice")
    p.add_argument("--solver", default="icm", help="icm or expansion")
    p.add_argument("--no-choice", action="store_true",
                   help="only the table (skip the temperature choice)")
    p.add_argument("--json", help="also write every number to this JSON file")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    t0 = time.perf_counter()
    base = LabelConfig(solver=args.solver)
    real = nyu_frames(args.nyu_dir)
    report = synth_frames(_ints(args.report_seeds))
    lines = quality_table(real + report, settings(base))
    print(f"Segments at beta 0, the paper preset and the defaults (T = {DEFAULT_TEMPERATURE:g}), "
          f"{args.solver}:\n")
    print(_table(lines))
    result = {"solver": args.solver, "default_temperature": DEFAULT_TEMPERATURE,
              "table": lines}
    if not args.no_choice:
        val = synth_frames(_ints(args.val_seeds))
        t_all, folds, grid_lines = leave_one_out(real, val, base, TEMPERATURE_GRID)
        print(f"\nTemperature choice (grid {', '.join(f'{t:g}' for t in TEMPERATURE_GRID)}; "
              f"smallest with specks < {MAX_SPECKS_PCT:g} % everywhere and purity >= beta 0 "
              "on every NYU frame):")
        print(f"{'held out':<12} {'T chosen':>8} {'specks %':>9} {'comps':>6} {'purity':>7} "
              f"{'beta0':>7} {'bF':>5}  targets")
        for f in folds:
            print(f"{f['held_out']:<12} {f['unary_temperature']:>8g} {f['specks_pct']:>9.2f} "
                  f"{f['components']:>6d} {f['purity']:>7.3f} {f['beta0_purity']:>7.3f} "
                  f"{f['boundary_f']:>5.2f}  {'met' if f['meets'] else 'missed'}")
        print(f"chosen on all {len(real)} NYU frames and {len(val)} synthetic rooms: "
              f"T = {t_all:g} (the default is {DEFAULT_TEMPERATURE:g})")
        result.update({"chosen_temperature": t_all, "folds": folds, "grid": grid_lines})
    print(f"\n{(time.perf_counter() - t0):.0f} s")
    if args.json:
        write_text(Path(args.json), json.dumps(_finite(result), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
