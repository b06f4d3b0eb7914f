"""Pairwise models of the methods Table I of Hamedani & Harati (2014) compares against.

Both map a frame's :class:`pcseg.crf.features.Features` and a
:class:`pcseg.pipeline.config.LabelConfig` to Potts edge weights ``(w_right (H, W-1),
w_down (H-1, W))`` with ``beta`` included, like every pairwise model, and
:data:`pcseg.crf.pairwise.PAIRWISE` names them (:data:`PAIRWISE_BASELINES`) beside the
paper's own models, for the ``pairwise`` option (``--pairwise``) and the ablation rows:

``"convexity"`` -- after Lai et al. (the paper's ref. [27]): smoothing depends on the
    angle between the two pixels' normals, and on whether the crease they span is convex
    (objects are mostly convex, so a convex crease is likely inside one object) or
    concave (wall/floor corners, an object standing on a surface: likely a boundary)::

        d_rs = 1 - n_r . n_s                      (0 flat, 1 at a right angle)
        convex(r, s) = (n_r - n_s) . (p_r - p_s) > 0
        w_rs = beta exp(-d_rs / sigma_convex)     if convex
               beta exp(-d_rs / sigma_concave)    otherwise

    with ``sigma_convex`` (0.05) ten times ``sigma_concave`` (0.005): a convex crease is
    smoothed strongly, a concave one weakly.

``"plane"`` -- after Guan et al. (ref. [28]): normal difference and intensity gradient::

        w_rs = beta exp(-d_rs / sigma_normal) exp(-(L_r - L_s)^2 / (2 <(L_r - L_s)^2>))

    with ``L`` the Lab lightness and ``<.>`` the mean over all valid neighbour pairs of
    the frame (the usual automatic contrast scale of Boykov & Jolly).

The scales are per neighbour pair of *smoothed* normals
(:func:`pcseg.cloud.organized.organized_cloud` averages normals over 9 px): across a real
crease adjacent pixels differ by 5-12 degrees (``d`` about 0.005-0.02), on a flat noisy
surface by under 2 degrees (``d`` < 0.001).

Edges with an invalid end get weight 0, as in every pairwise model.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pcseg.crf.features import Features
    from pcseg.pipeline.config import LabelConfig

log = logging.getLogger(__name__)

#: Normal-difference scale of a convex neighbour pair ("convexity").
SIGMA_CONVEX = 0.05
#: Normal-difference scale of a concave neighbour pair ("convexity").
SIGMA_CONCAVE = 0.005
#: Normal-difference scale of "plane".
SIGMA_NORMAL = 0.005

_AXES = (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),   # right
         ((slice(None, -1), slice(None)), (slice(1, None), slice(None))))   # down


def normal_difference(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``1 - cos`` of the angle between 4-neighbours' normals.

    Parameters
    ----------
    normals : (H, W, 3) float32
        Unit normals.

    Returns
    -------
    d_right : (H, W-1) float32
        Between (r, c) and (r, c+1); in [0, 2].
    d_down : (H-1, W) float32
        Between (r, c) and (r+1, c).
    """
    out = []
    for a, b in _AXES:
        cos = np.einsum("hwc,hwc->hw", normals[a], normals[b])
        out.append(np.clip(1.0 - cos, 0.0, 2.0).astype(np.float32))
    return out[0], out[1]


def convex_pairs(points_m: np.ndarray,
                 normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which neighbour pairs span a convex crease: ``(n_r - n_s) . (p_r - p_s) > 0``.

    With normals facing the camera (outwards from the surface seen), two faces of a box
    corner pointing at the camera give a positive product, the corner where a wall meets
    the floor a negative one.

    Parameters
    ----------
    points_m : (H, W, 3) float32
        Camera-frame points, metres.
    normals : (H, W, 3) float32
        Unit normals facing the camera.

    Returns
    -------
    convex_right : (H, W-1) bool
    convex_down : (H-1, W) bool
    """
    out = []
    for a, b in _AXES:
        dn = normals[a] - normals[b]
        dp = points_m[a] - points_m[b]
        out.append(np.einsum("hwc,hwc->hw", dn, dp) > 0)
    return out[0], out[1]


def _valid_pairs(valid: np.ndarray) -> list[np.ndarray]:
    return [valid[a] & valid[b] for a, b in _AXES]


def convexity_weights(features: Features, config: LabelConfig,
                      sigma_convex: float = SIGMA_CONVEX,
                      sigma_concave: float = SIGMA_CONCAVE) -> tuple[np.ndarray, np.ndarray]:
    """Pairwise weights after Lai et al.: strong across convex, weak across concave creases.

    Parameters
    ----------
    features : pcseg.crf.features.Features
        Uses ``points``, ``normals`` and ``valid``.
    config : pcseg.pipeline.config.LabelConfig
        Uses ``beta``.
    sigma_convex, sigma_concave : float
        Scales of ``1 - cos`` for convex and concave pairs (module docstring).

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
        ``beta`` on flat surfaces, less across creases, 0 where a pixel is invalid.
    """
    d = normal_difference(features.normals)
    convex = convex_pairs(features.points, features.normals)
    both = _valid_pairs(features.valid)
    out = []
    for d_ax, cvx, ok in zip(d, convex, both):
        sigma = np.where(cvx, np.float32(sigma_convex), np.float32(sigma_concave))
        w = config.beta * np.exp(-d_ax / sigma)
        out.append(np.where(ok, w, 0.0).astype(np.float32))
    return out[0], out[1]


def plane_weights(features: Features, config: LabelConfig,
                  sigma_normal: float = SIGMA_NORMAL) -> tuple[np.ndarray, np.ndarray]:
    """Pairwise weights after Guan et al.: normal difference times intensity gradient.

    Parameters
    ----------
    features : pcseg.crf.features.Features
        Uses ``lab`` (lightness), ``normals`` and ``valid``.
    config : pcseg.pipeline.config.LabelConfig
        Uses ``beta``.
    sigma_normal : float
        Scale of ``1 - cos`` (module docstring).

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
        ``beta`` on flat uniform surfaces, less across creases and intensity edges.
    """
    d = normal_difference(features.normals)
    light = features.lab[:, :, 0].astype(np.float32)
    both = _valid_pairs(features.valid)
    grads = [(light[a] - light[b]) ** 2 for a, b in _AXES]
    pooled = np.concatenate([g[ok] for g, ok in zip(grads, both)])
    mean_sq = float(pooled.mean()) if pooled.size else 0.0
    inv = 1.0 / (2.0 * mean_sq) if mean_sq > 0 else 0.0
    out = []
    for d_ax, g, ok in zip(d, grads, both):
        w = config.beta * np.exp(-d_ax / sigma_normal) * np.exp(-g * inv)
        out.append(np.where(ok, w, 0.0).astype(np.float32))
    return out[0], out[1]


#: The models this module adds to :data:`pcseg.crf.pairwise.PAIRWISE`, by name.
PAIRWISE_BASELINES: dict[str, Callable[[Features, LabelConfig],
                                       tuple[np.ndarray, np.ndarray]]] = {
    "convexity": convexity_weights,
    "plane": plane_weights,
}
