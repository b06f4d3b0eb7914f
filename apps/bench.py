"""``pcseg bench``: per-stage timings, energies, baselines measured in the same run.

Every figure is a median over ``--repeats`` runs. Baselines are measured in the same
process on the same frames, and reported as ratios:

- Open3D's legacy ``estimate_normals`` (KD-tree, 30 neighbours) vs the organized normal map;
- single-scale alpha-expansion vs multi-scale ICM and multi-scale expansion (time, energy);
- pydensecrf2 (dense CRF) when it is installed.

The measurements are :func:`pcseg.evaluation.speed.run_bench`, on the frames of the
project checkout (``data_samples/``); this module parses the command line, fixes the
thread counts, prints the table and writes the JSON.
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
  pcseg bench                          # the full suite, one thread, table + out/bench.json
  pcseg bench --quick                  # 640x480 frames only, 3 repeats
  pcseg bench --threads 2 --json out/bench2.json
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg bench`` parser."""
    p = common.parser("pcseg bench", __doc__.splitlines()[0][len("``pcseg bench``: "):],
                      EXAMPLES)
    p.add_argument("--repeats", type=int, default=5, help="runs per measurement (median)")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for OpenMP, numba and OpenCV (1 = one core)")
    p.add_argument("--quick", action="store_true",
                   help="640x480 frames only, fewer repeats, no scaling figures")
    p.add_argument("--json", default="out/bench.json", help="where to write the results")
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
    if args.repeats < 1 or args.threads < 1:
        raise InputError("--repeats and --threads must be >= 1")
    _pin_threads(args.threads)
    from pcseg.atomic import write_text
    from pcseg.evaluation import speed
    results = speed.run_bench(args.threads, args.repeats, args.quick)
    print(speed.results_table(results))
    write_text(args.json, json.dumps(results, indent=1) + "\n")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``pcseg bench`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg bench", run, args)


if __name__ == "__main__":
    sys.exit(main())
