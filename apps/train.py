"""``pcseg train``: fit a supervised class model from labeled RGB-D frames.

The fit is :func:`pcseg.evaluation.training.train` and the model file
:func:`pcseg.evaluation.training.save_trained_model`; this module parses the command line.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

from pcseg.apps import common, labeled
from pcseg.errors import EXIT_OK
from pcseg.evaluation import training

log = logging.getLogger("pcseg.train")

EXAMPLES = """\
  # NYU labeled frame folders (rgb.png, depth_filled.png in 0.1 mm, label13.png)
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --out nyu13.json

  # the same frames merged into floor / ceiling / wall / other
  pcseg train data_samples/nyu_0001 --labels-kind nyu13 --merge nyu13-to-structure \\
      --depth-scale 10000 --intrinsics data_samples/nyu_0001/intrinsics.json --out struct.json

  # a synthetic sequence written by pcseg.synth.write_sequence (mm depth, intrinsics.json)
  pcseg train out/synth3 --labels-kind synth --out synth.json

  # explicit triples, then label with the model
  pcseg train --frame c1.png d1.png l1.png --frame c2.png d2.png l2.png --labels-kind nyu40 \\
      --fx 518.86 --fy 519.47 --cx 325.58 --cy 253.74 --out nyu40.json
  pcseg label --color c.png --depth d.png --fx 518.86 --fy 519.47 --cx 325.58 --cy 253.74 \\
      --model nyu40.json --out out/c
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg train`` parser."""
    p = common.parser("pcseg train", "Fit per-class Gaussians over the features the energy's "
                      "unaries use (Lab colour, camera-frame normals) from labeled frames and "
                      "write a model file for pcseg label --model.",
                      EXAMPLES + "\n" + labeled.FRAME_FORMS)
    labeled.add_frame_args(p)
    t = p.add_argument_group("model")
    t.add_argument("--components", type=int, default=3,
                   help="Gaussians per class (k-means clusters of its pixels)")
    t.add_argument("--min-pixels", type=int, default=50,
                   help="classes with fewer labeled pixels are left out")
    t.add_argument("--seed", type=int, default=0, help="seed of the sampling and k-means")
    p.add_argument("--out", required=True, help="model JSON file to write")
    common.add_logging_args(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Train and write the model; the exit code."""
    t0 = time.perf_counter()
    label_map = labeled.label_map_from_args(args)
    frames = labeled.frames_from_args(args)
    model, summary = training.train(frames, args.labels_kind, label_map, args.components,
                                    args.min_pixels, seed=args.seed)
    kind = label_map.target if label_map else args.labels_kind
    training.save_trained_model(args.out, model, kind, summary)
    log.info("wrote %s: %d classes (%s), %d Gaussians, from %d frames in %.1f s", args.out,
             len(summary.pixels), ", ".join(summary.pixels), model.n_labels,
             len(summary.frames), time.perf_counter() - t0)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg train`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg train", run, args)


if __name__ == "__main__":
    sys.exit(main())
