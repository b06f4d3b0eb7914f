"""``pcseg bench``: every mode as a whole process, per-stage timings, baselines in the same run.

By default every label mode runs as a whole ``pcseg sequence`` / ``pcseg map`` process on
the 7-Scenes frames (:func:`pcseg.evaluation.speed.process_bench`): per-frame ms, the
first run with an empty kernel cache (on one core, and on all the CPUs where there are
more), peak RSS and single-scale alpha-expansion as the baseline; the table is printed as
markdown. ``--stages`` runs the in-process suite
instead. Every figure is a median over ``--repeats`` runs. In ``--stages``, baselines are
measured in the same process on the same frames, and reported as ratios:

- Open3D's legacy ``estimate_normals`` (KD-tree, 30 neighbours) vs the organized normal map;
- single-scale alpha-expansion vs multi-scale ICM and multi-scale expansion (time, energy);
- pydensecrf2 (dense CRF) when it is installed.

The ``--stages`` measurements are :func:`pcseg.evaluation.speed.run_bench`, on the frames
of the project checkout (``data_samples/``); this module parses the command line, fixes
the thread counts, prints the table and writes the JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from pcseg.apps import common
from pcseg.errors import EXIT_OK, InputError

EXAMPLES = """\
  pcseg bench                          # every mode as a whole process, one core, markdown
  pcseg bench --quick                  # 15 frames, one run each
  pcseg bench --stages                 # the in-process stage suite + out/bench.json
  pcseg bench --stages --threads 2 --json out/bench2.json
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg bench`` parser."""
    p = common.parser("pcseg bench", __doc__.splitlines()[0][len("``pcseg bench``: "):],
                      EXAMPLES)
    p.add_argument("--stages", action="store_true",
                   help="the in-process suite: per-stage medians, solvers, baselines")
    p.add_argument("--frames", type=int, default=40,
                   help="frames of the long whole-process runs (per frame = (t(n) - t(1)) / "
                        "(n - 1))")
    p.add_argument("--repeats", type=int, default=None,
                   help="runs per measurement (median; default 3 whole-process, 5 --stages)")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for OpenMP, numba and OpenCV (1 = one core)")
    p.add_argument("--quick", action="store_true",
                   help="whole process: 15 frames, 1 run; --stages: 640x480 frames only, "
                        "fewer repeats, no scaling figures")
    p.add_argument("--json", default=None,
                   help="where to write the results (default out/bench.json with --stages)")
    common.add_logging_args(p)
    return p


def _pin_threads(n: int) -> None:
    # Must happen before numpy / Open3D / numba start their thread pools, that is before
    # the library is imported.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)


def run(args: argparse.Namespace) -> int:
    """Measure, print the table and write the JSON; the exit code."""
    repeats = args.repeats if args.repeats is not None else (5 if args.stages else 3)
    if repeats < 1 or args.threads < 1 or args.frames < 2:
        raise InputError(f"--repeats and --threads must be >= 1 and --frames >= 2; got "
                         f"{repeats}, {args.threads}, {args.frames}")
    _pin_threads(args.threads)
    from pcseg.atomic import write_text
    from pcseg.evaluation import speed
    json_path = args.json or ("out/bench.json" if args.stages else None)
    if args.stages:
        results = speed.run_bench(args.threads, repeats, args.quick)
        print(speed.results_table(results))
    else:
        frames, repeats = (min(args.frames, 15), 1) if args.quick else (args.frames, repeats)
        results = speed.process_bench(frames, repeats, args.threads)
        print(speed.process_table(results))
    if json_path:
        write_text(json_path, json.dumps(results, indent=1) + "\n")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``pcseg bench`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg bench", run, args)


if __name__ == "__main__":
    sys.exit(main())
