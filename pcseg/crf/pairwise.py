"""Pairwise models: Potts edge weights between 4-neighbours, ``beta`` included.

The paper's region potential (C2, eq. 8) weights a clique by whether both pixels lie in the
same edge region and by how alike their LBP textures are::

    w_rs = beta * ([R_r == R_s] (1 - D_LBP(r, s)) + eps [R_r != R_s])

with both factors off it is the plain Potts model of eq. 5 (``w_rs = beta``). The models
of the methods Table I compares against live in :mod:`pcseg.crf.baselines`. Every model
maps (features, config) to ``(w_right (H, W-1), w_down (H-1, W))``; :data:`PAIRWISE`
names them for :class:`pcseg.pipeline.config.LabelConfig`'s ``pairwise`` option.

The region weights of a frame have a numba kernel beside their numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.crf.baselines import PAIRWISE_BASELINES
from pcseg.crf.features import POPCOUNT, Features, lbp_distance

if TYPE_CHECKING:
    from pcseg.pipeline.config import LabelConfig


def potts_weights(regions: np.ndarray, lbp_right: np.ndarray, lbp_down: np.ndarray,
                  valid: np.ndarray, beta: float = 0.5, eps: float = 0.05,
                  use_regions: bool = True,
                  use_lbp: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Region/LBP-weighted Potts edge weights (eq. 8), beta included.

    ``w_rs = beta * ([R_r == R_s] (1 - D_LBP(r, s)) + eps [R_r != R_s])``; with
    ``use_regions=False`` every pair counts as same-region, with ``use_lbp=False``
    D_LBP = 0 (so both off gives the plain Potts model of eq. 5: ``w_rs = beta``).

    Parameters
    ----------
    regions : (H, W) int32
        Edge-region ids, -1 where invalid.
    lbp_right : (H, W-1) float32
        D_LBP between horizontal neighbours, in [0, 1].
    lbp_down : (H-1, W) float32
        D_LBP between vertical neighbours.
    valid : (H, W) bool
    beta : float
    eps : float
        Weight (relative to beta) of a clique that crosses a region boundary.

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
    """
    out = []
    all_ = slice(None)
    for sl_a, sl_b, d in (((all_, slice(None, -1)), (all_, slice(1, None)), lbp_right),
                          ((slice(None, -1), all_), (slice(1, None), all_), lbp_down)):
        both = valid[sl_a] & valid[sl_b]
        inside = 1.0 - d if use_lbp else np.ones_like(d)
        if use_regions:
            same = regions[sl_a] == regions[sl_b]
            w = np.where(same, inside, eps)
        else:
            w = inside
        out.append(np.where(both, beta * w, 0.0).astype(np.float32))
    return out[0], out[1]


@kernel
def _region_potts_kernel(regions, codes, valid, beta, eps, use_regions, use_lbp, popcount,
                         w_right, w_down):
    """Eq. 8 edge weights straight from region ids and LBP codes (see
    :func:`potts_weights`). The two directions are written out: a loop over them as a
    tuple compiled to more code and ran slower."""
    h, w = valid.shape
    for r in range(h):
        for c in range(w):
            if c + 1 < w:
                wt = 0.0
                if valid[r, c] and valid[r, c + 1]:
                    if use_regions and regions[r, c] != regions[r, c + 1]:
                        wt = beta * eps
                    elif use_lbp:
                        wt = beta * (1.0 - popcount[codes[r, c] ^ codes[r, c + 1]] / 8.0)
                    else:
                        wt = beta
                w_right[r, c] = wt
            if r + 1 < h:
                wt = 0.0
                if valid[r, c] and valid[r + 1, c]:
                    if use_regions and regions[r, c] != regions[r + 1, c]:
                        wt = beta * eps
                    elif use_lbp:
                        wt = beta * (1.0 - popcount[codes[r, c] ^ codes[r + 1, c]] / 8.0)
                    else:
                        wt = beta
                w_down[r, c] = wt


def _region_potts_numba(regions: np.ndarray, codes: np.ndarray, valid: np.ndarray,
                        beta: float, eps: float, use_regions: bool,
                        use_lbp: bool) -> tuple[np.ndarray, np.ndarray]:
    h, w = valid.shape
    w_right = np.empty((h, w - 1), np.float32)
    w_down = np.empty((h - 1, w), np.float32)
    _region_potts_kernel(regions, codes, valid, beta, eps, use_regions, use_lbp, POPCOUNT,
                         w_right, w_down)
    return w_right, w_down


@dispatch(_region_potts_numba)
def region_potts(regions: np.ndarray, codes: np.ndarray, valid: np.ndarray, beta: float,
                 eps: float, use_regions: bool,
                 use_lbp: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`potts_weights` straight from region ids and LBP codes.

    Parameters
    ----------
    regions : (H, W) int32
    codes : (H, W) uint8
        LBP codes (:func:`pcseg.crf.features.lbp_codes`).
    valid : (H, W) bool
    beta, eps : float
    use_regions, use_lbp : bool

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
    """
    d_right, d_down = lbp_distance(codes)
    return potts_weights(regions, d_right, d_down, valid, beta, eps, use_regions, use_lbp)


def region_weights(features: Features, config: LabelConfig, use_regions: bool = True,
                   use_lbp: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Region/LBP Potts edge weights (eq. 8) of a frame, ``beta`` included.

    Parameters
    ----------
    features : pcseg.crf.features.Features
    config : pcseg.pipeline.config.LabelConfig
        Its ``beta``, ``eps``, ``use_regions`` and ``use_lbp``.
    use_regions, use_lbp : bool
        Switch either factor off in addition to ``config`` (both off: eq. 5).

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
    """
    use_regions, use_lbp = use_regions and config.use_regions, use_lbp and config.use_lbp
    return region_potts(features.regions, features.lbp, features.valid, config.beta,
                        config.eps, use_regions, use_lbp)


#: Pairwise models by name: each maps (features, config) to (w_right, w_down), beta in.
PAIRWISE: dict[str, Callable[[Features, LabelConfig], tuple[np.ndarray, np.ndarray]]] = {
    "region": region_weights,                                               # eq. 8
    "potts": lambda f, c: region_weights(f, c, use_regions=False, use_lbp=False),  # eq. 5
    **PAIRWISE_BASELINES,                       # Lai's convexity, Guan's plane (Table I)
}


def pairwise_weights(features: Features,
                     config: LabelConfig) -> tuple[np.ndarray, np.ndarray]:
    """Edge weights of the pairwise model named by ``config.pairwise``."""
    return PAIRWISE[config.pairwise](features, config)
