"""The labeling's parameters: :class:`LabelConfig`, and its presets :data:`PRESETS`.

Two presets: ``"paper"`` is Hamedani & Harati's parameters as they stand (beta 0.5, beta2
1, beta3 3, five segments) on the plain Gaussian negative log-likelihood; ``"default"``
keeps those weights and divides the Gaussian class models' unaries by the unary temperature
``T`` (:mod:`pcseg.crf.models`), so that one Potts edge is worth a few units of a pixel's
unary margin instead of a fraction of a percent of it; the inter-scale tie keeps its
strength against the untempered unaries (:meth:`LabelConfig.inter_scale_weight`: ``beta2 /
T``). ``T`` was chosen on validation data
only (synthetic rooms and leave-one-frame-out over the labeled NYU frames; the procedure
is :func:`pcseg.evaluation.ablation.quality.choose_temperature`, the numbers are
``benchmarks/segments_quality.py``'s). The temperature is the only field the presets set:
the betas, ``eps`` and the rest are shared with the structure mode, whose geometric unaries
are not tempered, so the structure labeling is the same under both presets.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from pcseg.crf.features import EDGE_MODES
from pcseg.crf.pairwise import PAIRWISE
from pcseg.crf.solvers import SOLVERS
from pcseg.errors import InputError, check_choice

#: Unary temperature of the ``"default"`` preset (see the module docstring).
DEFAULT_TEMPERATURE = 12.0

#: The presets: name -> the values of the fields a preset sets (:data:`PRESET_FIELDS`).
PRESETS: dict[str, dict[str, float]] = {
    "default": {"unary_temperature": DEFAULT_TEMPERATURE},
    "paper": {"unary_temperature": 1.0},
}
#: The fields whose value comes from the preset unless given.
PRESET_FIELDS = ("unary_temperature",)


@dataclass
class LabelConfig:
    """Parameters of the labeling.

    ``LabelConfig()`` is the ``"default"`` preset, ``LabelConfig(preset="paper")`` (or
    :meth:`paper`) the paper's; any field given explicitly wins over the preset.

    Attributes
    ----------
    preset : {"default", "paper"}
        Where :data:`PRESET_FIELDS` come from when not given (:data:`PRESETS`).
    unary_temperature : float or None
        T > 0: the unaries of Gaussian class models (k-means segments, ``--model`` files)
        are divided by it, ``U = D / T`` (:mod:`pcseg.crf.models`); other label models
        (structure) are not affected; the inter-scale tie of such a model weighs ``beta2
        / T`` (:meth:`inter_scale_weight`). None: the preset's (:data:`PRESETS`); always a
        float after construction.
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
        re-solved; None re-solves every pixel (see :func:`pcseg.crf.solvers.solve`). ICM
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

    preset: str = "default"
    unary_temperature: float | None = None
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
        check_choice("preset", self.preset, PRESETS)
        for name in PRESET_FIELDS:
            if getattr(self, name) is None:
                setattr(self, name, PRESETS[self.preset][name])
        t = self.unary_temperature
        if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0):
            raise InputError(f"unary_temperature is {t}; expected a finite number > 0")
        self.unary_temperature = float(t)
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

    @classmethod
    def paper(cls, **overrides: object) -> LabelConfig:
        """The paper's parameters (the ``"paper"`` preset), with ``overrides``."""
        return cls(preset="paper", **overrides)

    def with_preset(self, preset: str) -> LabelConfig:
        """The same parameters with :data:`PRESET_FIELDS` taken from another preset.

        Parameters
        ----------
        preset : {"default", "paper"}

        Returns
        -------
        LabelConfig
        """
        check_choice("preset", preset, PRESETS)
        return replace(self, preset=preset, **{name: None for name in PRESET_FIELDS})

    def temperature_of(self, model: object) -> float:
        """The unary temperature that applies to ``model``: :attr:`unary_temperature` for a
        Gaussian :class:`pcseg.crf.models.ClassModel`, 1 for any other label model."""
        from pcseg.crf.models import ClassModel
        return self.unary_temperature if isinstance(model, ClassModel) else 1.0

    def inter_scale_weight(self, model: object) -> float:
        """The inter-scale tie's weight in the units of ``model``'s unaries.

        ``beta2 / T`` (:meth:`temperature_of`): the tie keeps its strength against the
        untempered unaries. It ties a pixel to its parent's coarse label, a device of the
        coarse-to-fine solve rather than a prior on the labeling; tempered along with the
        Potts weights it would pin the fine labels to the blocky coarse ones (measured:
        lower boundary F and purity on the NYU frames, ``benchmarks/segments_quality.py``).
        With ``T = 1`` (the paper preset, and every non-Gaussian model) it is ``beta2``.
        """
        return self.beta2 / self.temperature_of(model)

    def to_dict(self) -> dict[str, object]:
        """The parameters as a JSON-ready dict."""
        return asdict(self)


def preset_names() -> tuple[str, ...]:
    """The preset names, for option tables and messages."""
    return tuple(PRESETS)
