"""One frame end to end: depth -> organized cloud -> features -> energy -> multi-scale solve.

:func:`label_frame` is what ``pcseg.label``, the ``pcseg label`` command and the sequence
runner call. It returns arrays only; writing files is :mod:`pcseg.output`'s.
"""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from pcseg.cloud.organized import OrganizedCloud, organized_cloud
from pcseg.crf import models
from pcseg.crf.energy import EnergyTerms, LabelTie
from pcseg.crf.features import Features, compute_features
from pcseg.crf.pairwise import pairwise_weights
from pcseg.crf.solvers import solve
from pcseg.errors import InputError
from pcseg.io import Frame
from pcseg.pipeline.config import LabelConfig

log = logging.getLogger(__name__)


class LabelModel(Protocol):
    """What :func:`label_frame` needs of a label model.

    :class:`pcseg.crf.models.ClassModel` (Gaussian class models, unsupervised or trained)
    and :class:`pcseg.structure.StructureModel` are the two kinds.
    """

    n_labels: int
    names: list[str]
    ids: list[int]
    supervised: bool

    def unaries(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 unary costs."""

    def refit(self, features: Features, labels: np.ndarray) -> LabelModel:
        """The model re-estimated from a labeling."""


class FrameInputs(NamedTuple):
    """The organized cloud and features of a frame, as :func:`label_frame` uses them."""

    cloud: OrganizedCloud
    features: Features
    timings_ms: dict[str, float]


@dataclass
class FrameResult:
    """Everything computed for one frame.

    Attributes
    ----------
    labels : (H, W) int32
        Label index 0..K-1, -1 where depth is invalid.
    cloud : pcseg.cloud.organized.OrganizedCloud
    features : pcseg.crf.features.Features
    model : LabelModel
        The model after the last round.
    energy : float
    parts : dict
        Energy split into unary, pairwise and ties.
    trace : list of (round, level, energy)
    timings_ms : dict
        Milliseconds per stage.
    level_ms : dict
        Milliseconds per pyramid level of the last solve.
    """

    labels: np.ndarray
    cloud: OrganizedCloud
    features: Features
    model: LabelModel
    energy: float
    parts: dict[str, float]
    trace: list[tuple[int, int, float]]
    timings_ms: dict[str, float] = field(default_factory=dict)
    level_ms: dict[int, float] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """The model's label names."""
        return self.model.names

    def output_labels(self) -> tuple[np.ndarray, list[str]]:
        """Labels and names as written to files.

        A trained model may hold several Gaussians (components) of one class, sharing the
        class id; they are merged into one output label per class here (in the order of
        first appearance). Other models' labels are returned as they are.

        Returns
        -------
        labels : (H, W) int32
        names : list of str
        """
        ids = list(self.model.ids)
        if not self.model.supervised or len(set(ids)) == len(ids):
            return self.labels, list(self.names)
        classes = list(dict.fromkeys(ids))
        lut = np.array([classes.index(i) for i in ids], dtype=np.int32)
        names = [self.names[ids.index(c)].split("#")[0] for c in classes]
        return np.where(self.labels >= 0, lut[np.maximum(self.labels, 0)], -1), names

    def label_counts(self) -> dict[str, int]:
        """Pixels per label, as {name: count}."""
        counts = np.bincount(self.labels[self.labels >= 0], minlength=self.model.n_labels)
        return {self.model.names[k]: int(c) for k, c in enumerate(counts)}


def build_terms(features: Features, model: LabelModel, config: LabelConfig,
                prev_labels: np.ndarray | None = None) -> EnergyTerms:
    """The finest-level energy terms of one frame.

    Parameters
    ----------
    features : pcseg.crf.features.Features
    model : LabelModel
    config : LabelConfig
    prev_labels : (H, W) int32, optional
        Previous frame's labels (warped or not), -1 where there is no clique.

    Returns
    -------
    EnergyTerms
    """
    f = features
    if isinstance(model, models.ClassModel):
        # Only Gaussian class models are tempered (pcseg.crf.models: U = D / T).
        unary, best = model.unaries_and_argmin(f, config.unary_temperature)
    elif hasattr(model, "unaries_and_argmin"):
        unary, best = model.unaries_and_argmin(f)
    else:
        unary, best = model.unaries(f), None
    w_right, w_down = pairwise_weights(f, config)
    ties = []
    if prev_labels is not None and config.beta3 > 0:
        if prev_labels.shape != f.valid.shape:
            raise InputError(f"previous labels have shape {prev_labels.shape}; expected "
                             f"{f.valid.shape}")
        ref = prev_labels
        # Labels the model no longer has are no tie; a max pass finds there are none
        # (the usual case) in a tenth of the time of the masked copy. Not copied
        # otherwise: the terms' arrays are never changed in place.
        if ref.size and ref.max() >= model.n_labels:
            ref = np.where(ref < model.n_labels, ref, -1)
        ties.append(LabelTie(ref.astype(np.int32, copy=False), config.beta3, "inter-frame"))
    return EnergyTerms(unary, w_right, w_down, f.valid, ties, best=best)


class _Timer:
    """Milliseconds per named stage, summed over repeated stages."""

    def __init__(self, ms: dict[str, float] | None = None):
        self.ms = dict(ms or {})

    @contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.ms[name] = self.ms.get(name, 0.0) + (time.perf_counter() - t0) * 1e3


def frame_inputs(frame: Frame, config: LabelConfig | None = None) -> FrameInputs:
    """The organized cloud and features of a frame, as :func:`label_frame` computes them.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : LabelConfig, optional

    Returns
    -------
    FrameInputs
        ``(cloud, features, timings_ms)``.
    """
    config = config or LabelConfig()
    timer = _Timer()
    with timer("organize+normals"):
        cloud = organized_cloud(frame.depth_m, frame.intrinsics, config.bilateral_kernel_px,
                                normal_smooth_px=config.normal_smooth_px)
    if not cloud.valid.any():
        raise InputError(f"{frame.name}: no pixel has both a depth and a normal")
    with timer("features+regions"):
        feats = compute_features(frame.color, cloud, config.edges)
    return FrameInputs(cloud, feats, timer.ms)


def label_frame(frame: Frame, config: LabelConfig | None = None,
                model: LabelModel | None = None, prev_labels: np.ndarray | None = None,
                init: np.ndarray | None = None,
                inputs: FrameInputs | None = None) -> FrameResult:
    """Label one RGB-D frame.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : LabelConfig, optional
    model : LabelModel, optional
        A supervised model (kept fixed), or the previous frame's unsupervised model to
        carry label identities along a sequence (re-estimated). Default: k-means.
    prev_labels : (H, W) int32, optional
        Previous frame's labels for the inter-frame term.
    init : (H, W) int32, optional
        Warm start for the solver.
    inputs : FrameInputs, optional
        ``frame_inputs(frame, config)`` when the caller already computed them (for
        example to build a structure model from the features).

    Returns
    -------
    FrameResult
    """
    config = config or LabelConfig()
    cloud, feats, ms = inputs if inputs is not None else frame_inputs(frame, config)
    timer = _Timer(ms)
    supervised = model is not None and model.supervised
    with timer("class models"):
        if model is None:
            model, labels0 = models.kmeans_init(feats.lab, feats.normals, feats.valid,
                                                config.segments, config.seed)
            init = labels0 if init is None else init
    rounds = 1 if supervised else config.rounds
    levels = config.warm_levels if prev_labels is not None and config.warm_levels else \
        config.levels
    trace = []
    result = terms = None
    for r in range(rounds):
        # The last round's terms (about 40 bytes a pixel at K = 5) go before this round's
        # are built, not after: otherwise both are held at the peak of a frame.
        terms = None
        with timer("energy terms"):
            terms = build_terms(feats, model, config, prev_labels)
        with timer("solve"):
            result = solve(terms, config.solver, levels, config.inter_scale_weight(model), init,
                           band_px=config.band_px)
        trace.extend((r, lvl, e) for lvl, e in result.trace)
        init = result.labels
        if not supervised and r < rounds - 1:
            with timer("class models"):
                model = model.refit(feats, result.labels)
    if log.isEnabledFor(logging.INFO):  # the stage list is built only when it is logged
        log.info("%s: energy %.1f (%s), %s", frame.name, result.energy, config.solver,
                 ", ".join(f"{k} {v:.0f} ms" for k, v in timer.ms.items()))
    return FrameResult(result.labels, cloud, feats, model, result.energy, result.parts, trace,
                       timer.ms, result.level_ms)
