"""``pcseg ablation``: the seven rows of the paper's Table I on NYU and synthetic data."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from pcseg.apps import common
from pcseg.atomic import write_text
from pcseg.errors import InputError, check_choice

log = logging.getLogger("pcseg.ablation")

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_NYU = ROOT.parent / "shared" / "data" / "nyuv2_labeled"
DATA_CHOICES = ("nyu", "synth", "both")

EXAMPLES = """\
  # everything (both data sets, paper parameters and tuned smoothing): about 5 minutes
  pcseg ablation --data both --out out/ablation

  # NYU only, paper parameters only, two rows
  pcseg ablation --data nyu --no-tune --rows crf,full --out out/abl_nyu

  # a quick synthetic check
  pcseg ablation --data synth --sequences 1 --frames 3 --width 160 --height 120 \\
      --no-tune --out out/abl_quick
"""


def _floats(text: str, what: str) -> list[float]:
    try:
        vals = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{what} {text!r} is not a comma-separated list of numbers") from None
    if not vals:
        raise InputError(f"{what} is empty; expected numbers such as 1,4,16,64")
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg ablation`` parser."""
    from pcseg.pipeline import LabelConfig
    d = LabelConfig()
    p = common.parser("pcseg ablation", "Run the seven configurations of Table I of Hamedani & "
                      "Harati (2014) -- CRF, multi-scale CRF, Lai (convexity), Guan (plane), "
                      "only frame cliques, only region potential, full -- on the NYU labeled "
                      "frames and/or synthetic sequences, and write per data set a CSV, a "
                      "markdown table and a bar chart, plus ablation.md with all of them.",
                      EXAMPLES)
    g = p.add_argument_group("data")
    g.add_argument("--data", default="both", help="nyu, synth or both")
    g.add_argument("--nyu-dir", default=str(DEFAULT_NYU),
                   help="the nyuv2_labeled folder (frame folders 0001, 0009, 0175)")
    g.add_argument("--sequences", type=int, default=5, help="synthetic sequences")
    g.add_argument("--frames", type=int, default=6, help="frames per synthetic sequence")
    g.add_argument("--first-seed", type=int, default=1, help="seed of the first synthetic sequence")
    g.add_argument("--width", type=int, default=320, help="working width (NYU frames are resized)")
    g.add_argument("--height", type=int, default=240, help="working height")
    g.add_argument("--no-split-walls", action="store_true",
                   help="synthetic ground truth with one wall class instead of one per wall")
    r = p.add_argument_group("rows and parameters")
    r.add_argument("--rows", help="comma-separated subset of: crf, multiscale, lai, guan, "
                   "frame_only, region_only, full (default all)")
    r.add_argument("--solver", default=d.solver, help="icm or expansion")
    r.add_argument("--segments", type=int, default=d.segments, help="unsupervised segments K")
    r.add_argument("--rounds", type=int, default=d.rounds, help="solve / re-estimate rounds")
    r.add_argument("--no-tune", action="store_true",
                   help="only the paper's parameters, no per-row smoothing scale")
    r.add_argument("--scales", default="1,4,16,64,256",
                   help="smoothing scales tried per row (beta, beta2, beta3 multiplied)")
    r.add_argument("--val-sequences", type=int, default=3,
                   help="synthetic validation sequences for the scale choice")
    r.add_argument("--val-frames", type=int, default=4, help="frames per validation sequence")
    r.add_argument("--val-seed", type=int, default=101,
                   help="seed of the first validation sequence (keep apart from --first-seed)")
    p.add_argument("--out", required=True, help="output folder")
    common.add_logging_args(p)
    return p


HEADER = """\
# Table I of Hamedani & Harati (2014), reproduced with pcseg

Seven configurations of the same labeling (`pcseg.pipeline.label_frame`, unsupervised,
{segments} segments, {solver}, {rounds} rounds, {width}x{height}); segments are matched to the
ground-truth classes by the Hungarian algorithm before scoring. H95 / Hmax: per-class 95th
percentile / maximum Hausdorff distance between the predicted and the ground-truth
boundary of each class, averaged over classes (a class never predicted counts as the image
diagonal, see "missed classes"); H95 all: the same between all predicted and all
ground-truth boundaries; lower is better. The paper's numbers are on NYU v1 (30 scenes,
its own re-labeling) in unstated units: compare orderings, not values.
Produced by `pcseg ablation {argv}` in {minutes:.1f} minutes.
"""


def run(args: argparse.Namespace) -> int:
    """Run the ablation and write its outputs; the exit code."""
    t_start = time.perf_counter()
    from pcseg.evaluation import ablation
    from pcseg.pipeline import LabelConfig
    check_choice("data set", args.data, DATA_CHOICES)
    rows = ablation.select_rows(
        [k.strip() for k in args.rows.split(",") if k.strip()] if args.rows else None)
    base = LabelConfig(solver=args.solver, segments=args.segments, rounds=args.rounds)
    grid = _floats(args.scales, "--scales")
    size = (args.width, args.height)
    if min(size) < 16:
        raise InputError(f"working size {size[0]}x{size[1]}; expected at least 16x16")
    datas = ["nyu", "synth"] if args.data == "both" else [args.data]
    split = not args.no_split_walls
    # Read / render all data first: a bad --nyu-dir fails before minutes of work.
    sets = {}
    if "nyu" in datas:
        sets["nyu"] = ablation.nyu_sequences(args.nyu_dir, size)
    if "synth" in datas:
        sets["synth"] = ablation.synth_sequences(args.sequences, args.frames, size,
                                                 args.first_seed, split_walls=split)
    scales, tuning = None, None
    if not args.no_tune:
        if args.val_seed < args.first_seed + args.sequences and args.val_seed + \
                args.val_sequences > args.first_seed and "synth" in datas:
            raise InputError(f"validation seeds {args.val_seed}.. overlap the test seeds "
                             f"{args.first_seed}..{args.first_seed + args.sequences - 1}")
        val = ablation.synth_sequences(args.val_sequences, args.val_frames, size, args.val_seed,
                                       split_walls=split)
        scales, tuning = ablation.tune_scales(val, rows, base, grid)
    results = {}
    for data in datas:
        results[data] = [ablation.run_ablation(sets[data], rows, base, data)]
        if scales is not None:
            results[data].append(ablation.run_ablation(sets[data], rows, base, data, scales,
                                                       setting="tuned"))
    # Everything is computed: only now does anything appear in --out.
    out = Path(args.out)
    titles = {"nyu": f"NYU Depth v2 labeled frames ({', '.join(ablation.NYU_FRAMES)}; "
                     "structure classes floor / ceiling / wall / other)",
              "synth": f"Synthetic sequences ({args.sequences} x {args.frames} consecutive "
                       "frames, pcseg.synth; " + ("every wall its own class)" if split else
                                                   "structure classes)")}
    sections = []
    for data in datas:
        paths = ablation.write_outputs(out, results[data], titles[data], tuning)
        sections.append(ablation.markdown(results[data], titles[data],
                                          tuning if data == datas[-1] else None)
                        + f"\n![{data}]({paths['png'].name})\n")
        log.info("wrote %s", ", ".join(str(p) for p in paths.values()))
    argv = " ".join(args.argv)
    head = HEADER.format(segments=base.segments, solver=base.solver, rounds=base.rounds,
                         width=size[0], height=size[1], argv=argv,
                         minutes=(time.perf_counter() - t_start) / 60)
    write_text(out / "ablation.md", head + "\n" + "\n".join(sections))
    log.info("ablation done in %.1f min", (time.perf_counter() - t_start) / 60)
    return common.EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg ablation`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    common.setup_logging(args)
    return common.run("pcseg ablation", run, args)


if __name__ == "__main__":
    sys.exit(main())
