"""The labeling's parameters: :class:`LabelConfig` (the paper's values as defaults)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from pcseg.crf.features import EDGE_MODES
from pcseg.crf.pairwise import PAIRWISE
from pcseg.crf.solvers import SOLVERS
from pcseg.errors import InputError, check_choice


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

    def to_dict(self) -> dict[str, object]:
        """The parameters as a JSON-ready dict."""
        return asdict(self)
