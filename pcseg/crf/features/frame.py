"""All features of one frame, as the energy reads them (Hamedani & Harati 2014, IV).

:func:`compute_features` joins the per-pixel features of the sibling modules into one
:class:`Features`: the Lab colour and camera-frame normals that feed the Gaussian
unaries, the LBP codes whose distance weights the smoothing cliques, and the edge
regions bounded by the selected edge maps (``edge_mode``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from pcseg.crf.features.color import lab_color
from pcseg.crf.features.edges import gray_edges, normal_edge_strength
from pcseg.crf.features.lbp import lbp_codes
from pcseg.crf.features.regions import edge_regions
from pcseg.crf.features.thresholds import masked_otsu_threshold
from pcseg.errors import check_choice

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud

#: Which edge maps bound the regions, for :func:`compute_features` and ``--edges``.
EDGE_MODES = ("both", "color", "normal", "none")


@dataclass
class Features:
    """Everything the energy needs from one frame.

    Attributes
    ----------
    lab : (H, W, 3) float32
        CIE Lab (L in [0, 100]).
    points : (H, W, 3) float32, metres
        Camera-frame points (0 where invalid).
    normals : (H, W, 3) float32
        Unit normals, camera frame.
    valid : (H, W) bool
    lbp : (H, W) uint8
        8-neighbour LBP codes of the grey image.
    normal_strength : (H, W) float32
        Normal-angle edge strength in [0, 2].
    edges : (H, W) bool
        Union of the selected edge maps.
    regions : (H, W) int32
        Edge-region id per pixel, -1 where invalid.
    """

    lab: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    lbp: np.ndarray
    normal_strength: np.ndarray
    edges: np.ndarray
    regions: np.ndarray

    @property
    def n_regions(self) -> int:
        """Number of edge regions (ids 0..n_regions-1)."""
        return int(self.regions.max()) + 1 if self.regions.size else 0


def compute_features(color: np.ndarray, cloud: OrganizedCloud,
                     edge_mode: str = "both") -> Features:
    """All features of one frame.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB
    cloud : pcseg.cloud.organized.OrganizedCloud
    edge_mode : {"both", "color", "normal", "none"}
        Which edge maps bound the regions ("none": one region, the plain LBP-weighted Potts).

    Returns
    -------
    Features
    """
    check_choice("edge mode", edge_mode, EDGE_MODES)
    valid = cloud.valid
    lab = lab_color(color)
    gray = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY)
    strength = normal_edge_strength(cloud.normals, valid)
    edges = np.zeros(valid.shape, dtype=bool)
    if edge_mode in ("both", "normal"):
        edges |= valid & (strength > masked_otsu_threshold(strength, valid))
    if edge_mode in ("both", "color"):
        edges |= gray_edges(gray)
    regions = edge_regions(edges, valid)
    return Features(lab, cloud.points, cloud.normals, valid, lbp_codes(gray), strength, edges,
                    regions)
