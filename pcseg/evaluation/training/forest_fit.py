"""Fitting learned class models: a random forest over colour and gravity-aware geometry.

Per frame, the organized cloud and Lab colour are computed exactly as the labeling does
(:func:`pcseg.evaluation.training.lab_and_normals`), the frame's gravity is estimated and
the features of :func:`pcseg.crf.features.geometry.frame_features` (colour, local colour
and texture, height above the floor, normal against up, depth, row, and the structure
mode's layout evidence: floor / ceiling / wall costs and the offset in front of the
nearest layout wall) are sampled at up to
``pixels_per_frame`` labeled pixels with depth (uniformly, so the class frequencies of the
data are the forest's priors). A scikit-learn ``ExtraTreesClassifier`` (or
``RandomForestClassifier``) is fitted on the samples of all frames and its trees exported
as arrays (:func:`forest_from_sklearn`) into a :class:`pcseg.crf.forest.ForestModel`;
labeling never needs scikit-learn.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Any

import numpy as np

from pcseg.crf.features.geometry import (
    DEFAULT_CAMERA_HEIGHT_M,
    GEOMETRY_FEATURES,
    STRUCTURE_FEATURES,
    frame_features,
)
from pcseg.crf.forest import ForestModel, check_prior_settings
from pcseg.errors import InputError, check_choice
from pcseg.evaluation.training.fit import TrainingSummary, lab_and_normals, output_classes
from pcseg.evaluation.training.frames import LabeledFrame
from pcseg.evaluation.training.kinds import UNLABELED, label_kind
from pcseg.evaluation.training.label_maps import LabelMap

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_FEATURES", "FOREST_KINDS", "LAYOUT_FEATURES", "forest_from_sklearn",
           "frame_samples", "train_forest"]

#: The features the trees use by default: no chroma (a, b). Trained on two NYU frames and
#: scored on the third, chroma splits learn one room's colours (a floor's beige) and
#: lose 1-2 points of accuracy and mean IoU on the next room (benchmarks/training_loo.py).
DEFAULT_FEATURES = ("L", "L_mean", "L_std", "height_m", "normal_up", "depth_m", "row")
#: :data:`DEFAULT_FEATURES` and the structure mode's layout evidence
#: (:data:`pcseg.crf.features.geometry.STRUCTURE_FEATURES`, a wall search per frame at
#: training and at labeling). Leave-one-frame-out on the NYU frames (means over seeds 0-2)
#: they help the floor / ceiling / wall / other task in mean IoU (0.603 -> 0.696, 0.729 with
#: synthetic rooms mixed in; accuracy 0.818 -> 0.816, 0.830) but not the 13 classes
#: (accuracy 0.590 -> 0.584, mean IoU 0.267 both), so they are not the default.
LAYOUT_FEATURES = DEFAULT_FEATURES + STRUCTURE_FEATURES
#: Forest kinds of :func:`train_forest`: extremely randomised trees (random thresholds,
#: smoother probabilities; the better of the two on held-out NYU frames) or a random forest.
FOREST_KINDS = ("extra", "random")


def forest_from_sklearn(forest: Any, names: list[str], ids: list[int],
                        settings: dict | None = None,
                        features: tuple[str, ...] = GEOMETRY_FEATURES) -> ForestModel:
    """A :class:`ForestModel` from a fitted scikit-learn forest classifier.

    Parameters
    ----------
    forest : sklearn.ensemble.RandomForestClassifier or ExtraTreesClassifier
        Fitted on the features of :data:`pcseg.crf.features.geometry.GEOMETRY_FEATURES`.
    names : list of str
        Name of each class of ``forest.classes_``, in that order.
    ids : list of int
        Class id of each class of ``forest.classes_``.
    settings : dict, optional
        Feature and unary settings (:attr:`ForestModel.settings`).
    features : tuple of str
        The columns ``forest`` was fitted on, a subset of :data:`GEOMETRY_FEATURES` in any
        order; the exported splits index :data:`GEOMETRY_FEATURES`.

    Returns
    -------
    ForestModel
    """
    bad = [f for f in features if f not in GEOMETRY_FEATURES]
    if bad:
        raise InputError(f"unknown features {bad}; valid features: {', '.join(GEOMETRY_FEATURES)}")
    cols = np.array([GEOMETRY_FEATURES.index(f) for f in features], dtype=np.int32)
    trees = [est.tree_ for est in forest.estimators_]
    k = len(forest.classes_)
    value = np.concatenate([t.value.reshape(t.node_count, -1)[:, :k] for t in trees])
    return ForestModel(
        tree_nodes=np.array([t.node_count for t in trees], dtype=np.int64),
        children_left=np.concatenate([t.children_left for t in trees]),
        children_right=np.concatenate([t.children_right for t in trees]),
        feature=np.concatenate([np.where(t.children_left >= 0, cols[np.maximum(t.feature, 0)],
                                         -2) for t in trees]),
        threshold=np.concatenate([t.threshold for t in trees]),
        value=value, names=list(names), ids=list(ids), settings=settings or {})


def frame_samples(lf: LabeledFrame, pixels: int, rng: np.random.Generator,
                  bilateral_kernel_px: int = 5, normal_smooth_px: int = 9,
                  context_fraction: float = 0.025,
                  camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M,
                  structure: bool = False, max_walls: int = 4,
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """Features and class ids of up to ``pixels`` labeled pixels with depth of one frame.

    Parameters
    ----------
    lf : LabeledFrame
    pixels : int
        Pixels drawn uniformly (all of them when there are fewer).
    rng : numpy.random.Generator
    bilateral_kernel_px, normal_smooth_px : int
        Cloud settings (those of the labeling).
    context_fraction, camera_height_m : float
        Feature settings (:func:`pcseg.crf.features.geometry.gravity_features`).
    structure : bool
        Also compute the structure features (the frame's wall search); otherwise they are 0.
    max_walls : int
        Most wall directions of the structure features.

    Returns
    -------
    x : (N, F) float32
    y : (N,) int32
        Class ids.
    n_labeled : int
        Labeled pixels with depth in the frame.
    """
    lab, normals, valid, points = lab_and_normals(lf.frame, bilateral_kernel_px,
                                                  normal_smooth_px)
    x, gravity = frame_features(lab, points, normals, valid, context_fraction, camera_height_m,
                                structure, max_walls)
    log.info("%s: gravity %s", lf.name, gravity.message)
    m = valid & (lf.labels != UNLABELED)
    idx = np.flatnonzero(m)
    if len(idx) > pixels:
        idx = np.sort(rng.choice(idx, pixels, replace=False))
    return x.reshape(-1, x.shape[2])[idx], lf.labels.reshape(-1)[idx].astype(np.int32), \
        int(m.sum())


def train_forest(frames: Iterable[LabeledFrame], kind: str, label_map: LabelMap | None = None,
                 trees: int = 40, max_depth: int = 16, min_samples_leaf: int = 20,
                 features: tuple[str, ...] = DEFAULT_FEATURES, forest_kind: str = "extra",
                 pixels_per_frame: int = 20000, min_pixels: int = 50,
                 bilateral_kernel_px: int = 5, normal_smooth_px: int = 9,
                 context_fraction: float = 0.025,
                 camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M,
                 min_probability: float = 1e-3, max_walls: int = 4, seed: int = 0,
                 structure_prior_weight: float | None = None,
                 structure_prior_cap: float | None = None,
                 structure_prior_keep_pictures: bool | None = None,
                 ) -> tuple[ForestModel, TrainingSummary]:
    """Fit a random forest over colour and gravity-aware geometry from labeled frames.

    Parameters
    ----------
    frames : iterable of LabeledFrame
        Streamed: one frame's images are held at a time, plus its samples.
    kind : str
        Label kind of the frames' labels.
    label_map : LabelMap, optional
        Merge applied to every frame's labels first.
    trees, max_depth, min_samples_leaf : int
        Forest size; leaves of at least ``min_samples_leaf`` samples keep the class
        fractions (the probabilities) smooth.
    features : tuple of str
        Which of :data:`GEOMETRY_FEATURES` the trees split on (default
        :data:`DEFAULT_FEATURES`).
    forest_kind : {"extra", "random"}
        :data:`FOREST_KINDS`: scikit-learn's ``ExtraTreesClassifier`` or
        ``RandomForestClassifier``.
    pixels_per_frame : int
        Labeled pixels sampled per frame.
    min_pixels : int
        Classes with fewer sampled pixels in all are left out (with a warning).
    bilateral_kernel_px, normal_smooth_px : int
        Cloud settings; keep those of :class:`pcseg.pipeline.LabelConfig`.
    context_fraction, camera_height_m : float
        Feature settings, stored in the model.
    min_probability : float
        p_min of the unaries ``-log max(p, p_min)``.
    max_walls : int
        Most wall directions of the structure features (stored in the model, so that the
        labeling searches for as many); the structure mode's default.
    seed : int
        Seeds the sampling and the forest.
    structure_prior_weight : float, optional
        Make the model a prior of the untrained structure mode with this weight w
        (:class:`pcseg.crf.forest.ForestPrior`, ``pcseg label --labels structure --model``):
        its ``-log p`` times w is added to the structure mode's unaries. Needs labels of
        the ``structure`` (or ``synth``) kind, after ``label_map``.
    structure_prior_cap : float, optional
        With ``structure_prior_weight``: the most nats by which the structure mode's
        unaries may rule a label out (None: no cap; see :class:`pcseg.crf.forest.ForestPrior`).
    structure_prior_keep_pictures : bool, optional
        With ``structure_prior_weight``: leave the prior off the pixels where the structure
        mode's picture rule raised the wall cost (:class:`pcseg.crf.forest.ForestPrior`'s
        ``keep_pictures``). Default (None): True with a weight, the choice of every fold
        of ``benchmarks/training_loo.py --task structure``.

    Returns
    -------
    model : ForestModel
    summary : TrainingSummary
    """
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    label_kind(kind)
    check_choice("forest kind", forest_kind, FOREST_KINDS)
    features = tuple(features)
    bad = [f for f in features if f not in GEOMETRY_FEATURES]
    if bad or not features or len(set(features)) != len(features):
        raise InputError(f"features {list(features)}: expected distinct names of "
                         f"{', '.join(GEOMETRY_FEATURES)}")
    cols = [GEOMETRY_FEATURES.index(f) for f in features]
    structure = any(f in STRUCTURE_FEATURES for f in features)
    out_kind, out_names = output_classes(kind, label_map)
    if structure_prior_weight is not None:
        if out_kind not in ("structure", "synth"):
            raise InputError(f"a structure prior is trained on structure labels (floor / "
                             f"ceiling / wall / other); these are {out_kind} labels (map them "
                             "with nyu13-to-structure or nyu40-to-structure)")
    check_prior_settings(structure_prior_weight, structure_prior_cap)
    if structure_prior_keep_pictures and structure_prior_weight is None:
        raise InputError("structure_prior_keep_pictures without a structure_prior_weight; "
                         "it is a setting of a structure prior")
    for name, v, lo in (("trees", trees, 1), ("max_depth", max_depth, 1),
                        ("min_samples_leaf", min_samples_leaf, 1),
                        ("pixels_per_frame", pixels_per_frame, 100), ("min_pixels", min_pixels, 1)):
        if not isinstance(v, (int, np.integer)) or v < lo:
            raise InputError(f"{name} is {v!r}; expected an integer >= {lo}")
    if trees > 500 or max_depth > 40:
        raise InputError(f"trees {trees}, max_depth {max_depth}; expected at most 500 trees of "
                         "depth 40 (the model file bounds)")
    rng = np.random.default_rng(seed)
    settings = {"context_fraction": float(context_fraction),
                "camera_height_m": float(camera_height_m),
                "min_probability": float(min_probability), "max_walls": int(max_walls)}
    if structure_prior_weight is not None:
        settings["structure_prior_weight"] = float(structure_prior_weight)
        settings["structure_prior_cap"] = None if structure_prior_cap is None \
            else float(structure_prior_cap)
        settings["structure_prior_keep_pictures"] = structure_prior_keep_pictures is not False
    summary = TrainingSummary(settings={"model": "forest", "bilateral_kernel_px":
                                        bilateral_kernel_px, "normal_smooth_px":
                                        normal_smooth_px, "trees": trees, "max_depth": max_depth,
                                        "min_samples_leaf": min_samples_leaf,
                                        "pixels_per_frame": pixels_per_frame,
                                        "forest_kind": forest_kind,
                                        "used_features": list(features), **settings})
    xs, ys = [], []
    counts = np.zeros(len(out_names), dtype=np.int64)
    for lf in frames:
        if lf.kind != kind:
            raise InputError(f"frame {lf.name} has {lf.kind} labels; expected {kind}")
        lf = lf.merged(label_map)
        x, y, n = frame_samples(lf, pixels_per_frame, rng, bilateral_kernel_px,
                                normal_smooth_px, context_fraction, camera_height_m,
                                structure, int(max_walls))
        xs.append(x)
        ys.append(y)
        counts += np.bincount(y, minlength=len(out_names))
        summary.frames.append(lf.name)
        log.info("%s: %d labeled pixels with depth, %d sampled", lf.name, n, len(y))
    if not summary.frames:
        raise InputError("no training frames; expected at least one labeled frame")
    keep = [c for c in range(1, len(out_names)) if counts[c] >= min_pixels]
    summary.skipped = [out_names[c] for c in range(1, len(out_names))
                       if 0 < counts[c] < min_pixels]
    if summary.skipped:
        log.warning("left out classes with fewer than %d sampled pixels: %s", min_pixels,
                    ", ".join(summary.skipped))
    if not keep:
        raise InputError(f"no class has {min_pixels} or more labeled pixels with depth in "
                         f"{len(summary.frames)} frames; expected labeled training data")
    x, y = np.concatenate(xs), np.concatenate(ys)
    sel = np.isin(y, keep)
    x, y = x[sel][:, cols], y[sel]
    make = ExtraTreesClassifier if forest_kind == "extra" else RandomForestClassifier
    forest = make(n_estimators=trees, max_depth=max_depth, min_samples_leaf=min_samples_leaf,
                  max_features="sqrt", n_jobs=1, random_state=seed)
    forest.fit(x, y)
    classes = [int(c) for c in forest.classes_]
    summary.pixels = {out_names[c]: int(counts[c]) for c in classes}
    model = forest_from_sklearn(forest, [out_names[c] for c in classes], classes, settings,
                                features)
    model.extra = {"label_kind": out_kind, "training": summary.to_dict()}
    log.info("trained a forest of %d trees (%d nodes) for %d classes on %d samples of %d "
             "frames", model.n_trees, int(model.tree_nodes.sum()), model.n_labels, len(y),
             len(summary.frames))
    return model, summary
