"""Gravity-aware per-pixel features beside colour, for learned class models.

A pixel's colour says little about whether it is floor, wall or furniture; its place in
the room says a lot (Gupta, Arbelaez & Malik, CVPR 2013): the floor is at height 0 and
faces up, the ceiling is high and faces down, walls are vertical, tables are horizontal
at 0.5-1 m. :func:`gravity_features` stacks, per pixel,

==================  =====================================================================
``L a b``           CIE Lab colour
``L_mean a_mean``   Lab averaged over a window of ``context_fraction`` of the image width:
``b_mean``          the colour of the surroundings (white floor tiles with dark grout)
``L_std``           local standard deviation of L (texture: books and objects vs walls)
``height_m``        height above the floor plane, metres (without a floor: above the camera
                    plus ``camera_height_m``)
``normal_up``       cosine between the normal and up (+1 floor, -1 ceiling, 0 walls)
``depth_m``         camera z, metres
``row``             image row as a fraction of the height (0 top, 1 bottom)
``floor_cost``      the untrained structure mode's unaries before its solve, less that of
``ceiling_cost``    ``other`` (:func:`pcseg.structure.structure_model`, default
``wall_cost``       :class:`~pcseg.structure.params.StructureParams`): geometry (on the
                    floor plane, facing down above eye level, on a layout wall plane; the
                    least over the wall directions) plus the colour Gaussians it fits to
                    the frame's own geometric labeling; < 0 where the structure mode would
                    pick that class over ``other``
``wall_offset_m``   distance in front of the nearest layout wall (the reference plane of
                    each direction, :func:`pcseg.structure.walls.find_walls`; negative
                    behind it, :data:`NO_WALL_OFFSET_M` without walls): a cupboard front
                    stands out, the wall behind it does not
==================  =====================================================================

from the frame's organized cloud and its :class:`pcseg.cloud.gravity.GravityEstimate`.
The last four (:data:`STRUCTURE_FEATURES`) are what the structure mode knows about the
room's layout; they cost a wall search per frame (about 1.6 s at 640x480), so they are
computed only when asked for (``structure=True``). :data:`FEATURE_SETS` lists the feature
set of each forest model file version (version 1 files lack the structure features).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.cloud.gravity import GravityEstimate

__all__ = ["DEFAULT_CAMERA_HEIGHT_M", "FEATURE_SETS", "GEOMETRY_FEATURES", "NO_WALL_OFFSET_M",
           "STRUCTURE_FEATURES", "frame_features", "gravity_features", "structure_features"]

#: The structure-mode channels (the last ones of :data:`GEOMETRY_FEATURES`).
STRUCTURE_FEATURES = ("floor_cost", "ceiling_cost", "wall_cost", "wall_offset_m")
#: The feature channels of :func:`gravity_features`, in order.
GEOMETRY_FEATURES = ("L", "a", "b", "L_mean", "a_mean", "b_mean", "L_std", "height_m",
                     "normal_up", "depth_m", "row") + STRUCTURE_FEATURES
#: Feature set of each forest model file version: the channels its splits index. Each
#: set is a prefix of the next, so an older model reads the same columns.
FEATURE_SETS = {1: GEOMETRY_FEATURES[:-len(STRUCTURE_FEATURES)], 2: GEOMETRY_FEATURES}
#: ``wall_offset_m`` where the frame has no wall plane, and its clip on either side.
NO_WALL_OFFSET_M = 10.0
#: Assumed camera height when no floor is visible (a hand-held or head-height Kinect).
DEFAULT_CAMERA_HEIGHT_M = 1.25


def _masked_box(x: np.ndarray, weight: np.ndarray, k: int) -> np.ndarray:
    """Box mean of (H, W, C) ``x`` over pixels of weight 1 (normalised convolution)."""
    num = cv2.blur(x * weight[..., None], (k, k), borderType=cv2.BORDER_REFLECT)
    den = cv2.blur(weight, (k, k), borderType=cv2.BORDER_REFLECT)
    if num.ndim == 2:
        num = num[..., None]
    return num / np.maximum(den, 1e-6)[..., None]


def gravity_features(lab: np.ndarray, points: np.ndarray, normals: np.ndarray,
                     valid: np.ndarray, gravity: GravityEstimate,
                     context_fraction: float = 0.025,
                     camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M,
                     structure: bool = False, max_walls: int = 4) -> np.ndarray:
    """The per-pixel features of :data:`GEOMETRY_FEATURES`.

    Parameters
    ----------
    lab : (H, W, 3) float32
        CIE Lab.
    points : (H, W, 3) float32, metres
        Camera-frame points.
    normals : (H, W, 3) float32
        Unit normals facing the camera.
    valid : (H, W) bool
    gravity : pcseg.cloud.gravity.GravityEstimate
        The frame's up and floor plane (:func:`pcseg.cloud.estimate_gravity`).
    context_fraction : float
        Side of the colour-context window as a fraction of the image width (so that
        the window covers the same part of the scene at every resolution).
    camera_height_m : float
        Camera height used when the estimate has no floor plane.
    structure : bool
        Compute the :data:`STRUCTURE_FEATURES` (:func:`structure_features`); False leaves
        them 0, for models that do not split on them.
    max_walls : int
        Most wall directions of the structure features.

    Returns
    -------
    (H, W, F) float32
        F = ``len(GEOMETRY_FEATURES)``; 0 on invalid pixels.
    """
    h, w = valid.shape
    for name, arr in (("lab", lab), ("points", points), ("normals", normals)):
        if arr.shape != (h, w, 3):
            raise InputError(f"{name} has shape {arr.shape}; expected ({h}, {w}, 3)")
    if not 0 < context_fraction <= 0.5:
        raise InputError(f"context_fraction is {context_fraction}; expected 0 < f <= 0.5")
    # float64 box sums: E[L^2] - E[L]^2 in float32 loses the texture of flat regions.
    lab = np.asarray(lab, dtype=np.float64)
    weight = valid.astype(np.float64)
    k = max(3, int(round(context_fraction * w)) | 1)
    mean = _masked_box(lab, weight, k)
    sq = _masked_box(lab[..., :1] ** 2, weight, k)[..., 0]
    l_std = np.sqrt(np.maximum(sq - mean[..., 0] ** 2, 0.0))
    lab, mean, l_std = lab.astype(np.float32), mean.astype(np.float32), l_std.astype(np.float32)
    up = np.asarray(gravity.up, dtype=np.float32)
    height = gravity.height_m(points)
    if gravity.floor_plane is None:
        height = height + np.float32(camera_height_m)
    rows = np.broadcast_to((np.arange(h, dtype=np.float32) / max(h - 1, 1))[:, None], (h, w))
    if structure:
        struct = structure_features(lab, points, normals, valid, gravity, max_walls)
    else:
        struct = np.zeros((h, w, len(STRUCTURE_FEATURES)), np.float32)
    out = np.concatenate([lab, mean, l_std[..., None], height[..., None],
                          (normals @ up)[..., None], points[..., 2:3], rows[..., None],
                          struct], axis=2).astype(np.float32)
    out[~valid] = 0.0
    return out


def structure_features(lab: np.ndarray, points: np.ndarray, normals: np.ndarray,
                       valid: np.ndarray, gravity: GravityEstimate,
                       max_walls: int = 4) -> np.ndarray:
    """The :data:`STRUCTURE_FEATURES`: the untrained structure mode's layout evidence.

    The same structure model (:func:`pcseg.structure.structure_model`: wall search,
    geometric costs, colour Gaussians fitted to the frame's geometric labeling; default
    parameters) as ``pcseg label --labels structure`` starts its solve from, so that a
    forest trained on them learns where that evidence is right and where (cabinets
    standing in for walls, pictures, filled-in depth) it is not. Being relative to the
    frame's own colours, they carry from one room to the next better than raw colour.

    Parameters
    ----------
    lab : (H, W, 3) float32
    points : (H, W, 3) float32, metres
    normals : (H, W, 3) float32
    valid : (H, W) bool
    gravity : pcseg.cloud.gravity.GravityEstimate
    max_walls : int
        Most wall directions.

    Returns
    -------
    (H, W, 4) float32
        floor, ceiling and wall unaries less the ``other`` unary (nats) and the offset in
        front of the nearest wall, metres, in [-NO_WALL_OFFSET_M, NO_WALL_OFFSET_M].
    """
    from types import SimpleNamespace

    from pcseg.structure.model import structure_model
    from pcseg.structure.params import CEILING, FIRST_WALL, FLOOR, OTHER, StructureParams

    # structure_model reads only these four of a frame's Features.
    feats = SimpleNamespace(lab=lab, points=points, normals=normals, valid=valid)
    params = StructureParams()
    model = structure_model(feats, gravity, max_walls=int(max_walls), params=params)
    u = model.unaries(feats)
    h, w = valid.shape
    out = np.empty((h, w, len(STRUCTURE_FEATURES)), np.float32)
    out[..., 0] = u[..., FLOOR] - u[..., OTHER]
    out[..., 1] = u[..., CEILING] - u[..., OTHER]
    out[..., 2] = (u[..., FIRST_WALL:].min(axis=2) if u.shape[2] > FIRST_WALL else
                   np.float32(params.absent_cost)) - u[..., OTHER]
    offset = np.full((h, w), NO_WALL_OFFSET_M, np.float32)
    for wall in model.walls:
        if wall.seen:  # the reference plane (the room's boundary) comes first
            n = wall.planes[0][:3].astype(np.float32)
            offset = np.minimum(offset, points @ n + np.float32(wall.planes[0][3]))
    out[..., 3] = np.clip(offset, -NO_WALL_OFFSET_M, NO_WALL_OFFSET_M)
    out[~valid] = 0.0
    return out


def frame_features(lab: np.ndarray, points: np.ndarray, normals: np.ndarray, valid: np.ndarray,
                   context_fraction: float = 0.025,
                   camera_height_m: float = DEFAULT_CAMERA_HEIGHT_M,
                   structure: bool = False, max_walls: int = 4,
                   ) -> tuple[np.ndarray, GravityEstimate]:
    """:func:`gravity_features` with the frame's own gravity estimate.

    Training and labeling both call this on the same cloud, so that they see the same
    gravity (:func:`pcseg.cloud.estimate_gravity`, default settings) and features.

    Parameters
    ----------
    lab : (H, W, 3) float32
    points : (H, W, 3) float32, metres
    normals : (H, W, 3) float32
    valid : (H, W) bool
    context_fraction, camera_height_m : float
        As for :func:`gravity_features`.
    structure : bool
        Also the :data:`STRUCTURE_FEATURES` (the frame's wall search).
    max_walls : int

    Returns
    -------
    x : (H, W, F) float32
    gravity : pcseg.cloud.gravity.GravityEstimate
    """
    from pcseg.cloud.gravity import estimate_gravity
    from pcseg.cloud.organized import OrganizedCloud
    gravity = estimate_gravity(OrganizedCloud(points, normals, valid))
    return gravity_features(lab, points, normals, valid, gravity, context_fraction,
                            camera_height_m, structure, max_walls), gravity
