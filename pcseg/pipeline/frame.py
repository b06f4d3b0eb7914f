"""One frame end to end: depth -> organized cloud -> features -> energy -> multi-scale solve.

:func:`label_frame` is what the ``pcseg label`` application and the sequence runner call.
It returns arrays only; writing files is :mod:`pcseg.export`'s and :mod:`pcseg.render`'s.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from pcseg.crf import models
from pcseg.crf.energy import EnergyTerms, LabelTie, potts_weights
from pcseg.errors import InputError, check_choice
from pcseg import kernels
from pcseg.crf.baselines import PAIRWISE_BASELINES
from pcseg.crf.features import EDGE_MODES, POPCOUNT, compute_features, lbp_distance
from pcseg.cloud.organized import organized_cloud
from pcseg.crf.solvers import SOLVERS, solve

log = logging.getLogger(__name__)


@dataclass
class LabelConfig:
    """Parameters of the labeling (paper defaults).

    Attributes
    ----------
    beta : float
        Region Potts weight (C2, eq. 8).
    beta2 : float
        Inter-scale weight (C3, eq. 6).
    beta3 : float
        Inter-frame weight (C4, eq. 10).
    eps : float
        Relative Potts weight across an edge-region boundary.
    segments : int
        K, the number of unsupervised segments.
    levels : int
        Pyramid levels (1 = single scale).
    solver : {"icm", "expansion"}
    rounds : int
        Unsupervised rounds: solve, re-estimate the Gaussians, solve again.
    band_px : int or None
        Expansion only: below the coarsest level only pixels near a parent-label
        boundary (within this many pixels) or whose unaries disagree with the parent are
        re-solved; None re-solves every pixel (see :func:`pcseg.solvers.solve`). ICM
        finds those pixels by itself.
    warm_levels : int or None
        Pyramid levels for a frame that has the previous frame's labels (sequences);
        None uses ``levels``. 1 skips the coarse levels where the carried labeling has
        settled them already (faster; the inter-scale cliques then only act on the
        first frame).
    edges : {"both", "color", "normal", "none"}
        Which edge maps bound the regions.
    pairwise : str
        Name of the pairwise model in :data:`PAIRWISE` ("region": eq. 8, "potts": the
        plain Potts model of eq. 5).
    use_regions, use_lbp : bool
        Switch the two factors of eq. 8 (both off: the plain Potts CRF of eq. 5).
    bilateral_kernel_px : int
        Depth bilateral filter window (0 = off).
    normal_smooth_px : int
        Normal averaging window (0 = off).
    seed : int
        Seed of the k-means initialisation.
    """

    beta: float = 0.5
    beta2: float = 1.0
    beta3: float = 3.0
    eps: float = 0.05
    segments: int = 5
    levels: int = 3
    solver: str = "icm"
    rounds: int = 3
    band_px: int | None = 1
    warm_levels: int | None = None
    edges: str = "both"
    pairwise: str = "region"
    use_regions: bool = True
    use_lbp: bool = True
    bilateral_kernel_px: int = 5
    normal_smooth_px: int = 9
    seed: int = 0

    def __post_init__(self):
        check_choice("solver", self.solver, SOLVERS)
        check_choice("edge mode", self.edges, EDGE_MODES)
        check_choice("pairwise model", self.pairwise, PAIRWISE)
        for name in ("beta", "beta2", "beta3", "eps"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name} is {v}; expected a finite number >= 0")
        if not 1 <= self.segments <= 64:
            raise InputError(f"segments is {self.segments}; expected 1..64")
        if not 1 <= self.levels <= 8:
            raise InputError(f"levels is {self.levels}; expected 1..8")
        if self.band_px is not None and self.band_px < 0:
            raise InputError(f"band_px is {self.band_px}; expected None or >= 0")
        if self.warm_levels is not None and not 1 <= self.warm_levels <= 8:
            raise InputError(f"warm_levels is {self.warm_levels}; expected None or 1..8")
        if self.rounds < 1:
            raise InputError(f"rounds is {self.rounds}; expected at least 1")

    def to_dict(self):
        return asdict(self)


@dataclass
class FrameResult:
    """Everything computed for one frame.

    Attributes
    ----------
    labels : (H, W) int32
        Label index 0..K-1, -1 where depth is invalid.
    cloud : pcseg.geometry.OrganizedCloud
    features : pcseg.features.Features
    model : pcseg.models.ClassModel or another label model
        The model after the last round. A label model has ``n_labels``, ``names``,
        ``ids``, ``supervised``, ``unaries(features) -> (H, W, K)`` and
        ``refit(features, labels) -> model``.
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
    cloud: object
    features: object
    model: object
    energy: float
    parts: dict
    trace: list
    timings_ms: dict = field(default_factory=dict)
    level_ms: dict = field(default_factory=dict)

    @property
    def names(self):
        return self.model.names

    def output_labels(self):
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

    def label_counts(self):
        """Pixels per label, as {name: count}."""
        counts = np.bincount(self.labels[self.labels >= 0], minlength=self.model.n_labels)
        return {self.model.names[k]: int(c) for k, c in enumerate(counts)}


def _region_weights(features, config, use_regions=True, use_lbp=True):
    use_regions, use_lbp = use_regions and config.use_regions, use_lbp and config.use_lbp
    if kernels.AVAILABLE:
        h, w = features.valid.shape
        w_right = np.empty((h, w - 1), np.float32)
        w_down = np.empty((h - 1, w), np.float32)
        kernels.region_potts(features.regions, features.lbp, features.valid, config.beta,
                             config.eps, use_regions, use_lbp, POPCOUNT, w_right, w_down)
        return w_right, w_down
    d_right, d_down = lbp_distance(features.lbp)
    return potts_weights(features.regions, d_right, d_down, features.valid, config.beta,
                         config.eps, use_regions, use_lbp)


# Pairwise models by name: each maps (features, config) to (w_right, w_down) with beta in.
PAIRWISE = {
    "region": _region_weights,                                              # eq. 8
    "potts": lambda f, c: _region_weights(f, c, use_regions=False, use_lbp=False),  # eq. 5
    **PAIRWISE_BASELINES,                       # Lai's convexity, Guan's plane (Table I)
}


def pairwise_weights(features, config):
    """Edge weights of the pairwise model named by ``config.pairwise``."""
    return PAIRWISE[config.pairwise](features, config)


def build_terms(features, model, config, prev_labels=None):
    """The finest-level energy terms of one frame.

    Parameters
    ----------
    features : pcseg.features.Features
    model : label model
        See :class:`FrameResult`.
    config : LabelConfig
    prev_labels : (H, W) int32, optional
        Previous frame's labels (warped or not), -1 where there is no clique.

    Returns
    -------
    EnergyTerms
    """
    f = features
    if hasattr(model, "unaries_and_argmin"):
        unary, best = model.unaries_and_argmin(f)
    else:
        unary, best = model.unaries(f), None
    w_right, w_down = pairwise_weights(f, config)
    ties = []
    if prev_labels is not None and config.beta3 > 0:
        if prev_labels.shape != f.valid.shape:
            raise InputError(f"previous labels have shape {prev_labels.shape}; expected "
                             f"{f.valid.shape}")
        ties.append(LabelTie(np.where(prev_labels < model.n_labels, prev_labels, -1)
                             .astype(np.int32), config.beta3, "inter-frame"))
    return EnergyTerms(unary, w_right, w_down, f.valid, ties, best=best)


class _Timer:
    def __init__(self):
        self.ms = {}

    def __call__(self, name):
        timer = self

        class _Stage:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                timer.ms[name] = timer.ms.get(name, 0.0) + (time.perf_counter() - self.t0) * 1e3

        return _Stage()


def frame_inputs(frame, config=None):
    """The organized cloud and features of a frame, as :func:`label_frame` computes them.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : LabelConfig, optional

    Returns
    -------
    cloud : pcseg.geometry.OrganizedCloud
    features : pcseg.features.Features
    timings_ms : dict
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
    return cloud, feats, timer.ms


def label_frame(frame, config=None, model=None, prev_labels=None, init=None, inputs=None):
    """Label one RGB-D frame.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : LabelConfig, optional
    model : label model, optional
        A supervised model (kept fixed), or the previous frame's unsupervised model to
        carry label identities along a sequence (re-estimated); see :class:`FrameResult`.
        Default: k-means.
    prev_labels : (H, W) int32, optional
        Previous frame's labels for the inter-frame term.
    init : (H, W) int32, optional
        Warm start for the solver.
    inputs : tuple, optional
        ``frame_inputs(frame, config)`` when the caller already computed them (for
        example to build a structure model from the features).

    Returns
    -------
    FrameResult
    """
    config = config or LabelConfig()
    cloud, feats, ms = inputs if inputs is not None else frame_inputs(frame, config)
    timer = _Timer()
    timer.ms.update(ms)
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
    result = None
    for r in range(rounds):
        with timer("energy terms"):
            terms = build_terms(feats, model, config, prev_labels)
        with timer("solve"):
            result = solve(terms, config.solver, levels, config.beta2, init,
                           band_px=config.band_px)
        trace.extend((r, lvl, e) for lvl, e in result.trace)
        init = result.labels
        if not supervised and r < rounds - 1:
            with timer("class models"):
                model = model.refit(feats, result.labels)
    log.info("%s: energy %.1f (%s), %s", frame.name, result.energy, config.solver,
             ", ".join(f"{k} {v:.0f} ms" for k, v in timer.ms.items()))
    return FrameResult(result.labels, cloud, feats, model, result.energy, result.parts, trace,
                       timer.ms, result.level_ms)
