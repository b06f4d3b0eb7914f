"""``pcseg eval``: score labelings against ground truth (or label frames and score them).

The scoring is :mod:`pcseg.evaluation.scoring`; this module parses the command line,
checks which inputs were given and maps the outcome to the exit status.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from pcseg.apps import common, labeled
from pcseg.errors import EXIT_OK, InputError, check_choice
from pcseg.evaluation import scoring
from pcseg.pipeline.options import label_config

log = logging.getLogger("pcseg.eval")

EXAMPLES = """\
  # score pcseg label outputs (labels.png: label + 1, 0 = no depth) against NYU labels,
  # unsupervised segments matched to classes (Hungarian), merged to floor/ceiling/wall/other
  pcseg eval --gt a/label13.png b/label13.png --pred out/a/labels.png out/b/labels.png \\
      --labels-kind nyu13 --merge nyu13-to-structure --out out/eval

  # labels of a trained model: label indices become the model's class ids, no matching
  pcseg eval --gt label13.png --pred out/a/labels.png --model nyu13.json --out out/eval

  # the same nyu13 model scored on floor / ceiling / wall / other (its classes merged too)
  pcseg eval --gt label13.png --pred out/a/labels.png --model nyu13.json \
      --merge nyu13-to-structure --out out/eval_structure

  # label and score in one go (frame folders as for pcseg train)
  pcseg eval data_samples/nyu_0001 --labels-kind nyu13 --merge nyu13-to-structure \\
      --depth-scale 10000 --intrinsics data_samples/nyu_0001/intrinsics.json --out out/eval
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg eval`` parser."""
    p = common.parser("pcseg eval", "Score labelings against ground-truth label images: pixel "
                      "accuracy, mean IoU, boundary F and Hausdorff distances (per class, 95th "
                      "percentile and maximum). Writes eval.csv, eval.md and eval.png into --out.",
                      EXAMPLES + "\n" + labeled.FRAME_FORMS)
    s = p.add_argument_group("scoring given labelings")
    s.add_argument("--gt", nargs="+", default=[], metavar="PNG",
                   help="ground-truth label images (class ids of --labels-kind, 0 = unlabeled)")
    s.add_argument("--pred", nargs="+", default=[], metavar="PNG",
                   help="predicted label images, one per --gt, in the same order")
    s.add_argument("--pred-format", default="pcseg",
                   help="pcseg: labels.png of pcseg label (label + 1, 0 = none); classes: "
                   "class ids of the ground truth's kind (0 = none)")
    s.add_argument("--match", default="auto",
                   help="hungarian: match segments to classes by overlap; none: take labels "
                   "as classes; auto: none with --model or --pred-format classes, else hungarian")
    labeled.add_frame_args(p)
    common.add_declared(p.add_argument_group("model"), "label", group="model")
    p.add_argument("--out", required=True, help="output folder")
    common.add_logging_args(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Score (labeling first if frames are given) and write the outputs; the exit code."""
    check_choice("match mode", args.match, scoring.MATCH_MODES)
    check_choice("prediction format", args.pred_format, scoring.PRED_FORMATS)
    label_map = labeled.label_map_from_args(args)
    kind = label_map.target if label_map else args.labels_kind
    model = scoring.load_scoring_model(args.model, kind, label_map)
    match = scoring.uses_matching(args.match, model, args.pred_format)
    given = bool(args.gt or args.pred)
    framed = bool(args.frames or args.frame)
    if given and framed:
        raise InputError("give either --gt/--pred label images or frames to label, not both")
    if not given and not framed:
        raise InputError("nothing to score: give --gt and --pred label images, or frame "
                         "folders / --frame COLOR DEPTH LABELS to label and score")
    preds = []
    if given:
        rows = scoring.score_label_images(args.gt, args.pred, args.labels_kind, label_map,
                                          model, args.pred_format, match)
    else:
        config = label_config(args)
        rows, preds = scoring.label_and_score(labeled.frames_from_args(args), config, kind,
                                              label_map, model, match)
    # Everything is computed: only now does anything appear in --out.
    mean = scoring.write_eval(args.out, rows, kind, match, preds)
    log.info("wrote %s: mIoU %.3f, pixel accuracy %.3f, H95 %.1f px", Path(args.out),
             mean["mean_iou"], mean["pixel_accuracy"], mean["h95_px"])
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``pcseg eval`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg eval", run, args)


if __name__ == "__main__":
    sys.exit(main())
