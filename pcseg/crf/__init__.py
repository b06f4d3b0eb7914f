"""The multi-scale CRF of one frame: features, energy terms and their minimisation.

Modules, in data-flow order: :mod:`~pcseg.crf.features` (per-pixel Lab colour, normals,
LBP codes, edge maps and edge regions: :class:`Features`), :mod:`~pcseg.crf.models`
(Gaussian class models and the unaries of eq. 9), :mod:`~pcseg.crf.pairwise` (Potts edge
weights: the region/LBP model of eq. 8, plain Potts, and the Table I baselines of
:mod:`~pcseg.crf.baselines`, all named in :data:`PAIRWISE`), :mod:`~pcseg.crf.energy`
(:class:`EnergyTerms`, label ties and :func:`energy`), :mod:`~pcseg.crf.pyramid` (the Haar
pyramid of the terms) and :mod:`~pcseg.crf.solvers` (ICM, alpha-expansion and the
top-down multi-scale :func:`solve`). Kernels sit beside their numpy references;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from pcseg.crf.energy import (
    EnergyTerms,
    LabelTie,
    energy,
    energy_parts,
    start_labels,
    tie_unary,
    tied_argmin,
)
from pcseg.crf.features import EDGE_MODES, Features, compute_features
from pcseg.crf.models import ClassModel, kmeans_init, load_model, save_model, unaries
from pcseg.crf.pairwise import (
    PAIRWISE,
    pairwise_weights,
    potts_weights,
    region_potts,
    region_weights,
)
from pcseg.crf.pyramid import build_pyramid, coarsen, downsample_labels, upsample_labels
from pcseg.crf.solvers import SOLVERS, SolveResult, alpha_expansion, icm, solve

__all__ = [
    # features
    "EDGE_MODES", "Features", "compute_features",
    # class models and unaries
    "ClassModel", "kmeans_init", "load_model", "save_model", "unaries",
    # pairwise models
    "PAIRWISE", "pairwise_weights", "potts_weights", "region_potts", "region_weights",
    # energy
    "EnergyTerms", "LabelTie", "energy", "energy_parts", "start_labels", "tie_unary",
    "tied_argmin",
    # pyramid
    "build_pyramid", "coarsen", "downsample_labels", "upsample_labels",
    # solvers
    "SOLVERS", "SolveResult", "alpha_expansion", "icm", "solve",
]
