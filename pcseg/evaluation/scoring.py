"""Scoring labelings against ground-truth label images: the work of ``pcseg eval``.

The labelings are either prediction PNGs (:func:`read_prediction`, scored by
:func:`score_label_images`) or frames labeled here (:func:`label_and_score`). Their
labels are unsupervised segments (matched to classes by the Hungarian algorithm), class
ids, or the label indices of a trained model (:class:`ScoringModel`, which turns them into
class ids of the scored kind). A trained model's ``labels.png`` holds its *output* labels
(one per class, in the order of the model's class ids: several Gaussians of one class are
merged), not the solver's label indices; :meth:`ScoringModel.output_classes` reads them so.
Each frame's scores are one row (:func:`pcseg.evaluation.report.score_frame`);
:func:`write_eval` writes the rows, their mean and the per-class means as ``eval.csv``,
``eval.md`` and ``eval.png``.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pcseg.atomic import write_text
from pcseg.crf.forest import ForestModel, load_label_model
from pcseg.crf.models import ClassModel
from pcseg.errors import InputError
from pcseg.evaluation import report, training
from pcseg.evaluation.training import LabeledFrame, LabelMap
from pcseg.output import write_labels_png

if TYPE_CHECKING:
    from pcseg.pipeline import LabelConfig

__all__ = ["MATCH_MODES", "PRED_FORMATS", "MAIN_COLUMNS", "ScoringModel",
           "load_scoring_model", "uses_matching", "check_summary_ids", "read_prediction",
           "score_label_images",
           "label_and_score", "eval_markdown", "write_eval"]

# The command's name: the log lines read as before the scoring left the command.
log = logging.getLogger("pcseg.eval")

#: How labels become classes: Hungarian matching of segments, none (labels are classes),
#: or auto (none for a model's labels or class-id predictions, else hungarian).
MATCH_MODES = ("auto", "hungarian", "none")
#: What a prediction PNG holds: ``pcseg label``'s labels.png (label + 1, 0 = none), or
#: class ids of the ground truth's kind (0 = none).
PRED_FORMATS = ("pcseg", "classes")
#: The columns of the frame table in ``eval.md`` (those the rows have).
MAIN_COLUMNS = ["frame", "pixel_accuracy", "mean_iou", "boundary_f", "h95_px", "hmax_px",
                "h95_image_px", "h95_m", "missed_classes", "ms"]


@dataclass(frozen=True)
class ScoringModel:
    """A trained class model whose label indices are scored as classes of the scored kind.

    Attributes
    ----------
    model : ClassModel or ForestModel
    path : str
        The model file, as given (named in messages).
    pred_map : LabelMap or None
        Maps the model's class ids onto the scored kind (an nyu13 model scored on
        structure classes); None when the model is of the scored kind.
    """

    model: ClassModel | ForestModel
    path: str
    pred_map: LabelMap | None = None

    @property
    def class_order(self) -> list[int]:
        """Class id of each output label (``labels.png`` value - 1), in output order."""
        return list(dict.fromkeys(self.model.ids))

    def _mapped(self, ids: np.ndarray) -> np.ndarray:
        if self.pred_map is not None:
            ids = np.where(ids >= 0, self.pred_map.table[np.maximum(ids, 0)], -1)
        return ids

    def output_classes(self, labels: np.ndarray) -> np.ndarray:
        """Output labels (``labels.png`` - 1) of this model -> class ids of the scored kind.

        Parameters
        ----------
        labels : (H, W) int ndarray
            Output label indices 0..C-1 (C classes of the model), -1 = none.

        Returns
        -------
        (H, W) int ndarray
            Class ids, -1 = none.
        """
        lut = np.asarray(self.class_order + [-1], dtype=np.int32)
        return self._mapped(lut[np.where(labels >= 0, labels, len(lut) - 1)])

    def classes(self, labels: np.ndarray) -> np.ndarray:
        """Label indices of a labeling with this model -> class ids of the scored kind.

        Parameters
        ----------
        labels : (H, W) int ndarray
            Label indices, -1 = none.

        Returns
        -------
        (H, W) int ndarray
            Class ids, -1 = none.
        """
        return self._mapped(training.class_ids(labels, self.model))


def load_scoring_model(path: str | None, kind: str,
                       label_map: LabelMap | None) -> ScoringModel | None:
    """The model file ``path`` checked against the scored kind; None without a path.

    Parameters
    ----------
    path : str or None
        A model file of ``pcseg train``.
    kind : str
        The label kind scored (after ``label_map``).
    label_map : LabelMap or None
        The merge applied to the ground truth; a model of its source kind is scored
        through it too.

    Returns
    -------
    ScoringModel or None

    Raises
    ------
    InputError
        For an unreadable model, a model of another kind (and no merge from it), or class
        ids that are not classes of its kind.
    """
    if not path:
        return None
    model = load_label_model(path)
    recorded = training.model_label_kind(path) or kind
    pred_map = None
    if recorded != kind:
        if label_map is None or recorded != label_map.source:
            raise InputError(f"model {path!r} was trained on {recorded} classes but the "
                             f"ground truth is {kind}; use --merge or a model of that kind")
        pred_map = label_map           # e.g. an nyu13 model scored on structure classes
    names = training.label_kind(recorded)
    bad = [i for i in model.ids if not 0 < i < len(names)]
    if bad:
        raise InputError(f"model {path!r} has class ids {bad} that are not {recorded} "
                         f"classes (1..{len(names) - 1})")
    return ScoringModel(model, path, pred_map)


def uses_matching(match_mode: str, model: ScoringModel | None, pred_format: str) -> bool:
    """Whether labels are matched to classes (Hungarian) before scoring.

    Parameters
    ----------
    match_mode : str
        One of :data:`MATCH_MODES`.
    model : ScoringModel or None
    pred_format : str
        One of :data:`PRED_FORMATS`.

    Returns
    -------
    bool
        True for ``hungarian``, and for ``auto`` with segments (no model, pcseg format).
    """
    return match_mode == "hungarian" or (
        match_mode == "auto" and model is None and pred_format == "pcseg")


def check_summary_ids(pred_path: str | PathLike, model: ScoringModel) -> None:
    """Refuse a ``labels.png`` whose ``summary.json`` names other classes than ``model``'s.

    ``pcseg label`` writes the class id of every output label into ``summary.json`` beside
    ``labels.png``; when that file is there, its ids must be the model's output order
    (:attr:`ScoringModel.class_order`), else the labels came from another model (or from
    unsupervised segments) and would be scored as the wrong classes.

    Parameters
    ----------
    pred_path : str or PathLike
        The prediction PNG.
    model : ScoringModel

    Raises
    ------
    InputError
        When the summary's label ids differ from the model's classes.
    """
    path = Path(pred_path).with_name("summary.json")
    try:
        labels = json.loads(path.read_text()).get("labels")
        ids = [int(entry["id"]) for entry in labels]
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return                              # no readable summary: nothing to check against
    if ids != model.class_order:
        raise InputError(f"{str(path)!r} lists label ids {ids} but model {model.path!r} has "
                         f"classes {model.class_order}; expected labels.png written with "
                         "--model of that file")


def read_prediction(path: str | PathLike, fmt: str, shape: tuple[int, int],
                    gt_path: str | PathLike) -> np.ndarray:
    """A prediction PNG as labels.

    Parameters
    ----------
    path : str or PathLike
    fmt : str
        One of :data:`PRED_FORMATS`.
    shape : (int, int)
        The ground truth's (H, W).
    gt_path : str or PathLike
        The ground truth's file (named in messages).

    Returns
    -------
    (H, W) int ndarray
        Label indices (``pcseg``) or class ids (``classes``), -1 = none.

    Raises
    ------
    InputError
        For an unreadable image or one of another size than the ground truth.
    """
    raw = training.read_label_image(path, what="prediction")
    if raw.shape != tuple(shape):
        raise InputError(f"prediction {str(path)!r} is {raw.shape[1]}x{raw.shape[0]} but ground "
                         f"truth {str(gt_path)!r} is {shape[1]}x{shape[0]}; expected the same size")
    return raw - 1 if fmt == "pcseg" else np.where(raw == 0, -1, raw)


def score_label_images(gt_paths: Sequence[str], pred_paths: Sequence[str], labels_kind: str,
                       label_map: LabelMap | None, model: ScoringModel | None,
                       pred_format: str, match: bool) -> list[dict]:
    """Score prediction PNGs against ground-truth PNGs, pairwise in order.

    Parameters
    ----------
    gt_paths, pred_paths : sequence of str
        One prediction per ground truth.
    labels_kind : str
        The kind of the ground-truth class ids.
    label_map : LabelMap or None
        Merge applied to the ground truth first.
    model : ScoringModel or None
        The predictions are this model's label indices (``pred_format`` ``pcseg``).
    pred_format : str
        One of :data:`PRED_FORMATS`.
    match : bool
        Match labels to classes (:func:`uses_matching`).

    Returns
    -------
    rows : list of dict
        One row per pair: ``frame`` (``<folder>/<file>`` of the prediction) and the
        scores of :func:`pcseg.evaluation.report.score_frame`.

    Raises
    ------
    InputError
        For unequal counts, unreadable images, or labels that are not valid for the model
        or (without matching) for the kind.
    """
    if len(gt_paths) != len(pred_paths):
        raise InputError(f"{len(gt_paths)} --gt files but {len(pred_paths)} --pred files; "
                         "expected one prediction per ground truth")
    kind = label_map.target if label_map else labels_kind
    names = training.label_kind(kind)
    rows = []
    for gt_path, pred_path in zip(gt_paths, pred_paths):
        gt = training.read_label_image(gt_path, labels_kind, "ground truth")
        if label_map is not None:
            gt = label_map.apply(gt)
        pred = read_prediction(pred_path, pred_format, gt.shape, gt_path)
        if model is not None:
            if pred_format != "pcseg":
                raise InputError("--model maps pcseg label indices; it needs --pred-format pcseg")
            n_out = len(model.class_order)
            if pred.max() >= n_out:
                raise InputError(f"prediction {pred_path!r} has label {int(pred.max())} but model "
                                 f"{model.path!r} has {n_out} classes (labels 0..{n_out - 1})")
            check_summary_ids(pred_path, model)
            pred = model.output_classes(pred)
        elif not match and pred.max() >= len(names):
            raise InputError(f"prediction {pred_path!r} has class {int(pred.max())}, not a {kind} "
                             f"class (0..{len(names) - 1}); use --match hungarian for segments")
        row = {"frame": Path(pred_path).parent.name + "/" + Path(pred_path).name}
        row.update(report.score_frame(pred, gt, match=match, names=names))
        rows.append(row)
    return rows


def label_and_score(frames: Iterable[LabeledFrame], config: LabelConfig, kind: str,
                    label_map: LabelMap | None, model: ScoringModel | None,
                    match: bool) -> tuple[list[dict], list[tuple[str, np.ndarray]]]:
    """Label each frame with :func:`pcseg.pipeline.label_frame` and score it.

    Parameters
    ----------
    frames : iterable of LabeledFrame
    config : LabelConfig
    kind : str
        The label kind scored (after ``label_map``).
    label_map : LabelMap or None
        Merge applied to each frame's ground truth first.
    model : ScoringModel or None
        Label with this model (its classes are scored) instead of segments.
    match : bool
        Match labels to classes (:func:`uses_matching`).

    Returns
    -------
    rows : list of dict
        One row per frame: ``frame`` (its name), the scores of
        :func:`pcseg.evaluation.report.score_frame` (with the Hausdorff distances in
        metres too) and ``ms`` (labeling time).
    preds : list of (str, (H, W) int ndarray)
        Each frame's file-safe name and its output labels (as in ``labels.png`` - 1: one
        label per class of a trained model; -1 = none).
    """
    from pcseg.pipeline import label_frame
    names = training.label_kind(kind)
    rows, preds = [], []
    for lf in frames:
        lf = lf.merged(label_map)
        t0 = time.perf_counter()
        result = label_frame(lf.frame, config, model=model.model if model else None)
        ms = (time.perf_counter() - t0) * 1e3
        pred = model.classes(result.labels) if model is not None else result.labels
        row = {"frame": lf.name}
        row.update(report.score_frame(pred, lf.labels, result.cloud.points, match=match,
                                      names=names))
        row["ms"] = ms
        rows.append(row)
        preds.append((lf.name.replace("/", "_"), result.output_labels()[0]))
        log.info("%s: mIoU %.3f, H95 %.1f px, %.0f ms", lf.name, row["mean_iou"], row["h95_px"], ms)
    return rows, preds


def _frames_text(n: int) -> str:
    return f"{n} frame{'s' if n != 1 else ''}"


def eval_markdown(rows: list[dict], mean: dict, per_class: list[dict], kind: str,
                  match: bool) -> str:
    """The text of ``eval.md``: the frame table with its mean, the per-class table.

    Parameters
    ----------
    rows : list of dict
        Per-frame rows.
    mean : dict
        Their mean row (``frame`` = ``"mean"``).
    per_class : list of dict
        :func:`pcseg.evaluation.report.per_class_rows` of the rows.
    kind : str
        The label kind scored.
    match : bool
        Whether segments were matched to classes.

    Returns
    -------
    str
    """
    table = rows + [mean]
    columns = [c for c in MAIN_COLUMNS if any(c in r for r in rows)]
    md = [f"# pcseg eval ({_frames_text(len(rows))}, {kind} classes, "
          f"{'Hungarian-matched segments' if match else 'labels read as classes'})\n",
          report.markdown_table(table, columns, headers={"frame": "frame"}),
          "\n## Per class (mean over the frames where the class occurs)\n",
          report.markdown_table(per_class, ["class", "iou", "h95_px", "frames"],
                                headers={"class": "class", "iou": "IoU", "h95_px": "H95 (px)",
                                         "frames": "frames"}),
          "\nH95 / Hmax: per-class 95th-percentile / maximum Hausdorff distance between "
          "predicted and ground-truth class boundaries, averaged over classes; a class never "
          "predicted counts as the image diagonal (column \"missed classes\").\n"]
    return "\n".join(md)


def write_eval(out: str | PathLike, rows: list[dict], kind: str, match: bool,
               preds: Sequence[tuple[str, np.ndarray]] = ()) -> dict:
    """Write ``eval.csv``, ``eval.md``, ``eval.png`` and ``pred/<name>.png`` into ``out``.

    Parameters
    ----------
    out : str or PathLike
        The output folder (created).
    rows : list of dict
        Per-frame rows (:func:`score_label_images`, :func:`label_and_score`).
    kind : str
        The label kind scored.
    match : bool
        Whether segments were matched to classes (named in ``eval.md``).
    preds : sequence of (str, (H, W) int ndarray)
        Labelings to write as ``labels.png``-style images (label + 1, 0 = none).

    Returns
    -------
    mean : dict
        The mean row (``frame`` = ``"mean"``).

    Raises
    ------
    InputError
        When the ground truth has no labeled pixel; nothing is written then.
    """
    out = Path(out)
    names = training.label_kind(kind)
    mean = {"frame": "mean", **report.mean_row(rows)}
    table = rows + [mean]
    per_class = report.per_class_rows(rows, names[1:])
    if not per_class:
        raise InputError("the ground truth has no labeled pixel (all 0 = unlabeled); nothing "
                         "to score")
    report.write_csv(out / "eval.csv", table, report.columns_of(table, first=["frame"]))
    write_text(out / "eval.md", eval_markdown(rows, mean, per_class, kind, match))
    report.bar_chart(out / "eval.png", [r["class"] for r in per_class],
                     [("IoU", [r["iou"] for r in per_class]),
                      ("H95 (px)", [r["h95_px"] for r in per_class])],
                     title=f"pcseg eval: {_frames_text(len(rows))}, "
                           f"mIoU {mean['mean_iou']:.3f}, "
                           f"H95 {mean['h95_px']:.1f} px")
    for name, labels in preds:
        write_labels_png(out / "pred" / f"{name}.png", labels)
    return mean
