"""Temporal consistency and memory of sequence labeling.

For each clique mode (none, same-pixel, warped) label a sequence and report the flicker
(fraction of pixels whose label differs from the warped previous label), the median time
per frame and resident memory at the first, middle and last frame.

    .venv/bin/python benchmarks/sequence_flicker.py ../shared/data/sevenscenes_redkitchen
    .venv/bin/python benchmarks/sequence_flicker.py PATH --modes warped --max-frames 211
"""

import argparse
import itertools
import json
import logging
import sys
import time

import numpy as np

from pcseg.io import open_sequence
from pcseg.pipeline import LabelConfig, label_sequence, summarize_flicker
from pcseg.pipeline.jobs import rss_mb
from pcseg.temporal import CLIQUE_MODES


def run(path, mode, max_frames, solver):
    seq = open_sequence(path)
    fl, ms, rss = [], [], []
    t0 = time.perf_counter()
    frames = itertools.islice(iter(seq), max_frames)
    for step in label_sequence(frames, LabelConfig(solver=solver), mode):
        fl.append(step.flicker)
        ms.append(step.ms)
        rss.append(rss_mb())
    return {"mode": mode, "frames": len(ms), "flicker": summarize_flicker(fl),
            "ms_per_frame_median": float(np.median(ms[1:] if len(ms) > 1 else ms)),
            "rss_mb": {"first": rss[0], "middle": rss[len(rss) // 2], "last": rss[-1],
                       "peak": max(rss)},
            "total_s": time.perf_counter() - t0}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("path")
    p.add_argument("--modes", default=",".join(reversed(CLIQUE_MODES)))
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--solver", default="icm")
    p.add_argument("--json", help="also write the rows here")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    rows = [run(args.path, m, args.max_frames, args.solver) for m in args.modes.split(",")]
    print(f"{'mode':<11} {'frames':>6} {'flicker mean':>12} {'median':>8} {'ms/frame':>9} "
          f"{'RSS first/mid/last/peak MiB':>28}")
    for r in rows:
        f, m = r["flicker"], r["rss_mb"]
        print(f"{r['mode']:<11} {r['frames']:>6} {f['mean']:>12.4f} {f['median']:>8.4f} "
              f"{r['ms_per_frame_median']:>9.0f} "
              f"{m['first']:>7.0f}/{m['middle']:.0f}/{m['last']:.0f}/{m['peak']:.0f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
