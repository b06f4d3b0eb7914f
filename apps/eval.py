"""``pcseg eval``: score labelings against ground truth (or label frames and score them)."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from pcseg.apps import common, labeled
from pcseg.atomic import write_text
from pcseg.crf.models import ClassModel
from pcseg.errors import InputError, check_choice
from pcseg.evaluation import report, training
from pcseg.evaluation.training import LabelMap
from pcseg.output import write_labels_png

log = logging.getLogger("pcseg.eval")

MATCH_MODES = ("auto", "hungarian", "none")
PRED_FORMATS = ("pcseg", "classes")
MAIN_COLUMNS = ["frame", "pixel_accuracy", "mean_iou", "boundary_f", "h95_px", "hmax_px",
                "h95_image_px", "h95_m", "missed_classes", "ms"]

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
    common.add_model_args(p)
    p.add_argument("--out", required=True, help="output folder")
    common.add_logging_args(p)
    return p


def read_pred(path: str | Path, fmt: str, shape: tuple[int, int],
              gt_path: str | Path) -> np.ndarray:
    """A prediction PNG as (H, W) int: label index (pcseg) or class id (classes), -1 = none."""
    raw = training.read_label_image(path, what="prediction")
    if raw.shape != tuple(shape):
        raise InputError(f"prediction {str(path)!r} is {raw.shape[1]}x{raw.shape[0]} but ground "
                         f"truth {str(gt_path)!r} is {shape[1]}x{shape[0]}; expected the same size")
    return raw - 1 if fmt == "pcseg" else np.where(raw == 0, -1, raw)


def _model_for(args: argparse.Namespace, kind: str,
               label_map: LabelMap | None) -> tuple[ClassModel | None, LabelMap | None]:
    """(model, map of its class ids onto the scored kind or None); (None, None) without."""
    model = common.load_model_arg(args)
    if model is None:
        return None, None
    recorded = training.model_label_kind(args.model) or kind
    pred_map = None
    if recorded != kind:
        if label_map is None or recorded != label_map.source:
            raise InputError(f"model {args.model!r} was trained on {recorded} classes but the "
                             f"ground truth is {kind}; use --merge or a model of that kind")
        pred_map = label_map           # e.g. an nyu13 model scored on structure classes
    names = training.label_kind(recorded)
    bad = [i for i in model.ids if not 0 < i < len(names)]
    if bad:
        raise InputError(f"model {args.model!r} has class ids {bad} that are not {recorded} "
                         f"classes (1..{len(names) - 1})")
    return model, pred_map


def _model_classes(labels: np.ndarray, model: ClassModel,
                   pred_map: LabelMap | None) -> np.ndarray:
    """Label indices of a supervised labeling -> class ids of the scored kind (-1 = none)."""
    ids = training.class_ids(labels, model)
    if pred_map is not None:
        ids = np.where(ids >= 0, pred_map.table[np.maximum(ids, 0)], -1)
    return ids


def _score_given(args: argparse.Namespace, kind: str, label_map: LabelMap | None,
                 model: ClassModel | None, pred_map: LabelMap | None,
                 match: bool) -> list[dict]:
    if len(args.gt) != len(args.pred):
        raise InputError(f"{len(args.gt)} --gt files but {len(args.pred)} --pred files; "
                         "expected one prediction per ground truth")
    names = training.label_kind(kind)
    rows = []
    for gt_path, pred_path in zip(args.gt, args.pred):
        gt = training.read_label_image(gt_path, args.labels_kind, "ground truth")
        if label_map is not None:
            gt = label_map.apply(gt)
        pred = read_pred(pred_path, args.pred_format, gt.shape, gt_path)
        if model is not None:
            if args.pred_format != "pcseg":
                raise InputError("--model maps pcseg label indices; it needs --pred-format pcseg")
            if pred.max() >= model.n_labels:
                raise InputError(f"prediction {pred_path!r} has label {int(pred.max())} but model "
                                 f"{args.model!r} has {model.n_labels} labels")
            pred = _model_classes(pred, model, pred_map)
        elif not match and pred.max() >= len(names):
            raise InputError(f"prediction {pred_path!r} has class {int(pred.max())}, not a {kind} "
                             f"class (0..{len(names) - 1}); use --match hungarian for segments")
        row = {"frame": Path(pred_path).parent.name + "/" + Path(pred_path).name}
        row.update(report.score_frame(pred, gt, match=match, names=names))
        rows.append(row)
    return rows


def _label_and_score(args: argparse.Namespace, kind: str, label_map: LabelMap | None,
                     model: ClassModel | None, pred_map: LabelMap | None,
                     match: bool) -> tuple[list[dict], list[tuple[str, np.ndarray]]]:
    from pcseg.pipeline import label_frame
    config = common.config_from_args(args)
    names = training.label_kind(kind)
    rows, preds = [], []
    for lf in labeled.frames_from_args(args):
        lf = lf.merged(label_map)
        t0 = time.perf_counter()
        result = label_frame(lf.frame, config, model=model)
        ms = (time.perf_counter() - t0) * 1e3
        pred = (_model_classes(result.labels, model, pred_map) if model is not None
                else result.labels)
        row = {"frame": lf.name}
        row.update(report.score_frame(pred, lf.labels, result.cloud.points, match=match,
                                      names=names))
        row["ms"] = ms
        rows.append(row)
        preds.append((lf.name.replace("/", "_"), result.labels))
        log.info("%s: mIoU %.3f, H95 %.1f px, %.0f ms", lf.name, row["mean_iou"], row["h95_px"], ms)
    return rows, preds


def run(args: argparse.Namespace) -> int:
    """Score (labeling first if frames are given) and write the outputs; the exit code."""
    check_choice("match mode", args.match, MATCH_MODES)
    check_choice("prediction format", args.pred_format, PRED_FORMATS)
    label_map = labeled.label_map_from_args(args)
    kind = label_map.target if label_map else args.labels_kind
    model, pred_map = _model_for(args, kind, label_map)
    match = args.match == "hungarian" or (
        args.match == "auto" and model is None and args.pred_format == "pcseg")
    given = bool(args.gt or args.pred)
    framed = bool(args.frames or args.frame)
    if given and framed:
        raise InputError("give either --gt/--pred label images or frames to label, not both")
    if not given and not framed:
        raise InputError("nothing to score: give --gt and --pred label images, or frame "
                         "folders / --frame COLOR DEPTH LABELS to label and score")
    preds = []
    if given:
        rows = _score_given(args, kind, label_map, model, pred_map, match)
    else:
        rows, preds = _label_and_score(args, kind, label_map, model, pred_map, match)
    # Everything is computed: only now does anything appear in --out.
    out = Path(args.out)
    names = training.label_kind(kind)
    mean = {"frame": "mean", **report.mean_row(rows)}
    table = rows + [mean]
    columns = [c for c in MAIN_COLUMNS if any(c in r for r in rows)]
    per_class = report.per_class_rows(rows, names[1:])
    if not per_class:
        raise InputError("the ground truth has no labeled pixel (all 0 = unlabeled); nothing "
                         "to score")
    report.write_csv(out / "eval.csv", table, report.columns_of(table, first=["frame"]))
    md = [f"# pcseg eval ({len(rows)} frame{'s' if len(rows) != 1 else ''}, {kind} classes, "
          f"{'Hungarian-matched segments' if match else 'labels read as classes'})\n",
          report.markdown_table(table, columns, headers={"frame": "frame"}),
          "\n## Per class (mean over the frames where the class occurs)\n",
          report.markdown_table(per_class, ["class", "iou", "h95_px", "frames"],
                                headers={"class": "class", "iou": "IoU", "h95_px": "H95 (px)",
                                         "frames": "frames"}),
          "\nH95 / Hmax: per-class 95th-percentile / maximum Hausdorff distance between "
          "predicted and ground-truth class boundaries, averaged over classes; a class never "
          "predicted counts as the image diagonal (column \"missed classes\").\n"]
    write_text(out / "eval.md", "\n".join(md))
    report.bar_chart(out / "eval.png", [r["class"] for r in per_class],
                     [("IoU", [r["iou"] for r in per_class]),
                      ("H95 (px)", [r["h95_px"] for r in per_class])],
                     title=f"pcseg eval: {len(rows)} frame{'s' if len(rows) != 1 else ''}, "
                           f"mIoU {mean['mean_iou']:.3f}, "
                           f"H95 {mean['h95_px']:.1f} px")
    for name, labels in preds:
        write_labels_png(out / "pred" / f"{name}.png", labels)
    log.info("wrote %s: mIoU %.3f, pixel accuracy %.3f, H95 %.1f px", out, mean["mean_iou"],
             mean["pixel_accuracy"], mean["h95_px"])
    return common.EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg eval`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg eval", run, args)


if __name__ == "__main__":
    sys.exit(main())
