"""Leave-one-frame-out: does a trained class model beat the baselines on unseen NYU frames?

For every labeled NYU frame with colour in ``../shared/data/nyuv2_labeled`` (0001 at
640x480; 0009 and 0175 at 320x240; 0002 has no colour and is left out), a model is trained
on the other frames and scored on the held-out one, beside baselines on the same frame:

- ``forest+crf``: the random forest of :func:`pcseg.evaluation.training.train_forest`
  (colour + gravity-aware geometry), labeled with ``pcseg.pipeline.label_frame`` at the
  default configuration (the CRF's solve over ``-log p`` unaries);
- ``forest``: the same forest's per-pixel argmax (no CRF);
- ``gaussian+crf``: the per-class Gaussians of :func:`pcseg.evaluation.training.train`
  (Lab + camera normals, 3 per class), labeled at the defaults (the model before issue 13);
- ``most-frequent``: the most frequent class of the training frames, everywhere;
- ``structure``: the untrained structure mode (floor / ceiling / wall-N / other) mapped to
  NYU floor / ceiling / wall, ``other`` counted as wrong (``strict``);
- ``structure-fair``: the same labeling with ``other`` mapped to the most frequent
  non-structure class of the training frames (the best a single class can do for it);
- ``structure+forest``: the same labeling with each ``other`` pixel given the forest's most
  probable class that is not floor, ceiling or wall (a fusion of the two, not a pcseg mode).

Scores on the held-out frame's pixels with depth and a ground-truth label: pixel accuracy
(a pixel with depth but no prediction is wrong) and mean IoU over the 13 classes that
occur in the ground truth or the prediction. Prints a table; ``--json`` writes the numbers.

    .venv/bin/python benchmarks/training_loo.py
    .venv/bin/python benchmarks/training_loo.py --trees 40 --json out/training_loo.json
"""

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from pcseg.evaluation.training import (
    NYU13_NAMES,
    class_ids,
    load_labeled_frame,
    train,
    train_forest,
)
from pcseg.io import Intrinsics
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.frame import frame_inputs
from pcseg.pipeline.modes import mode_model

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
STRUCTURE_TO_NYU = {"floor": 5, "ceiling": 3, "wall": 12}
METHODS = ("forest+crf", "forest", "gaussian+crf", "most-frequent", "structure",
           "structure-fair", "structure+forest")


def load(data, name):
    color, depth, scale, intr, labels = FRAMES[name]
    folder = Path(data) / name
    return load_labeled_frame(folder / color, folder / depth, folder / labels, "nyu13", intr,
                              depth_scale=scale, name=name)


def scores(pred, gt, has_depth):
    """Pixel accuracy and mean IoU over the 13 classes on labeled pixels with depth."""
    m = has_depth & (gt > 0)
    p, g = pred[m], gt[m]
    ious = {}
    for c in range(1, len(NYU13_NAMES)):
        union = np.count_nonzero((p == c) | (g == c))
        if union:
            ious[NYU13_NAMES[c]] = np.count_nonzero((p == c) & (g == c)) / union
    return {"pixel_accuracy": float(np.mean(p == g)), "mean_iou": float(np.mean(list(
        ious.values()))), "iou": ious, "pixels": int(m.sum())}


def structure_classes(result, other_id):
    """Structure labels -> NYU ids (walls of every direction are wall; other -> other_id)."""
    labels, names = result.output_labels()
    lut = np.array([next((v for k, v in STRUCTURE_TO_NYU.items() if n.startswith(k)),
                         other_id) for n in names] + [-1], dtype=np.int32)
    return lut[np.where(labels >= 0, labels, len(names))]


def held_out(data, test, others, args, config):
    t0 = time.perf_counter()
    forest, _ = train_forest((load(data, n) for n in others), "nyu13", trees=args.trees,
                             max_depth=args.max_depth, min_samples_leaf=args.min_leaf,
                             pixels_per_frame=args.pixels, seed=args.seed)
    train_s = time.perf_counter() - t0
    lf = load(data, test)
    gt = lf.labels
    has_depth = lf.frame.depth_m > 0
    out = {"train_s": train_s, "train_frames": list(others)}

    inputs = frame_inputs(lf.frame, config)
    t0 = time.perf_counter()
    res = label_frame(lf.frame, config, model=forest, inputs=inputs)
    out["label_s"] = time.perf_counter() - t0
    out["forest+crf"] = scores(class_ids(res.labels, forest), gt, has_depth)
    p = forest.probabilities(inputs.features)
    ids = np.asarray(forest.ids, np.int32)[p.argmax(axis=2)]
    out["forest"] = scores(np.where(inputs.features.valid, ids, -1), gt, has_depth)

    gauss, _ = train((load(data, n) for n in others), "nyu13", components=3, seed=args.seed)
    res_g = label_frame(lf.frame, config, model=gauss, inputs=inputs)
    out["gaussian+crf"] = scores(class_ids(res_g.labels, gauss), gt, has_depth)

    counts = np.zeros(len(NYU13_NAMES), np.int64)
    for n in others:
        o = load(data, n)
        counts += np.bincount(o.labels[(o.labels > 0) & (o.frame.depth_m > 0)],
                              minlength=len(NYU13_NAMES))
    top = int(counts.argmax())
    out["most-frequent"] = scores(np.full(gt.shape, top), gt, has_depth)
    out["most_frequent_class"] = NYU13_NAMES[top]
    rest = counts.copy()
    rest[[0, *STRUCTURE_TO_NYU.values()]] = 0
    fair = int(rest.argmax())
    out["other_as"] = NYU13_NAMES[fair]

    mode = mode_model(lf.frame, config, "structure")
    res_s = label_frame(lf.frame, config, model=mode.model, inputs=mode.inputs)
    out["structure"] = scores(structure_classes(res_s, -1), gt, has_depth)
    out["structure-fair"] = scores(structure_classes(res_s, fair), gt, has_depth)
    rest_cls = [i for i, c in enumerate(forest.ids) if c not in STRUCTURE_TO_NYU.values()]
    if rest_cls:
        best_rest = np.asarray(forest.ids, np.int32)[rest_cls][p[..., rest_cls].argmax(axis=2)]
    else:
        best_rest = np.full(gt.shape, fair, np.int32)
    hybrid = structure_classes(res_s, -2)
    out["structure+forest"] = scores(np.where(hybrid == -2, best_rest, hybrid), gt, has_depth)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--trees", type=int, default=40)
    ap.add_argument("--max-depth", type=int, default=16)
    ap.add_argument("--min-leaf", type=int, default=20)
    ap.add_argument("--pixels", type=int, default=20000, help="pixels sampled per frame")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("-v", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.v else logging.WARNING)
    config = LabelConfig()
    names = list(FRAMES)
    rows = {}
    for test in names:
        rows[test] = held_out(args.data, test, [n for n in names if n != test], args, config)
    print(f"leave-one-frame-out over NYU frames {', '.join(names)} (train on the other two)")
    print(f"{'method':16s}" + "".join(f"{n + ' acc':>10s}{n + ' mIoU':>11s}" for n in names)
          + f"{'mean acc':>10s}{'mean mIoU':>11s}")
    summary = {}
    for m in METHODS:
        acc = [rows[n][m]["pixel_accuracy"] for n in names]
        miou = [rows[n][m]["mean_iou"] for n in names]
        summary[m] = {"pixel_accuracy": float(np.mean(acc)), "mean_iou": float(np.mean(miou))}
        print(f"{m:16s}" + "".join(f"{a:10.3f}{i:11.3f}" for a, i in zip(acc, miou))
              + f"{np.mean(acc):10.3f}{np.mean(miou):11.3f}")
    for n in names:
        r = rows[n]
        print(f"{n}: trained on {'+'.join(r['train_frames'])} in {r['train_s']:.1f} s, "
              f"labeled in {r['label_s']:.1f} s; most frequent = {r['most_frequent_class']}, "
              f"structure 'other' -> {r['other_as']} (fair)")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"args": vars(args), "frames": rows,
                                               "mean": summary}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
