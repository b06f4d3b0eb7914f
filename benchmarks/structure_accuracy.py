"""Structure labels (floor / ceiling / wall / other) against ground truth: NYU and synthetic.

The NYU 13-class label maps of the labeled frames in ``../shared/data/nyuv2_labeled`` are
mapped to structure classes: 5 floor, 3 ceiling, 12 wall, 0 unlabeled (ignored),
everything else other. Frame 0002 has no colour image anywhere; it is run on a uniform
grey image (geometry alone) and reported apart. ``--synth N`` adds N furnished rooms of
:mod:`pcseg.synth` (320x240, Kinect-like noise, exact classes).

Strict accuracy: walls of any direction count as wall; a pixel with depth and a
ground-truth class but no label counts as wrong; pixels without depth are not scored.
Wall IoU and floor IoU are reported per frame.

``--loo`` also chooses the structure parameters by leave-one-frame-out: for each NYU frame,
the grid point with the best mean accuracy over the *other* NYU frames and the synthetic
rooms (ties go to the library defaults), then reports that frame's accuracy with it.
``--ablation`` turns each wall/ceiling rule off in turn (the previous behaviour).

    .venv/bin/python benchmarks/structure_accuracy.py --synth 6
    .venv/bin/python benchmarks/structure_accuracy.py --synth 3 --loo --ablation --json
"""

import argparse
import itertools
import json
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from pcseg.cloud.gravity import estimate_gravity
from pcseg.evaluation.metrics import per_class_iou, pixel_accuracy
from pcseg.io import Frame, Intrinsics, load_frame
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.frame import frame_inputs
from pcseg.structure import StructureParams, structure_model, wall_floor_check

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "nyuv2_labeled"
NYU_640 = Intrinsics(640, 480, 518.8579, 519.4696, 325.5824, 253.7362)
NYU_320 = Intrinsics(320, 240, 266.08, 266.40, 162.62, 126.80)
# frame: (colour or None, depth, depth units per metre, intrinsics, 13-class labels)
FRAMES = {
    "0001": ("rgb.png", "depth_filled.png", 10000.0, NYU_640, "label13.png"),
    "0009": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, NYU_320,
             "label13_320x240.png"),
    "0175": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, NYU_320,
             "label13_320x240.png"),
}
DEPTH_ONLY = {"0002": (None, "depth_filled.png", 10000.0, NYU_640, "label13.png")}
CLASSES = {1: "floor", 2: "ceiling", 3: "wall", 4: "other"}

# Options of pcseg.structure.walls.find_walls in the grids (the rest are StructureParams).
WALL_OPTIONS = ("reference_share", "min_plane_share", "recess_max_m", "top_min_share",
                "crossing_share", "furniture_top_m", "behind_min_area_m2", "peak_dip")
LOO_GRID = {
    "color_weight": [1.0, 2.0],
    "other_cost": [4.5, 6.0],
    "plane_sigma_per_m2": [0.001, 0.003],
    "recess_max_m": [0.0, 0.3],
    "top_min_share": [0.03, 1.0],
}
# Each rule off in turn: the values that restore the behaviour before it.
ABLATION = {
    "previous defaults (all rules off)": dict(
        reference_share=1 / 3, min_plane_share=0.1, recess_max_m=0.0, top_min_share=1.0,
        crossing_share=1.0, furniture_top_m=0.0, behind_min_area_m2=1.0, peak_dip=0.0,
        wall_back_margin_m=1e9, ceiling_max_tilt_deg=90.0, plane_sigma_per_m2=0.003,
        other_cost=4.5, color_weight=1.0, floor_color_cap=12.0, skirting_m=0.0,
        picture_cost=0.0),
    "reference = farthest with 1/3 of the best area": dict(reference_share=1 / 3,
                                                          min_plane_share=0.1),
    "no recess rule": dict(recess_max_m=0.0),
    "no proud-stretch (cut off by the view) rule": dict(top_min_share=1.0),
    "no crossing-wall (furniture front) rule": dict(crossing_share=1.0),
    "no furniture-top (low chest side) rule": dict(furniture_top_m=0.0),
    "no small-plane-behind (wall past a front) rule": dict(behind_min_area_m2=1.0),
    "no valley rule (a weak peak near a strong one is its flank)": dict(peak_dip=0.0),
    "no back margin (recesses are wall)": dict(wall_back_margin_m=1e9),
    "ceiling on any tilt": dict(ceiling_max_tilt_deg=90.0),
    "plane noise 0.003 z^2": dict(plane_sigma_per_m2=0.003),
    "colour weight 1, other cost 4.5": dict(color_weight=1.0, other_cost=4.5),
    "floor colour cap 12 (as the others)": dict(floor_color_cap=12.0),
    "no skirting rule (wall colour cap 12 at floor)": dict(skirting_m=0.0),
    "no picture rule (pictures on a wall are wall)": dict(picture_cost=0.0),
}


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
    gt = nyu13_to_structure(cv2.imread(str(folder / labels), cv2.IMREAD_UNCHANGED))
    if color is None:  # depth only: geometry alone, on a uniform grey image
        f = load_frame(folder / labels, folder / depth, intr, depth_scale=scale)
        frame = Frame(np.full(f.color.shape, 128, np.uint8), f.depth_m, intr,
                      name=folder.name)
    else:
        frame = load_frame(folder / color, folder / depth, intr, depth_scale=scale)
    return frame, gt


def synth_frame(seed):
    from pcseg import synth
    sf = next(iter(synth.make_sequence(seed, 1, 320, 240, noise=True)))
    return sf.frame, sf.classes.astype(np.int32)  # 0 unlabeled, 1 floor, 2 ceiling, ...


class Case:
    """One frame with its ground truth, features and gravity (computed once)."""

    def __init__(self, name, frame, gt, config):
        self.name, self.frame, self.config = name, frame, config
        t0 = time.perf_counter()
        self.inputs = frame_inputs(frame, config)
        self.gravity = estimate_gravity(self.inputs.features)
        self.prep_s = time.perf_counter() - t0
        # Strict: every pixel with depth and a ground-truth class counts, labeled or not;
        # pixels without depth are not scored (nothing can label them).
        self.gt = np.where(frame.depth_m > 0, gt, 0)

    def run(self, values=None, max_walls=4, check=False):
        values = dict(values or {})
        walls = {k: values.pop(k) for k in list(values) if k in WALL_OPTIONS}
        t0 = time.perf_counter()
        model = structure_model(self.inputs.features, self.gravity, max_walls=max_walls,
                                params=StructureParams(**values), **walls)
        result = label_frame(self.frame, self.config, model=model, inputs=self.inputs)
        seconds = self.prep_s + time.perf_counter() - t0
        pred = result.model.class_prediction(result.labels)
        iou = per_class_iou(pred, self.gt)
        row = {"size": f"{self.frame.shape[1]}x{self.frame.shape[0]}",
               "accuracy": pixel_accuracy(pred, self.gt),
               "iou": {CLASSES[c]: v for c, v in iou.items() if c in CLASSES},
               "unlabeled_with_depth": int(((result.labels < 0) & (self.gt > 0)).sum()),
               "walls": len(result.model.walls), "gravity": self.gravity.method,
               "seconds": seconds}
        if check:
            c = wall_floor_check(result.labels, result.names, result.cloud, self.gravity)
            row.update(check=c["pass"], check_failures=c["failures"])
        return row


def grid_points(grid):
    keys = list(grid)
    return [dict(zip(keys, vals)) for vals in itertools.product(*grid.values())]


def default_values(keys):
    """The library defaults of the grid's keys (the tie-break of the selection)."""
    import inspect

    from pcseg.structure.walls import find_walls
    params = StructureParams().__dict__
    sig = inspect.signature(find_walls).parameters
    return {k: (sig[k].default if k in WALL_OPTIONS else params[k]) for k in keys}


def leave_one_out(cases, synth, max_walls):
    """{held-out frame: {"values", "train_mean", "accuracy"}} over LOO_GRID."""
    points = grid_points(LOO_GRID)
    defaults = default_values(LOO_GRID)
    acc = {}
    for i, values in enumerate(points):
        acc[i] = {c.name: c.run(values, max_walls)["accuracy"] for c in cases + synth}
    out = {}
    for held in cases:
        train = [c.name for c in cases + synth if c.name != held.name]

        def score(i, train=train):
            # Ties (a rule with no effect on the training frames) go to the defaults.
            return (round(float(np.mean([acc[i][n] for n in train])), 4),
                    points[i] == defaults)
        best = max(range(len(points)), key=score)
        out[held.name] = {"values": points[best], "train_mean": score(best)[0],
                          "accuracy": acc[best][held.name],
                          "accuracy_at_defaults": acc[points.index(defaults)][held.name]
                          if defaults in points else None}
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=str(DATA), help="nyuv2_labeled folder")
    p.add_argument("--frames", nargs="*", default=list(FRAMES), help="frame folders")
    p.add_argument("--solver", default="icm", help="icm or expansion")
    p.add_argument("--max-walls", type=int, default=4)
    p.add_argument("--synth", type=int, default=0, metavar="N",
                   help="also evaluate N synthetic rooms (pcseg.synth seeds 0..N-1)")
    p.add_argument("--synth-first", type=int, default=0, metavar="S",
                   help="first synthetic seed (validation rooms: e.g. --synth 16 "
                        "--synth-first 8 for seeds 8-23; the reported rooms are 0-7)")
    p.add_argument("--loo", action="store_true",
                   help="choose the parameters leave-one-frame-out and report held out")
    p.add_argument("--ablation", action="store_true", help="each rule off in turn")
    p.add_argument("--json", action="store_true", help="also print the numbers as JSON")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    config = LabelConfig(solver=args.solver)
    for name in args.frames:
        if name not in FRAMES:
            p.error(f"unknown frame {name!r}; valid choices: {', '.join(FRAMES)}")
    cases = [Case(n, *nyu_frame(Path(args.data) / n, FRAMES[n]), config) for n in args.frames]
    extra = [Case(n, *nyu_frame(Path(args.data) / n, s), config) for n, s in DEPTH_ONLY.items()
             if (Path(args.data) / n).is_dir()]
    seeds = range(args.synth_first, args.synth_first + args.synth)
    synth = [Case(f"syn{s}", *synth_frame(s), config) for s in seeds]
    rows = {c.name: c.run(max_walls=args.max_walls, check=True) for c in cases + extra + synth}
    print(f"strict structure accuracy vs ground truth floor/ceiling/wall/other (NYU13 "
          f"mapped; solver {args.solver}; library defaults)")
    header = (f"{'frame':<6} {'size':>8} {'acc':>6} "
              + " ".join(f"{c:>8}" for c in CLASSES.values())
              + f" {'nolabel':>7} {'walls':>5} {'check':>6} {'s':>5}  gravity")
    print(header)
    print("-" * len(header))
    for name, r in rows.items():
        ious = " ".join(f"{r['iou'].get(c, float('nan')):8.3f}" for c in CLASSES.values())
        tag = " (grey colour)" if name in DEPTH_ONLY else ""
        print(f"{name:<6} {r['size']:>8} {r['accuracy']:6.3f} {ious} "
              f"{r['unlabeled_with_depth']:>7} {r['walls']:>5} "
              f"{'pass' if r['check'] else 'FAIL':>6} {r['seconds']:5.1f}  {r['gravity']}{tag}")
    for label, names in (("NYU", [c.name for c in cases]), ("synth", [c.name for c in synth])):
        if names:
            a = [rows[n]["accuracy"] for n in names]
            print(f"{'mean':<6} {label:>8} {float(np.mean(a)):6.3f}   (min {min(a):.3f})")
    report = {"defaults": rows}
    if args.ablation:
        print("\nablation: accuracy with one rule off (its previous behaviour)")
        names = [c.name for c in cases + synth]
        print(f"{'':<48} " + " ".join(f"{n:>6}" for n in names))
        report["ablation"] = {}
        for label, values in ABLATION.items():
            acc = {c.name: c.run(values, args.max_walls)["accuracy"] for c in cases + synth}
            report["ablation"][label] = acc
            print(f"{label:<48} " + " ".join(f"{acc[n]:6.3f}" for n in names))
    if args.loo:
        print(f"\nleave-one-frame-out over {len(grid_points(LOO_GRID))} grid points "
              f"({', '.join(LOO_GRID)}); selected on the other NYU frames + {len(synth)} "
              "synthetic rooms")
        loo = leave_one_out(cases, synth, args.max_walls)
        report["loo"] = loo
        for name, r in loo.items():
            print(f"{name:<6} held-out acc {r['accuracy']:.3f} (defaults "
                  f"{r['accuracy_at_defaults']:.3f}; train mean {r['train_mean']:.3f}) "
                  f"with {r['values']}")
    if args.json:
        print(json.dumps(report, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
