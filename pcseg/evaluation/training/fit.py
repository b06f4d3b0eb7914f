"""Fitting supervised class models: per-class Gaussians from labeled RGB-D frames.

The features are exactly those the energy's unaries use (:mod:`pcseg.crf.models`): Lab
colour and unit camera-frame normals of the organized cloud, computed with the same depth
bilateral filter and normal smoothing as :func:`pcseg.pipeline.label_frame`
(:func:`lab_and_normals`). Per class up to ``components`` diagonal Gaussians over them are
estimated (k-means on the class's standardised features, then one Gaussian per cluster,
with the standard-deviation floors of :func:`pcseg.crf.models.fit`) from the valid
labeled pixels of all frames, streamed one frame at a time (:func:`train`). Each Gaussian
is one label of a :class:`pcseg.crf.models.ClassModel` whose ``id`` is the class id
(components of one class share it); :func:`class_ids` maps a labeling back to class ids.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from scipy.cluster.vq import kmeans2

from pcseg.cloud.organized import organized_cloud
from pcseg.crf import models
from pcseg.crf.features import lab_color
from pcseg.errors import InputError
from pcseg.evaluation.training.frames import LabeledFrame
from pcseg.evaluation.training.kinds import UNLABELED, label_kind
from pcseg.evaluation.training.label_maps import LabelMap
from pcseg.io.frame import Frame

log = logging.getLogger(__name__)

__all__ = ["TrainingSummary", "class_ids", "lab_and_normals", "train"]


@dataclass
class TrainingSummary:
    """What a model was trained on.

    Attributes
    ----------
    frames : list of str
        Names of the training frames.
    pixels : dict of str to int
        Training pixels per class name.
    skipped : list of str
        Classes present in fewer than ``min_pixels`` pixels, left out of the model.
    settings : dict
        Feature settings (depth bilateral filter, normal smoothing).
    """

    frames: list[str] = field(default_factory=list)
    pixels: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``training`` entry of a model file."""
        return {"frames": list(self.frames), "pixels": dict(self.pixels),
                "skipped_classes": list(self.skipped), "features": dict(self.settings)}


def lab_and_normals(frame: Frame, bilateral_kernel_px: int = 5, normal_smooth_px: int = 9,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lab colour and normals (with validity and points) exactly as the labeling computes them.

    Parameters
    ----------
    frame : pcseg.io.frame.Frame
    bilateral_kernel_px : int
        Depth bilateral filter of the organized cloud.
    normal_smooth_px : int
        Normal smoothing of the organized cloud.

    Returns
    -------
    lab : (H, W, 3) float32
    normals : (H, W, 3) float32
    valid : (H, W) bool
    points : (H, W, 3) float32, metres
    """
    cloud = organized_cloud(frame.depth_m, frame.intrinsics, bilateral_kernel_px,
                            normal_smooth_px=normal_smooth_px)
    return lab_color(frame.color), cloud.normals, cloud.valid, cloud.points


def _components(x: np.ndarray, k: int, seed: int) -> np.ndarray:
    """Split the (N, 6) samples of one class into ``k`` k-means groups (standardised)."""
    if k <= 1:
        return np.zeros(len(x), dtype=np.int64)
    sd = np.maximum(x.std(axis=0), 1e-6)
    z = (x - x.mean(axis=0)) / sd
    _, assign = kmeans2(z, k, minit="++", seed=np.random.default_rng(seed), iter=20)
    return assign


def output_classes(kind: str, label_map: LabelMap | None) -> tuple[str, tuple[str, ...]]:
    """The label kind a model trained on ``kind`` frames predicts, and its class names.

    Parameters
    ----------
    kind : str
        Label kind of the training frames (``nyu13``, ``structure``, ...).
    label_map : LabelMap or None
        Merge applied to the frames' labels; it must map ``kind``.

    Returns
    -------
    out_kind : str
    names : tuple of str
        Class names by class id (id 0 is the unlabeled class).
    """
    if label_map is None:
        return kind, label_kind(kind)
    if label_map.source != kind:
        raise InputError(f"{label_map.name} maps {label_map.source} labels; the frames "
                         f"have {kind} labels")
    return label_map.target, label_kind(label_map.target)


def train(frames: Iterable[LabeledFrame], kind: str, label_map: LabelMap | None = None,
          components: int = 3, min_pixels: int = 50, bilateral_kernel_px: int = 5,
          normal_smooth_px: int = 9, samples_per_class: int = 5000,
          seed: int = 0) -> tuple[models.ClassModel, TrainingSummary]:
    """Fit Gaussians over (Lab colour, camera normal) per class, optionally several per class.

    A class whose pixels form several clusters (furniture of different colours, walls of
    different directions) is badly served by one diagonal Gaussian, so each class gets up
    to ``components`` Gaussians found by k-means on its standardised features. Every
    component becomes one label of the model, with the class id as its ``id`` (labels
    sharing an id are one class; :func:`class_ids` maps a labeling to class ids), so the
    model file is the ordinary format of :mod:`pcseg.crf.models`.

    Parameters
    ----------
    frames : iterable of LabeledFrame
        Streamed: one frame is held at a time (plus at most ``samples_per_class`` pixels
        per class and frame).
    kind : str
        Label kind of the frames' labels.
    label_map : LabelMap, optional
        Merge applied to every frame's labels first; the model's classes are then of
        ``label_map.target``.
    components : int
        Gaussians per class (fewer for classes with under 100 pixels per component).
    min_pixels : int
        Classes with fewer valid labeled pixels in all are left out (with a warning).
    bilateral_kernel_px, normal_smooth_px : int
        Feature settings; keep the defaults of :class:`pcseg.pipeline.LabelConfig` so that
        the labeling sees the same features.
    samples_per_class : int
        Pixels of each class kept per frame (uniformly at random) for the fit.
    seed : int
        Seeds the sampling and k-means.

    Returns
    -------
    model : pcseg.crf.models.ClassModel
        Supervised; ``ids`` are class ids (repeated for the components of a class),
        ``names`` the class names (``wall#2`` for a class's second component).
    summary : TrainingSummary
    """
    label_kind(kind)
    out_kind, out_names = output_classes(kind, label_map)
    if min_pixels < 1:
        raise InputError(f"min_pixels is {min_pixels}; expected at least 1")
    if not 1 <= components <= 16:
        raise InputError(f"components is {components}; expected 1..16 Gaussians per class")
    if samples_per_class < 10:
        raise InputError(f"samples_per_class is {samples_per_class}; expected at least 10")
    rng = np.random.default_rng(seed)
    n = len(out_names)
    counts = np.zeros(n, dtype=np.int64)
    samples = [[] for _ in range(n)]
    summary = TrainingSummary(settings={"bilateral_kernel_px": bilateral_kernel_px,
                                        "normal_smooth_px": normal_smooth_px,
                                        "components": components})
    for lf in frames:
        if lf.kind != kind:
            raise InputError(f"frame {lf.name} has {lf.kind} labels; expected {kind}")
        lf = lf.merged(label_map)
        lab, normals, valid, _ = lab_and_normals(lf.frame, bilateral_kernel_px, normal_smooth_px)
        m = valid & (lf.labels != UNLABELED)
        y = lf.labels[m]
        x = np.concatenate([lab[m], normals[m]], axis=1).astype(np.float32)
        counts += np.bincount(y, minlength=n)
        for c in np.unique(y):
            xc = x[y == c]
            if len(xc) > samples_per_class:
                xc = xc[rng.choice(len(xc), samples_per_class, replace=False)]
            samples[c].append(xc)
        summary.frames.append(lf.name)
        log.info("%s: %d labeled pixels with depth", lf.name, int(m.sum()))
    if not summary.frames:
        raise InputError("no training frames; expected at least one labeled frame")
    keep = [c for c in range(1, n) if counts[c] >= min_pixels]
    summary.skipped = [out_names[c] for c in range(1, n) if 0 < counts[c] < min_pixels]
    if summary.skipped:
        log.warning("left out classes with fewer than %d pixels: %s", min_pixels,
                    ", ".join(summary.skipped))
    if not keep:
        raise InputError(f"no class has {min_pixels} or more labeled pixels with depth in "
                         f"{len(summary.frames)} frames; expected labeled training data")
    means, stds, ids, names = [], [], [], []
    for c in keep:
        x = np.concatenate(samples[c]).astype(np.float64)
        k = int(min(components, max(1, len(x) // 100)))
        assign = _components(x, k, seed + c)
        groups = [x[assign == j] for j in range(k)]
        groups = [g for g in groups if len(g) >= 10] or [x]
        for j, g in enumerate(sorted(groups, key=len, reverse=True)):
            means.append(g.mean(axis=0))
            stds.append(g.std(axis=0))
            ids.append(c)
            names.append(out_names[c] if len(groups) == 1 else f"{out_names[c]}#{j + 1}")
    mean, std = np.array(means), np.array(stds)
    std[:, :3] = np.maximum(std[:, :3], models.MIN_COLOR_STD)
    std[:, 3:] = np.maximum(std[:, 3:], models.MIN_NORMAL_STD)
    summary.pixels = {out_names[c]: int(counts[c]) for c in keep}
    model = models.ClassModel(mean[:, :3], std[:, :3], mean[:, 3:], std[:, 3:], names, ids,
                              supervised=True)
    log.info("trained %d Gaussians for %d classes on %d frames", model.n_labels, len(keep),
             len(summary.frames))
    return model, summary


def class_ids(labels: np.ndarray, model: models.ClassModel) -> np.ndarray:
    """Label indices of a supervised labeling -> class ids (-1 stays -1).

    Parameters
    ----------
    labels : (H, W) int32
        0..K-1, -1 where invalid.
    model : pcseg.crf.models.ClassModel
        The supervised model that made the labeling.

    Returns
    -------
    (H, W) int32
    """
    lut = np.asarray(list(model.ids) + [-1], dtype=np.int32)
    return lut[np.where(labels >= 0, labels, len(model.ids))]
