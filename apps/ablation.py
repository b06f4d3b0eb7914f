"""``pcseg ablation``: the seven rows of the paper's Table I on NYU and synthetic data.

The study is :func:`pcseg.evaluation.ablation.study.run_study`; this module parses the
command line and checks the values of its options.
"""

from __future__ import annotations

import argparse
import sys
import time

from pcseg.apps import common
from pcseg.errors import EXIT_OK, InputError, check_choice

EXAMPLES = """\
  # everything (both data sets; paper preset, defaults and tuned smoothing): about 7 minutes
  pcseg ablation --data both --out out/ablation

  # NYU only, the paper's parameters only (no defaults, no tuning), two rows
  pcseg ablation --data nyu --presets paper --no-tune --rows crf,full --out out/abl_nyu

  # a quick synthetic check
  pcseg ablation --data synth --sequences 1 --frames 3 --width 160 --height 120 \\
      --no-tune --out out/abl_quick
"""


def _floats(text: str, what: str) -> list[float]:
    """A comma-separated list of numbers (an option's value) as floats."""
    try:
        vals = [float(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{what} {text!r} is not a comma-separated list of numbers") from None
    if not vals:
        raise InputError(f"{what} is empty; expected numbers such as 1,4,16,64")
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg ablation`` parser."""
    from pcseg.evaluation.ablation.study import DEFAULT_NYU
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
    common.add_declared(r, "label", ("solver", "segments", "rounds"))
    r.add_argument("--presets", default="paper,default",
                   help="run every row under each of these parameter presets "
                        "(comma-separated: paper, default)")
    r.add_argument("--no-tune", action="store_true",
                   help="only the presets, no per-row smoothing scale")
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


def run(args: argparse.Namespace) -> int:
    """Run the ablation and write its outputs; the exit code."""
    started = time.perf_counter()
    from pcseg.evaluation.ablation import select_rows
    from pcseg.evaluation.ablation.study import DATA_CHOICES, run_study
    from pcseg.pipeline import LabelConfig
    check_choice("data set", args.data, DATA_CHOICES)
    rows = select_rows(
        [k.strip() for k in args.rows.split(",") if k.strip()] if args.rows else None)
    base = LabelConfig(solver=args.solver, segments=args.segments, rounds=args.rounds)
    grid = _floats(args.scales, "--scales")
    presets = [k.strip() for k in str(args.presets).split(",") if k.strip()]
    size = (args.width, args.height)
    if min(size) < 16:
        raise InputError(f"working size {size[0]}x{size[1]}; expected at least 16x16")
    run_study(args.out, rows, base, size, data=args.data, nyu_dir=args.nyu_dir,
              sequences=args.sequences, frames=args.frames, first_seed=args.first_seed,
              split_walls=not args.no_split_walls, scales=None if args.no_tune else grid,
              val_sequences=args.val_sequences, val_frames=args.val_frames,
              val_seed=args.val_seed, argv=args.argv, started=started, presets=presets)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg ablation`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    common.setup_logging(args)
    return common.run("pcseg ablation", run, args)


if __name__ == "__main__":
    sys.exit(main())
