"""``pcseg batch``: label the frames and sequences of a manifest, resumably, on a process
pool or a Ray cluster."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence

from pcseg import batch, errors
from pcseg.apps import common

EXAMPLES = """\
  # a manifest of sequences and frames on all local cores; rerun it to resume
  pcseg batch jobs.csv --out out/batch

  # jobs.csv
  id,kind,input,color,depth,intrinsics,depth_scale,segments,clique
  kitchen,sequence,data/sevenscenes_redkitchen,,,,,5,warped
  nyu1,frame,,nyu/rgb.png,nyu/depth.png,nyu/intrinsics.json,10000,8,

  # the same as JSON lines, with every item rendering nothing
  pcseg batch jobs.jsonl --out out/batch --set no_render=true
  #   {"id": "kitchen", "input": "data/sevenscenes_redkitchen", "segments": 5}
  #   {"id": "nyu1", "color": "nyu/rgb.png", "depth": "nyu/depth.png",
  #    "intrinsics": "nyu/intrinsics.json", "depth_scale": 10000}

  # on a local Ray cluster of 8 CPUs, or on a running cluster
  pcseg batch jobs.csv --out out/batch --engine ray --workers 8
  pcseg batch jobs.csv --out /shared/out --engine ray --address ray-head:6379

  # run again only the items that failed (after fixing their files)
  pcseg batch jobs.csv --out out/batch --retry-failed

exit status: 0 every item done, 1 some item failed (or was not run), 2 bad manifest or
options, 130 / 143 stopped by Ctrl-C / SIGTERM (items already done stay done: rerun to
resume). Every item has a time limit (--timeout; default 600 s + 60 s per frame).
Results: OUT/results.jsonl (one record per attempt), OUT/items/<id>/ (outputs of done
items), OUT/failed/<id>/log.txt, OUT/report.md.
"""


def build_parser() -> argparse.ArgumentParser:
    p = common.parser(
        "pcseg batch", "Label every item of a manifest (CSV or JSON lines: sequence folders "
        "for pcseg sequence, colour/depth pairs for pcseg label, each with its own options) "
        "in isolated worker processes. Each finished item is recorded in OUT/results.jsonl; "
        "a rerun skips the items done with the same inputs and options. Manifest keys: id, "
        "kind (frame|sequence), input, color, depth, and the long options of pcseg label / "
        "pcseg sequence without the dashes (depth_scale, intrinsics, solver, segments, "
        "levels, clique, max_frames, no_render, ...).", EXAMPLES)
    p.add_argument("manifest", help="manifest: .csv with a header row, or .jsonl")
    p.add_argument("--out", required=True, help="batch output folder")
    p.add_argument("--engine", default="local",
                   help=f"where items run: {', '.join(batch.ENGINES)}")
    p.add_argument("--address", help="address of a running Ray cluster (with --engine ray); "
                   "default: start a local cluster for the run")
    p.add_argument("--workers", type=int,
                   help="items run at once (default: the CPU count, or the cluster's CPUs)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run only the items whose last attempt failed")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="defaults",
                   help="option for every item that does not set it (repeatable), e.g. "
                   "--set segments=3")
    p.add_argument("--hash", default="content", dest="hash_mode",
                   help="what tells a changed input: content (SHA-256 of the files) or stat "
                   "(name, size, modification time)")
    p.add_argument("--timeout", type=float, metavar="SECONDS",
                   help="seconds an item may run before it fails; 0: no limit; unset: "
                   f"{batch.ITEM_TIMEOUT_S:g} s + {batch.ITEM_TIMEOUT_PER_FRAME_S:g} s per "
                   "frame of the item")
    p.add_argument("--memory-limit", type=float, metavar="MIB",
                   help="resident memory (MiB) an item process may use before it fails")
    p.add_argument("--threads", type=int,
                   help="threads per item (default: CPUs / workers; 1 on a cluster)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    common.add_logging_args(p)
    return p


def run(args: argparse.Namespace) -> int:
    from pcseg.errors import check_choice
    check_choice("engine", args.engine, batch.ENGINES)
    check_choice("hash mode", args.hash_mode, batch.HASH_MODES)
    items = batch.read_manifest(args.manifest, defaults=batch.parse_defaults(args.defaults))
    result = batch.run_batch(items, args.out, engine=args.engine, workers=args.workers,
                             address=args.address, retry_failed=args.retry_failed,
                             hash_mode=args.hash_mode, timeout_s=args.timeout,
                             memory_limit_mb=args.memory_limit, threads=args.threads,
                             progress=not args.no_progress)
    print(batch.format_table(result.rows()))
    c = result.counts
    print(f"\n{len(result.items)} items: {c['done']} done, {c['failed']} failed, "
          f"{c['pending']} pending; {len(result.ran)} run in {result.wall_s:.1f} s "
          f"({result.items_per_minute:.1f} items/min); report: {result.out / batch.REPORT}")
    sys.stdout.flush()
    return result.exit_status


def _terminate(signum: int, frame: object) -> None:
    raise errors.Interrupted(signum)


def _run_stoppable(args: argparse.Namespace) -> int:
    """:func:`run`, a signal ending it with one line and 128 + the signal number."""
    try:
        return run(args)
    except (KeyboardInterrupt, errors.Interrupted) as exc:
        num = getattr(exc, "signal_number", signal.SIGINT)
        how = "interrupted" if num == signal.SIGINT else f"stopped by {signal.Signals(num).name}"
        print(f"pcseg batch: {how}; the items already done stay done (rerun to resume)",
              file=sys.stderr)
        return 128 + num


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    signal.signal(signal.SIGTERM, _terminate)
    return common.run("pcseg batch", _run_stoppable, args)


if __name__ == "__main__":
    sys.exit(main())
