"""Structure labels (floor / ceiling / wall / other) against NYU Depth v2 ground truth.

The NYU 13-class label maps of the labeled frames in ``../shared/data/nyuv2_labeled`` are
mapped to structure classes: 5 floor, 3 ceiling, 12 wall, 0 unlabeled (ignored),
everything else other. Walls of any direction count as wall. A pixel with depth but no
label counts as wrong; pixels without depth are not scored. Prints a table (pixel
accuracy, per-class IoU, the wall/floor check) and, with --json, the numbers as JSON.
``--synth N`` adds N furnished rooms of :mod:`pcseg.synth` (320x240, Kinect-like noise,
exact classes) for comparison.

    .venv/bin/python benchmarks/structure_accuracy.py
    .venv/bin/python benchmarks/structure_accuracy.py --data ../shared/data/nyuv2_labeled \\
        --solver expansion --color-weight 0 --synth 6
"""

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from pcseg.evaluation.metrics import per_class_iou, pixel_accuracy
from pcseg.io import Intrinsics, load_frame
from pcseg.pipeline import LabelConfig
from pcseg.structure import StructureParams, label_structure, wall_floor_check

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "nyuv2_labeled"
NYU_640 = Intrinsics(640, 480, 518.8579, 519.4696, 325.5824, 253.7362)
NYU_320 = Intrinsics(320, 240, 266.08, 266.40, 162.62, 126.80)
# frame: (colour, depth, depth units per metre, intrinsics, 13-class labels)
FRAMES = {
    "0001": ("rgb.png", "depth_filled.png", 10000.0, NYU_640, "label13.png"),
    "0009": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, NYU_320,
             "label13_320x240.png"),
    "0175": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, NYU_320,
             "label13_320x240.png"),
}
CLASSES = {1: "floor", 2: "ceiling", 3: "wall", 4: "other"}


def nyu13_to_structure(label13):
    """NYU 13-class ids -> 0 unlabeled, 1 floor, 2 ceiling, 3 wall, 4 other."""
    out = np.full(label13.shape, 4, np.int32)
    out[label13 == 0] = 0
    out[label13 == 5] = 1
    out[label13 == 3] = 2
    out[label13 == 12] = 3
    return out


def nyu_frame(folder, spec):
    color, depth, scale, intr, labels = spec
    frame = load_frame(folder / color, folder / depth, intr, depth_scale=scale)
    return frame, nyu13_to_structure(cv2.imread(str(folder / labels), cv2.IMREAD_UNCHANGED))


def synth_frame(seed):
    from pcseg import synth
    sf = next(iter(synth.make_sequence(seed, 1, 320, 240, noise=True)))
    return sf.frame, sf.classes.astype(np.int32)  # 0 unlabeled, 1 floor, 2 ceiling, ...


def run_frame(frame, gt, config, params, max_walls):
    t0 = time.perf_counter()
    result, gravity = label_structure(frame, config, max_walls=max_walls, params=params)
    seconds = time.perf_counter() - t0
    pred = result.model.structure_class(result.labels).astype(np.int32)
    pred[result.labels < 0] = -1
    # Strict: every pixel with depth and a ground-truth class counts, labeled or not;
    # pixels without depth are not scored (nothing can label them).
    gt = np.where(frame.depth_m > 0, gt, 0)
    check = wall_floor_check(result.labels, result.names, result.cloud, gravity)
    iou = per_class_iou(pred, gt)
    return {"size": f"{frame.shape[1]}x{frame.shape[0]}",
            "accuracy": pixel_accuracy(pred, gt),
            "iou": {CLASSES[c]: v for c, v in iou.items() if c in CLASSES},
            "walls": len(result.model.walls), "gravity": gravity.method,
            "check": check["pass"], "check_failures": check["failures"],
            "seconds": seconds}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=str(DATA), help="nyuv2_labeled folder")
    p.add_argument("--frames", nargs="*", default=list(FRAMES), help="frame folders")
    p.add_argument("--solver", default="icm", help="icm or expansion")
    p.add_argument("--max-walls", type=int, default=4)
    p.add_argument("--color-weight", type=float, default=StructureParams().color_weight)
    p.add_argument("--synth", type=int, default=0, metavar="N",
                   help="also evaluate N synthetic rooms (pcseg.synth seeds 0..N-1)")
    p.add_argument("--json", action="store_true", help="also print the numbers as JSON")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    config = LabelConfig(solver=args.solver)
    params = StructureParams(color_weight=args.color_weight)
    rows = {}
    for name in args.frames:
        if name not in FRAMES:
            p.error(f"unknown frame {name!r}; valid choices: {', '.join(FRAMES)}")
        rows[name] = run_frame(*nyu_frame(Path(args.data) / name, FRAMES[name]), config,
                               params, args.max_walls)
    for seed in range(args.synth):
        rows[f"syn{seed}"] = run_frame(*synth_frame(seed), config, params, args.max_walls)
    header = (f"{'frame':<6} {'size':>8} {'acc':>6} "
              + " ".join(f"{c:>8}" for c in CLASSES.values())
              + f" {'walls':>5} {'check':>6} {'s':>5}  gravity")
    print(f"structure accuracy vs ground truth floor/ceiling/wall/other (NYU13 mapped; "
          f"solver {args.solver}, colour weight {args.color_weight})")
    print(header)
    print("-" * len(header))
    for name, r in rows.items():
        ious = " ".join(f"{r['iou'].get(c, float('nan')):8.3f}" for c in CLASSES.values())
        print(f"{name:<6} {r['size']:>8} {r['accuracy']:6.3f} {ious} {r['walls']:>5} "
              f"{'pass' if r['check'] else 'FAIL':>6} {r['seconds']:5.1f}  {r['gravity']}")
        for failure in r["check_failures"]:
            print(f"{'':<6} check: {failure}")
    nyu = [r["accuracy"] for n, r in rows.items() if n in FRAMES]
    if nyu:
        print(f"{'mean':<6} {'NYU':>8} {float(np.mean(nyu)):6.3f}")
    syn = [r["accuracy"] for n, r in rows.items() if n not in FRAMES]
    if syn:
        print(f"{'mean':<6} {'synth':>8} {float(np.mean(syn)):6.3f}")
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
