"""Per-pixel features and edge regions of one frame (Hamedani & Harati 2014, section IV).

Modules, in data-flow order: :mod:`~pcseg.crf.features.color` (Lab colour),
:mod:`~pcseg.crf.features.lbp` (8-neighbour LBP codes and their distance D_LBP),
:mod:`~pcseg.crf.features.thresholds` (Otsu, plain and masked; the median of a grey
image), :mod:`~pcseg.crf.features.edges` (normal-angle edge strength, Canny colour
edges), :mod:`~pcseg.crf.features.regions` (edge regions: components of the non-edge
pixels, edge pixels joined to the nearest one) and :mod:`~pcseg.crf.features.frame`
(:class:`Features` and :func:`compute_features`, which joins them for the energy). Each
numba kernel sits beside its numpy reference; :mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from pcseg.crf.features.color import lab_color
from pcseg.crf.features.edges import color_edges, gray_edges, normal_edge_strength
from pcseg.crf.features.frame import EDGE_MODES, Features, compute_features
from pcseg.crf.features.lbp import POPCOUNT, lbp_codes, lbp_distance
from pcseg.crf.features.regions import edge_regions
from pcseg.crf.features.thresholds import masked_otsu_threshold, median_u8, otsu_threshold

__all__ = [
    "lab_color",
    "POPCOUNT", "lbp_codes", "lbp_distance",
    "otsu_threshold", "masked_otsu_threshold", "median_u8",
    "normal_edge_strength", "color_edges", "gray_edges",
    "edge_regions",
    "EDGE_MODES", "Features", "compute_features",
]
