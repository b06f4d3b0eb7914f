"""Throughput of ``pcseg batch``: items per minute on both engines and 1..N workers.

The batch is ``--items`` copies of a sequence folder (default: the shipped 7-Scenes
frames), each its own item, labeled with pcseg's default options without the render
(``--set`` changes them). Every configuration starts from an empty output folder, so the
times include the workers' item processes starting (imports, about 1.5 s each) and, for
Ray, the local cluster starting; "items/min" counts from the first item submitted,
"wall items/min" from the start of the run.

    .venv/bin/python benchmarks/batch_throughput.py
    .venv/bin/python benchmarks/batch_throughput.py --workers 1 2 4 --items 8 --set segments=3
"""

import argparse
import json
import logging
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pcseg import batch  # noqa: E402


def make_batch(src, n, folder):
    """``n`` copies of sequence ``src`` under ``folder`` and their JSON lines manifest."""
    rows = []
    for k in range(n):
        dst = folder / f"seq{k}"
        shutil.copytree(src, dst)
        rows.append({"id": f"seq{k}", "input": str(dst)})
    manifest = folder / "batch.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return manifest


def measure(items, engine, workers, scratch):
    out = Path(tempfile.mkdtemp(prefix=f"{engine}{workers}-", dir=scratch))
    run = batch.run_batch(items, out, engine=engine, workers=workers, progress=False)
    if run.exit_status != 0:
        bad = {i: r.get("error") for i, r in run.records.items() if r["status"] != "done"}
        raise SystemExit(f"{engine} x{workers}: items failed: {bad}")
    frames = sum(r["frames"] for r in run.records.values())
    return {"engine": engine, "workers": workers, "items": len(run.ran), "frames": frames,
            "engine_start_s": run.engine_start_s, "items_s": run.items_s, "wall_s": run.wall_s,
            "items_per_min": run.items_per_minute,
            "wall_items_per_min": 60.0 * len(run.ran) / run.wall_s,
            "frames_per_s": frames / run.items_s}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--input", default=str(ROOT / "data_samples" / "sevenscenes_3"),
                   help="sequence folder copied into the batch")
    p.add_argument("--items", type=int, default=4, help="copies of the sequence")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--engines", nargs="+", default=list(batch.ENGINES))
    p.add_argument("--repeat", type=int, default=1, help="runs per configuration (median)")
    p.add_argument("--set", action="append", default=["no_render=true"], dest="defaults",
                   metavar="KEY=VALUE", help="item option (as pcseg batch --set)")
    p.add_argument("--json", help="also write the rows here")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    engines = list(args.engines)
    if "ray" in engines:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray is not installed: skipping the ray engine", file=sys.stderr)
            engines.remove("ray")

    rows = []
    with tempfile.TemporaryDirectory(prefix="pcseg-batch-bench-") as scratch:
        scratch = Path(scratch)
        manifest = make_batch(Path(args.input), args.items, scratch)
        items = batch.read_manifest(manifest, batch.parse_defaults(args.defaults))
        for engine in engines:
            for workers in args.workers:
                runs = [measure(items, engine, workers, scratch) for _ in range(args.repeat)]
                row = {k: (statistics.median(r[k] for r in runs) if isinstance(runs[0][k], float)
                           else runs[0][k]) for k in runs[0]}
                rows.append(row)
                print(f"  {engine} x{workers}: {row['items_per_min']:.1f} items/min",
                      file=sys.stderr)

    print(f"\n{args.items} x {Path(args.input).name} ({rows[0]['frames'] // args.items} frames "
          f"each), options: {', '.join(args.defaults)}; {os.cpu_count()} CPUs\n")
    head = ("engine", "workers", "engine start s", "items s", "wall s", "items/min",
            "wall items/min", "frames/s")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---:" if h != "engine" else "---" for h in head) + "|")
    for r in rows:
        print(f"| {r['engine']} | {r['workers']} | {r['engine_start_s']:.1f} | "
              f"{r['items_s']:.1f} | {r['wall_s']:.1f} | {r['items_per_min']:.1f} | "
              f"{r['wall_items_per_min']:.1f} | {r['frames_per_s']:.2f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
