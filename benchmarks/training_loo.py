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
  probable class that is not floor, ceiling or wall (a fusion of the two, not a pcseg mode);
- ``structure+prior+forest``: the same with the labels of ``structure+forest-prior`` below
  (the structure mode with its forest prior) instead of the untrained structure mode's;
  ``structure+prior-fair``: those labels with ``other`` mapped as for ``structure-fair``;
- ``layout-forest+crf`` / ``layout-forest``: a forest over the same features plus the
  structure mode's layout evidence (:data:`pcseg.crf.features.geometry.STRUCTURE_FEATURES`:
  its geometric floor / ceiling / wall costs and the offset in front of the nearest layout
  wall, computed from each frame's own gravity and walls at training and at labeling).

Scores on the held-out frame's pixels with depth and a ground-truth label: pixel accuracy
(a pixel with depth but no prediction is wrong) and mean IoU over the 13 classes that
occur in the ground truth or the prediction.

The structure task (a second table): forests trained with ``nyu13-to-structure`` (floor /
ceiling / wall / other) on the other two frames, scored by strict structure accuracy as
benchmarks/structure_accuracy.py scores the untrained structure mode (wall-N counts as
wall; a pixel with depth and a ground-truth class but no label is wrong), with mean IoU
over the four classes and the wall and floor IoU:

- ``structure``: the untrained structure mode;
- ``s-most-frequent``: the training frames' most frequent structure class everywhere
  (``--task structure`` only);
- ``s-forest+crf``: a structure forest over colour and geometry;
- ``s-layout-forest+crf``: the same with the structure features;
- ``s-layout-forest+synth+crf``: the same, trained also on ``--synth`` furnished rooms of
  :mod:`pcseg.synth` (320x240, Kinect-like noise, exact classes; seeds 1000.., never the
  rooms benchmarks/structure_accuracy.py reports);
- ``structure+forest-prior`` / ``structure+layout-forest-prior``: the untrained structure
  mode with a structure forest (without / with the layout features, trained on the two
  frames and ``--prior-synth`` rooms) as its prior (:class:`pcseg.crf.forest.ForestPrior`:
  its unaries, their spread capped, plus w times the forest's ``-log p``, left off the
  picture rule's pixels or not: ``keep_pictures``), w, the cap and ``keep_pictures``
  chosen inside the fold by an inner leave-one-out over its two training frames and by
  ``--val-synth`` synthetic validation rooms with pictures (seeds 100.., the rooms the
  picture rule was designed on; each inner frame and the rooms count once)
  (:func:`prior_rows`; the held-out frame's scores at every (w, cap, keep) are printed
  beside, choosing nothing); ``structure+prior`` chooses between the two forests the same
  way.

``--task structure`` runs only the structure mode, ``s-layout-forest+synth+crf`` and the
priors (about a third of the time).

Every forest has the same hyperparameters (the options below, not tuned on the held-out
frames). ``--seeds 0,1,2`` repeats everything with other forest and sampling seeds and
prints the mean and range over seeds: on three frames the forests' means move by 0.01-0.03
from seed to seed, so smaller differences are noise. Prints the tables; ``--json`` writes
the numbers.

    .venv/bin/python benchmarks/training_loo.py
    .venv/bin/python benchmarks/training_loo.py --seeds 0,1,2 --synth 6 --json out/loo.json
    .venv/bin/python benchmarks/training_loo.py --task structure --seeds 0,1,2
"""

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from pcseg.evaluation.metrics import per_class_iou, pixel_accuracy
from pcseg.evaluation.training import (
    DEFAULT_FEATURES,
    LAYOUT_FEATURES,
    NYU13_NAMES,
    LabeledFrame,
    class_ids,
    load_labeled_frame,
    read_label_map,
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
           "structure-fair", "structure+forest", "structure+prior+forest",
           "structure+prior-fair", "layout-forest+crf", "layout-forest")
S_METHODS = ("structure", "s-most-frequent", "s-forest+crf", "s-layout-forest+crf",
             "s-layout-forest+synth+crf", "structure+forest-prior",
             "structure+layout-forest-prior", "structure+prior")
#: The structure-prior rows' forests (trained on the frames and the synthetic rooms).
PRIOR_FEATURES = {"structure+forest-prior": DEFAULT_FEATURES,
                  "structure+layout-forest-prior": LAYOUT_FEATURES}
#: Prior weights w, caps (nats; None: none) of the structure unaries' spread and whether
#: the prior is left off the picture rule's pixels (ForestPrior's keep_pictures) tried
#: inside each fold (w 0 without a cap: the structure mode alone). Of equal inner scores
#: the first is chosen, so the order leans to the structure mode alone: w 0 first, then
#: every point with the pictures kept (the prior changes fewer unaries) before those
#: without (equal wherever the rule finds no picture); within each, no cap first and
#: smaller w first.
PRIOR_WEIGHTS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
PRIOR_CAPS = (None, 16.0, 8.0, 4.0)
PRIOR_KEEP = (True, False)
PRIOR_GRID = ((0.0, None, False),) + tuple((w, c, k) for k in PRIOR_KEEP for c in PRIOR_CAPS
                                           for w in PRIOR_WEIGHTS if w > 0)
S_CLASSES = {1: "floor", 2: "ceiling", 3: "wall", 4: "other"}
TO_STRUCTURE = read_label_map("nyu13-to-structure")
SYNTH_TO_STRUCTURE = read_label_map("synth-to-structure")
_CACHE = {}
_MODES = {}


def load(data, name):
    key = (str(data), name)
    if key not in _CACHE:
        color, depth, scale, intr, labels = FRAMES[name]
        folder = Path(data) / name
        _CACHE[key] = load_labeled_frame(folder / color, folder / depth, folder / labels,
                                         "nyu13", intr, depth_scale=scale, name=name)
    return _CACHE[key]


def synth_rooms(n, first_seed=1000, **room_options):
    """``n`` furnished synthetic rooms (structure labels), seeds not used for reporting
    (``room_options`` for :func:`pcseg.synth.make_room`, e.g. ``n_pictures``)."""
    from pcseg import synth
    out = []
    for seed in range(first_seed, first_seed + n):
        sf = next(iter(synth.make_sequence(seed, 1, 320, 240, noise=True, **room_options)))
        frame = dataclasses.replace(sf.frame, name=f"synth-{seed}")
        out.append(LabeledFrame(frame, sf.classes.astype(np.int32), "synth")
                   .merged(SYNTH_TO_STRUCTURE))
    return out


def structure_scores(pred, gt13, has_depth):
    """Strict structure accuracy (as benchmarks/structure_accuracy.py), mean and per-class IoU.

    ``pred`` holds structure class ids (1 floor, 2 ceiling, 3 wall, 4 other), -1 unlabeled."""
    gt = np.where(has_depth, TO_STRUCTURE.apply(gt13), 0)
    iou = {S_CLASSES[c]: v for c, v in per_class_iou(pred, gt).items() if c in S_CLASSES}
    return {"accuracy": pixel_accuracy(pred, gt), "mean_iou": float(np.mean(list(
        iou.values()))), "iou": iou, "pixels": int((gt > 0).sum())}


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


def structure_mode(data, name, config):
    """The untrained structure model of a frame and its inputs (cached: it is not trained)."""
    key = (str(data), name)
    if key not in _MODES:
        _MODES[key] = mode_model(load(data, name).frame, config, "structure")
    return _MODES[key]


def structure_prediction(result):
    """Structure class ids (1 floor .. 4 other) of a structure-mode labeling, -1 unlabeled."""
    return result.model.class_prediction(result.labels)


def prior_scores(data, name, forest, config, grid):
    """Strict structure scores of a frame labeled with a forest prior at each (w, cap,
    keep_pictures)."""
    from pcseg.crf.forest import ForestPrior
    lf = load(data, name)
    mode = structure_mode(data, name, config)
    prior = ForestPrior(mode.model, forest, 0.0)
    out = {}
    for g in grid:
        pred = structure_prediction(label_frame(lf.frame, config, model=prior.with_weight(*g),
                                                inputs=mode.inputs))
        out[g] = structure_scores(pred, lf.labels, lf.frame.depth_m > 0)
        out[g]["_pred"] = pred  # structure classes; dropped before the JSON
    return out


def synth_prior_accuracy(rooms, forest, config, grid):
    """Mean strict structure accuracy over synthetic validation rooms of the structure mode
    with a forest prior at each grid point (the rooms' structure models are cached)."""
    from pcseg.crf.forest import ForestPrior
    acc = {g: [] for g in grid}
    for room in rooms:
        key = ("synth", room.frame.name)
        if key not in _MODES:
            _MODES[key] = mode_model(room.frame, config, "structure")
        mode = _MODES[key]
        gt = np.where(room.frame.depth_m > 0, room.labels, 0)
        prior = ForestPrior(mode.model, forest, 0.0)
        for g in grid:
            r = label_frame(room.frame, config, model=prior.with_weight(*g), inputs=mode.inputs)
            acc[g].append(pixel_accuracy(structure_prediction(r), gt))
    return {g: float(np.mean(v)) for g, v in acc.items()}


def grid_key(g):
    """'w/cap[/k]' of a (w, cap, keep_pictures) triple (JSON keys; /k: pictures kept)."""
    return f"{g[0]:g}/{'none' if g[1] is None else f'{g[1]:g}'}{'/k' if g[2] else ''}"


def prior_rows(data, test, others, args, config, kw):
    """The structure mode with a forest prior, w chosen inside the fold.

    For each feature set of :data:`PRIOR_FEATURES`: inner leave-one-out over the fold's
    training frames (a forest on one of them and the synthetic rooms, the structure mode
    with its prior scored on the other, at every (w, cap, keep_pictures) of
    :data:`PRIOR_GRID`) picks them by mean strict accuracy, each inner frame and the
    ``--val-synth`` validation rooms (scored with the fold's forest) counting once, the
    first in the grid's order within ``--tie`` of the best; the
    forest on both training frames and the synthetic rooms then labels the held-out frame
    with them. ``structure+prior`` picks the feature set too by the same inner score. The
    held-out frame's scores at every grid point are kept (``by_weight``) to show the
    curve; they choose nothing."""
    rows, inner = {}, {}
    for name, feats in PRIOR_FEATURES.items():
        per = []
        for a in others:
            m, _ = train_forest([load(data, n).merged(TO_STRUCTURE) for n in others if n != a]
                                + args.prior_rooms, "structure", features=feats, **kw)
            per.append(prior_scores(data, a, m, config, PRIOR_GRID))
        m, _ = train_forest([load(data, n).merged(TO_STRUCTURE) for n in others]
                            + args.prior_rooms, "structure", features=feats, **kw)
        # Each validation set counts once: the inner NYU frames and, if any, the synthetic
        # validation rooms together (scored with the fold's forest: they are not the
        # held-out frame either).
        val = [{g: p[g]["accuracy"] for g in PRIOR_GRID} for p in per]
        if args.val_rooms:
            val.append(synth_prior_accuracy(args.val_rooms, m, config, PRIOR_GRID))
        inner[name] = {g: float(np.mean([v[g] for v in val])) for g in PRIOR_GRID}
        top = max(inner[name].values())
        # The first of the points within --tie of the best (the grid's order leans to the
        # structure mode alone): differences of a few pixels in 10^5 decide nothing.
        g_best = next(g for g in PRIOR_GRID if inner[name][g] >= top - args.tie)
        test_scores = prior_scores(data, test, m, config, PRIOR_GRID)
        rows[name] = {**test_scores[g_best], "weight": g_best[0], "cap": g_best[1],
                      "keep_pictures": g_best[2],
                      "inner": {grid_key(g): v for g, v in inner[name].items()},
                      "inner_synth": ({grid_key(g): v for g, v in val[-1].items()}
                                      if args.val_rooms else None),
                      "by_weight": {grid_key(g): v["accuracy"] for g, v in test_scores.items()}}
    chosen = {n: inner[n][rows[n]["weight"], rows[n]["cap"], rows[n]["keep_pictures"]]
              for n in PRIOR_FEATURES}
    best = next(n for n in PRIOR_FEATURES if chosen[n] >= max(chosen.values()) - args.tie)
    rows["structure+prior"] = {**rows[best], "features": best}
    return rows


def drop_preds(rows):
    """The rows without their label images (for the JSON)."""
    if isinstance(rows, dict):
        return {k: drop_preds(v) for k, v in rows.items() if k != "_pred"}
    return rows


def held_out(data, test, others, args, config):
    kw = dict(trees=args.trees, max_depth=args.max_depth, min_samples_leaf=args.min_leaf,
              pixels_per_frame=args.pixels, seed=args.seed)
    if args.task == "structure":
        return structure_task(data, test, others, args, config, kw)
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
    layout, _ = train_forest((load(data, n) for n in others), "nyu13", features=LAYOUT_FEATURES,
                             **kw)
    res_l = label_frame(lf.frame, config, model=layout, inputs=inputs)
    out["layout-forest+crf"] = scores(class_ids(res_l.labels, layout), gt, has_depth)
    pl = layout.probabilities(inputs.features)
    ids_l = np.asarray(layout.ids, np.int32)[pl.argmax(axis=2)]
    out["layout-forest"] = scores(np.where(inputs.features.valid, ids_l, -1), gt, has_depth)

    s_pred = structure_prediction(res_s)
    out["s"] = {"structure": structure_scores(s_pred, gt, has_depth)}
    nyu_s = [load(data, n).merged(TO_STRUCTURE) for n in others]
    for name, feats, extra in (("s-forest+crf", DEFAULT_FEATURES, []),
                               ("s-layout-forest+crf", LAYOUT_FEATURES, []),
                               ("s-layout-forest+synth+crf", LAYOUT_FEATURES, args.rooms)):
        if name.endswith("synth+crf") and not extra:
            continue
        m, _ = train_forest(nyu_s + extra, "structure", features=feats, **kw)
        r = label_frame(lf.frame, config, model=m, inputs=inputs)
        out["s"][name] = structure_scores(class_ids(r.labels, m), gt, has_depth)
    out["s"].update(prior_rows(data, test, others, args, config, kw))
    rest_cls = [i for i, c in enumerate(forest.ids) if c not in STRUCTURE_TO_NYU.values()]
    if rest_cls:
        best_rest = np.asarray(forest.ids, np.int32)[rest_cls][p[..., rest_cls].argmax(axis=2)]
    else:
        best_rest = np.full(gt.shape, fair, np.int32)
    hybrid = structure_classes(res_s, -2)
    out["structure+forest"] = scores(np.where(hybrid == -2, best_rest, hybrid), gt, has_depth)
    # The same with the structure labels of the structure mode with its forest prior (w and
    # cap chosen in the fold): floor / ceiling / wall from it, other from the 13-class forest.
    sp = out["s"]["structure+forest-prior"]["_pred"]
    lut = np.array([-1, STRUCTURE_TO_NYU["floor"], STRUCTURE_TO_NYU["ceiling"],
                    STRUCTURE_TO_NYU["wall"], -2], np.int32)
    hp = np.where(sp >= 0, lut[np.maximum(sp, 0)], -1)
    out["structure+prior+forest"] = scores(np.where(hp == -2, best_rest, hp), gt, has_depth)
    out["structure+prior-fair"] = scores(np.where(hp == -2, fair, hp), gt, has_depth)
    return out


def structure_most_frequent(data, gt13, has_depth, others):
    """The most frequent structure class of the training frames (pixels with depth),
    everywhere: the structure task's trivial baseline."""
    counts = np.zeros(len(S_CLASSES) + 1, np.int64)
    for n in others:
        o = load(data, n)
        s = TO_STRUCTURE.apply(o.labels)[o.frame.depth_m > 0]
        counts += np.bincount(s[s > 0], minlength=len(counts))
    top = int(counts.argmax())
    return {**structure_scores(np.full(gt13.shape, top, np.int32), gt13, has_depth),
            "class": S_CLASSES[top]}


def structure_task(data, test, others, args, config, kw):
    """Only the structure task's rows (``--task structure``)."""
    lf = load(data, test)
    gt, has_depth = lf.labels, lf.frame.depth_m > 0
    mode = structure_mode(data, test, config)
    res_s = label_frame(lf.frame, config, model=mode.model, inputs=mode.inputs)
    s_pred = structure_prediction(res_s)
    out = {"train_frames": list(others), "s": {"structure": structure_scores(s_pred, gt,
                                                                            has_depth)}}
    out["s"]["s-most-frequent"] = structure_most_frequent(data, gt, has_depth, others)
    t0 = time.perf_counter()
    if args.rooms:
        m, _ = train_forest([load(data, n).merged(TO_STRUCTURE) for n in others] + args.rooms,
                            "structure", features=LAYOUT_FEATURES, **kw)
        r = label_frame(lf.frame, config, model=m, inputs=mode.inputs)
        out["s"]["s-layout-forest+synth+crf"] = structure_scores(class_ids(r.labels, m), gt,
                                                                 has_depth)
    out["s"].update(prior_rows(data, test, others, args, config, kw))
    out["train_s"] = time.perf_counter() - t0
    return out


def report(rows, names):
    """Print both tables for one seed's folds; return the mean over frames per method."""
    summary = {}
    if all(m in rows[n] for n in names for m in METHODS):
        print(f"{'method':24s}" + "".join(f"{n + ' acc':>10s}{n + ' mIoU':>11s}" for n in names)
              + f"{'mean acc':>10s}{'mean mIoU':>11s}")
        for m in METHODS:
            acc = [rows[n][m]["pixel_accuracy"] for n in names]
            miou = [rows[n][m]["mean_iou"] for n in names]
            summary[m] = {"accuracy": float(np.mean(acc)), "mean_iou": float(np.mean(miou))}
            print(f"{m:24s}" + "".join(f"{a:10.3f}{i:11.3f}" for a, i in zip(acc, miou))
                  + f"{np.mean(acc):10.3f}{np.mean(miou):11.3f}")
        print()
    print("structure task (floor / ceiling / wall / other), strict accuracy, mean / wall / "
          "floor IoU")
    print(f"{'method':30s}" + "".join(f"{n + ' acc':>10s}{'mIoU':>6s}{'wall':>6s}{'floor':>6s}"
                                      for n in names) + f"{'mean acc':>10s}{'mIoU':>6s}")
    for m in S_METHODS:
        if any(m not in rows[n]["s"] for n in names):
            continue
        rs = [rows[n]["s"][m] for n in names]
        summary["s:" + m] = {"accuracy": float(np.mean([r["accuracy"] for r in rs])),
                             "mean_iou": float(np.mean([r["mean_iou"] for r in rs])),
                             "frames": {n: r["accuracy"] for n, r in zip(names, rs)}}
        print(f"{m:30s}" + "".join(f"{r['accuracy']:10.3f}{r['mean_iou']:6.3f}"
                                   f"{r['iou'].get('wall', 0):6.3f}{r['iou'].get('floor', 0):6.3f}"
                                   for r in rs)
              + f"{summary['s:' + m]['accuracy']:10.3f}{summary['s:' + m]['mean_iou']:6.3f}")
    for m in (*PRIOR_FEATURES, "structure+prior"):
        if any(m not in rows[n]["s"] for n in names):
            continue
        print(f"{m}: w chosen in the folds " + ", ".join(
            f"{n} w {rows[n]['s'][m]['weight']:g} cap {rows[n]['s'][m]['cap']}"
            + (" pictures kept" if rows[n]["s"][m]["keep_pictures"] else "")
            + (f" ({rows[n]['s'][m]['features']})"
                                                    if "features" in rows[n]["s"][m] else "")
            for n in names))
        if m in PRIOR_FEATURES:
            for n in names:
                r = rows[n]["s"][m]
                syn = r.get("inner_synth")
                print(f"  {n}: acc by w/cap[/k], inner{' (synthetic rooms)' if syn else ''} | "
                      "held-out (not used): " + " ".join(
                          f"{grid_key(g)}:{r['inner'][grid_key(g)]:.3f}"
                          + (f"({syn[grid_key(g)]:.3f})" if syn else "")
                          + f"|{r['by_weight'][grid_key(g)]:.3f}" for g in PRIOR_GRID))
    for n in names:
        r = rows[n]
        if "label_s" in r:
            print(f"{n}: trained on {'+'.join(r['train_frames'])} in {r['train_s']:.1f} s, "
                  f"labeled in {r['label_s']:.1f} s; most frequent = "
                  f"{r['most_frequent_class']}, structure 'other' -> {r['other_as']} (fair)")
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=str(DATA))
    ap.add_argument("--trees", type=int, default=40)
    ap.add_argument("--max-depth", type=int, default=16)
    ap.add_argument("--min-leaf", type=int, default=20)
    ap.add_argument("--pixels", type=int, default=20000, help="pixels sampled per frame")
    ap.add_argument("--seeds", default="0",
                    help="comma-separated forest / sampling seeds; with several, the mean and "
                         "range over seeds is printed last")
    ap.add_argument("--synth", type=int, default=6,
                    help="synthetic rooms mixed into the structure forests' training (0: none)")
    ap.add_argument("--prior-synth", type=int, default=None,
                    help="synthetic rooms in the structure priors' forests (default --synth)")
    ap.add_argument("--val-synth", type=int, default=8,
                    help="synthetic validation rooms with pictures (seeds --val-synth-first..) "
                         "that the priors' inner folds score on beside the inner NYU frame "
                         "(0: the NYU frames alone)")
    ap.add_argument("--val-synth-first", type=int, default=100,
                    help="first seed of the validation rooms (100-123: the rooms the picture "
                         "rule was designed on, never reported as unseen)")
    ap.add_argument("--val-pictures", type=int, default=6,
                    help="pictures on the walls of each validation room")
    ap.add_argument("--tie", type=float, default=5e-4,
                    help="inner scores within this of the best count as equal (the first of "
                         "them in the prior grid's order is chosen)")
    ap.add_argument("--task", choices=("all", "structure"), default="all",
                    help="structure: only the structure task's rows (the untrained mode, the "
                         "layout forest with synthetic rooms and the structure priors)")
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("-v", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.v else logging.WARNING)
    seeds = [int(v) for v in args.seeds.split(",") if v.strip()]
    config = LabelConfig()
    args.rooms = synth_rooms(args.synth)
    args.prior_rooms = args.rooms if args.prior_synth is None else synth_rooms(args.prior_synth)
    args.val_rooms = synth_rooms(args.val_synth, args.val_synth_first,
                                 n_pictures=args.val_pictures)
    names = list(FRAMES)
    per_seed = {}
    for seed in seeds:
        args.seed = seed
        rows = {test: held_out(args.data, test, [n for n in names if n != test], args, config)
                for test in names}
        print(f"leave-one-frame-out over NYU frames {', '.join(names)} (train on the other "
              f"two), seed {seed}")
        per_seed[seed] = {"frames": rows, "mean": report(rows, names)}
        print()
    if len(seeds) > 1:
        print(f"over seeds {args.seeds}: mean accuracy and mean IoU over the frames, "
              "mean (min-max) over seeds")
        for m in per_seed[seeds[0]]["mean"]:
            vals = np.array([[per_seed[s]["mean"][m]["accuracy"], per_seed[s]["mean"][m]
                              ["mean_iou"]] for s in seeds])
            print(f"{m:28s} acc {vals[:, 0].mean():.3f} ({vals[:, 0].min():.3f}-"
                  f"{vals[:, 0].max():.3f})  mIoU {vals[:, 1].mean():.3f} "
                  f"({vals[:, 1].min():.3f}-{vals[:, 1].max():.3f})")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        settings = {k: v for k, v in vars(args).items()
                    if k not in ("rooms", "prior_rooms", "val_rooms")}
        Path(args.json).write_text(json.dumps({"args": settings, "seeds": drop_preds(per_seed)},
                                              indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
