"""``pcseg train``: fit a supervised class model from labeled RGB-D frames.

The fit is :func:`pcseg.evaluation.training.train_forest` (the default: a forest over colour
and gravity-aware geometry) or :func:`pcseg.evaluation.training.train` (per-class Gaussians,
``--model-type gaussian``), the model file
:func:`pcseg.evaluation.training.save_trained_model`; this module parses the command line.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

from pcseg.apps import common, labeled
from pcseg.crf.features.geometry import GEOMETRY_FEATURES
from pcseg.errors import EXIT_OK, check_choice
from pcseg.evaluation import training

log = logging.getLogger("pcseg.train")

#: ``--model-type`` choices: a forest (.npz) or per-class Gaussians (JSON).
MODEL_TYPES = ("forest", "gaussian")

EXAMPLES = """\
  # NYU labeled frame folders (rgb.png, depth_filled.png in 0.1 mm, label13.png):
  # a forest over colour, height above the floor, normal against up, depth (.npz)
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --out nyu13.npz

  # the Gaussian class models of the paper (Lab colour + camera normals, JSON)
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --model-type gaussian --out nyu13.json

  # the same frames merged into floor / ceiling / wall / other
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --merge nyu13-to-structure \\
      --depth-scale 10000 --intrinsics data_samples/nyu_0001/intrinsics.json --out struct.npz

  # the same as a prior of the structure mode (its -log p, weighted by 1, added to the
  # structure mode's own unaries), then structure labels with it
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --merge nyu13-to-structure \
      --depth-scale 10000 --intrinsics data_samples/nyu_0001/intrinsics.json \
      --structure-prior 1 --out prior.npz
  pcseg label --color c.png --depth d.png --intrinsics cam.json --labels structure \
      --model prior.npz --out out/s

  # a synthetic sequence written by pcseg.synth.write_sequence (mm depth, intrinsics.json)
  pcseg train out/synth3 --labels-kind synth --out synth.npz

  # explicit triples, then label with the model
  pcseg train --frame c1.png d1.png l1.png --frame c2.png d2.png l2.png --labels-kind nyu40 \\
      --fx 518.86 --fy 519.47 --cx 325.58 --cy 253.74 --out nyu40.npz
  pcseg label --color c.png --depth d.png --fx 518.86 --fy 519.47 --cx 325.58 --cy 253.74 \\
      --model nyu40.npz --out out/c
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg train`` parser."""
    p = common.parser("pcseg train", "Fit a class model from labeled frames and write a model "
                      "file for pcseg label --model: a forest over colour and gravity-aware "
                      "geometry (height above the floor, normal against up, depth), whose "
                      "unaries are -log p, or per-class Gaussians over Lab colour and "
                      "camera normals.",
                      EXAMPLES + "\n" + labeled.FRAME_FORMS)
    labeled.add_frame_args(p)
    t = p.add_argument_group("model")
    t.add_argument("--model-type", default="forest",
                   help="forest: trees over colour and geometry, written as .npz (no pickle); "
                   "gaussian: per-class Gaussians over Lab and normals, written as JSON")
    t.add_argument("--min-pixels", type=int, default=50,
                   help="classes with fewer labeled (forest: sampled) pixels are left out")
    t.add_argument("--seed", type=int, default=0, help="seed of the sampling, trees, k-means")
    f = p.add_argument_group("forest (--model-type forest)")
    f.add_argument("--trees", type=int, default=40, help="trees of the forest")
    f.add_argument("--max-depth", type=int, default=16, help="largest tree depth")
    f.add_argument("--min-leaf", type=int, default=20,
                   help="fewest training pixels per leaf (smooths the probabilities)")
    f.add_argument("--pixels-per-frame", type=int, default=20000,
                   help="labeled pixels sampled per frame")
    f.add_argument("--features", default=",".join(training.DEFAULT_FEATURES),
                   help="comma-separated features the trees use, of: "
                   + ", ".join(GEOMETRY_FEATURES))
    f.add_argument("--forest-kind", default="extra",
                   help="extra: extremely randomised trees; random: a random forest")
    f.add_argument("--structure-prior", type=float, default=None, metavar="W",
                   help="train a prior of the untrained structure mode (pcseg label --labels "
                   "structure --model M): W * -log p is added to its unaries; needs structure "
                   "labels (--merge nyu13-to-structure)")
    f.add_argument("--structure-prior-cap", type=float, default=None, metavar="NATS",
                   help="with --structure-prior: the most by which the structure mode's "
                   "unaries may rule a label out, so that the forest can overrule them")
    f.add_argument("--structure-prior-keep-pictures", action=argparse.BooleanOptionalAction,
                   default=None,
                   help="with --structure-prior: leave the prior off the pixels that the "
                   "structure mode's picture rule gives to other (pictures, boards, doors "
                   "flush with a wall), where the forest would turn them back into wall "
                   "(default: on with --structure-prior, as leave-one-frame-out chose)")
    g = p.add_argument_group("gaussians (--model-type gaussian)")
    g.add_argument("--components", type=int, default=3,
                   help="Gaussians per class (k-means clusters of its pixels)")
    p.add_argument("--out", required=True, help="model JSON file to write")
    common.add_logging_args(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Train and write the model; the exit code."""
    t0 = time.perf_counter()
    check_choice("model type", args.model_type, MODEL_TYPES)
    check_choice("forest kind", args.forest_kind, training.FOREST_KINDS)
    features = tuple(f.strip() for f in args.features.split(",") if f.strip())
    label_map = labeled.label_map_from_args(args)
    frames = labeled.frames_from_args(args)
    if args.model_type == "forest":
        model, summary = training.train_forest(
            frames, args.labels_kind, label_map, trees=args.trees, max_depth=args.max_depth,
            min_samples_leaf=args.min_leaf, features=features, forest_kind=args.forest_kind,
            pixels_per_frame=args.pixels_per_frame, min_pixels=args.min_pixels, seed=args.seed,
            structure_prior_weight=args.structure_prior,
            structure_prior_cap=args.structure_prior_cap,
            structure_prior_keep_pictures=args.structure_prior_keep_pictures)
        what = f"a forest of {model.n_trees} trees"
    else:
        model, summary = training.train(frames, args.labels_kind, label_map, args.components,
                                        args.min_pixels, seed=args.seed)
        what = f"{model.n_labels} Gaussians"
    kind = label_map.target if label_map else args.labels_kind
    training.save_trained_model(args.out, model, kind, summary)
    log.info("wrote %s: %d classes (%s), %s, from %d frames in %.1f s", args.out,
             len(summary.pixels), ", ".join(summary.pixels), what, len(summary.frames),
             time.perf_counter() - t0)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg train`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg train", run, args)


if __name__ == "__main__":
    sys.exit(main())
