"""The structure model's per-pixel work in one compiled pass: geometric costs, capped colour
costs, their sum and its argmin; and the per-label Lab moments that refit the colours.

:func:`geometric_costs` is ``G(s, k)`` of :mod:`pcseg.structure.model` (floor, ceiling,
other, walls; formulas in that module's docstring), :func:`combined_unaries` the unary
``U = G + color_weight * min(D_color, min_k D_color + cap_k)`` with 0 on invalid pixels,
:func:`structure_unaries` that unary with the skirting rule (what the model solves with:
geometry, colour and the rule in one compiled pass, the geometry not stored), and
:func:`lab_moments` the pixel count, Lab sum and sum of squares per label that
:func:`pcseg.structure.model.fit_colors` turns into Gaussians.

Each is a numpy reference (the public function's body: the definition) and a compiled
path (:mod:`pcseg.compiled`). The geometry and the colour sum share one kernel,
:func:`_structure_kernel` (a flag picks what it computes), so that structure mode compiles
one kernel for its unaries rather than several; it writes the (H, W, K) float32 result
once, with no (H, W) or (H, W, K) temporaries. Both paths compute in float32; costs
agree to about 1e-6 relative, so a pixel right at a threshold (a tilt of exactly
``ceiling_max_tilt_deg``) may fall on the other side.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.cloud.organized import cloud_arrays
from pcseg.compiled import dispatch, kernel
from pcseg.crf.models import gaussian_cost
from pcseg.structure.params import CEILING, FIRST_WALL, FLOOR, OTHER, StructureParams
from pcseg.structure.walls import Wall

if TYPE_CHECKING:
    from pcseg.crf.features import Features


def _angle_deg_map(normals, n):
    """(H, W) float32 angle in degrees between each normal and ``n``."""
    c = np.clip(normals @ np.asarray(n, np.float32), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def color_caps(params: StructureParams, n_labels: int, wall_foot: bool = False) -> np.ndarray:
    """(K,) float32 cap of each label's colour cost above the pixel's best label; with
    ``wall_foot``, those of a pixel at the foot of a wall (``params.skirting_m``)."""
    cap = np.full(n_labels, params.color_cap, np.float32)
    # Nothing lies flush on a floor but floor (rugs are floor too): colour alone must not
    # take a pixel on the floor plane off the floor (a shadow, a dark board). Nor off a
    # wall at its foot (a skirting board, sockets, a shadow at the floor).
    low = min(params.floor_color_cap, params.color_cap)
    cap[FLOOR] = low
    if wall_foot:
        cap[FIRST_WALL:] = low
    return cap


def capped_color_costs(costs: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """``min(D_k, min_j D_j + cap_k)``: colour costs ``costs`` (..., K) bounded ``caps``
    (K,) above each pixel's least."""
    return np.minimum(costs, costs.min(axis=-1, keepdims=True) + caps)


def _geometry_tables(gravity: GravityEstimate, walls: Sequence[Wall],
                     params: StructureParams):
    """The geometry of the labels as the kernel reads it.

    Returns
    -------
    planes : (P, 4) float64
        ``(n, d)`` of the floor plane and every wall plane.
    plane_label : (P,) int32
        The label each plane is a candidate of (the label's cost is the least over them).
    one_sided : (P,) bool
        The reference wall plane of a direction (margins in front and behind).
    base : (K,) float64
        Cost of each label before its planes: +inf for a label with planes,
        ``absent_cost`` for one without, ``other_cost`` for other (ceiling: unused).
    up : (3,) float64
    scalars : (10,) float64
        Noise and margin parameters, in the order the kernel unpacks them.
    """
    k = FIRST_WALL + len(walls)
    base = np.full(k, np.inf)
    planes, label, one_sided = [], [], []
    if gravity.floor_plane is not None:
        planes.append(np.asarray(gravity.floor_plane, np.float64)[:4])
        label.append(FLOOR)
        one_sided.append(False)
    else:
        base[FLOOR] = params.absent_cost
    base[CEILING] = 0.0
    base[OTHER] = params.other_cost
    for j, wall in enumerate(walls):
        if not wall.seen:
            base[FIRST_WALL + j] = params.absent_cost
        for i, p in enumerate(np.asarray(wall.planes, np.float64).reshape(-1, 4)):
            planes.append(p)
            label.append(FIRST_WALL + j)
            one_sided.append(i == 0)
    scalars = np.array([params.normal_sigma_deg, params.normal_sigma_per_m,
                        params.plane_sigma_m, params.plane_sigma_per_m2,
                        params.wall_front_margin_m, min(params.wall_back_margin_m, 1e6),
                        params.ceiling_sigma_factor,
                        # At 90 degrees or more the tilt rule is off (as in the reference).
                        params.ceiling_max_tilt_deg if params.ceiling_max_tilt_deg < 90.0
                        else np.inf,
                        params.ceiling_min_height_m, params.max_cost], np.float64)
    return (np.array(planes, np.float64).reshape(-1, 4), np.array(label, np.int32),
            np.array(one_sided, bool), base, np.asarray(gravity.up, np.float64), scalars)


def _no_geometry(n_labels: int):
    """Tables of the same types as :func:`_geometry_tables`' for a colour-only pass."""
    return (np.zeros((0, 4)), np.zeros(0, np.int32), np.zeros(0, bool), np.zeros(n_labels),
            np.zeros(3), np.zeros(10))


#: float32 constants the kernel reads from its ``scalars`` after the parameters: 0, 1/2, 1,
#: pi, 180/pi, a large cost, and the arccos polynomial of Abramowitz and Stegun 4.4.46
#: (|error| < 2e-8 rad): ``arccos(t) = sqrt(1 - t) * sum_i c_i t^i`` for 0 <= t <= 1.
_CONSTANTS = (0.0, 0.5, 1.0, math.pi, 180.0 / math.pi, 3.0e38,
              1.5707963050, -0.2145988016, 0.0889789874, -0.0501743046, 0.0308918810,
              -0.0170881256, 0.0066700901, -0.0012624911)
_N_PARAMS = 10


@kernel
def _structure_kernel(points, normals, lab, valid, geom, planes, plane_label, one_sided,
                      base, up, scalars, ceiling, mean, inv2var, const, color_cap,
                      color_weight, do_geometry, do_color, foot_plane, foot_cap, first_wall,
                      do_foot, p, n, inv_n, inv_d, g, e, least, foot, out, best):
    """Per valid pixel: the geometric costs (``do_geometry``; else read from ``geom``),
    plus ``color_weight`` times the capped Gaussian colour costs (``do_color``), into
    ``out[s, :]``; ``best[s]`` the first label of least cost. 0 and -1 on invalid pixels.

    With ``do_foot``, a pixel at the foot of a wall (its height above the floor plane
    ``foot_plane[:4]`` below ``foot_plane[4]``, and a wall label ``>= first_wall`` of
    geometric cost below ``foot_plane[5]``, the other cost) has its colour costs capped
    by ``foot_cap`` instead of ``color_cap``, and a wall label's by the "other" label's
    colour cost (the skirting rule of :func:`structure_unaries`).

    Every float input is float32 and so is the arithmetic, as in the numpy reference.
    The scratch rows (``p``, ``n`` (3, W), ``inv_n``, ``inv_d``, ``least`` (W,), ``g``,
    ``e`` (K, W) float32, ``foot`` (W,) bool) come from the caller, and the kernel calls
    no numpy function and
    no ``min`` / ``max`` / ``abs`` (each is compiled on its own on a first run: about 0.6 s
    of CPU less to compile); arccos is a polynomial (a libm acos call is not vectorized
    and cost most of the kernel's time), within 1.2e-6 degrees plus float32 rounding, as
    numpy's float32 arccos.
    """
    h, w = valid.shape
    k = out.shape[2]
    n_planes = planes.shape[0]
    sn0, sn1, sd0, sd1 = scalars[0], scalars[1], scalars[2], scalars[3]
    front, back, ceil_factor, max_tilt = scalars[4], scalars[5], scalars[6], scalars[7]
    low, cap = scalars[8], scalars[9]
    zero, half, one, pi, deg, huge = (scalars[10], scalars[11], scalars[12], scalars[13],
                                      scalars[14], scalars[15])
    c0, c1, c2, c3 = scalars[16], scalars[17], scalars[18], scalars[19]
    c4, c5, c6, c7 = scalars[20], scalars[21], scalars[22], scalars[23]
    f0, f1, f2, f3 = foot_plane[0], foot_plane[1], foot_plane[2], foot_plane[3]
    skirt, other = foot_plane[4], foot_plane[5]
    for q in range(w):
        foot[q] = False
    # p: the row's points (or Lab), n: normals, inv_n, inv_d: 1 / sigma_n, 1 / sigma_d,
    # g: the K costs, e: the K colour costs, least: the least colour cost.
    # Row by row through planar buffers: each loop over a row's pixels is contiguous and
    # branch-free, so it compiles to SIMD (the interleaved (H, W, 3) layout prevents it).
    for r in range(h):
        if do_geometry:
            for d in range(3):
                for q in range(w):
                    p[d, q] = points[r, q, d]
                    n[d, q] = normals[r, q, d]
            for q in range(w):
                z = p[2, q]
                inv_n[q] = one / (sn0 + sn1 * z)
                inv_d[q] = one / (sd0 + sd1 * z * z)
            for j in range(k):
                bj = base[j]
                for q in range(w):
                    g[j, q] = bj
            for i in range(n_planes + 1):
                # Planes, then the ceiling's tilt from down as the last pass.
                ceiling_pass = i == n_planes
                if ceiling_pass:
                    a0, a1, a2, a3 = -up[0], -up[1], -up[2], zero
                    row, sided = ceiling, False
                    inv_f = one / ceil_factor
                else:
                    a0, a1, a2, a3 = planes[i, 0], planes[i, 1], planes[i, 2], planes[i, 3]
                    row, sided = plane_label[i], one_sided[i]
                    inv_f = one
                for q in range(w):
                    x = n[0, q] * a0 + n[1, q] * a1 + n[2, q] * a2
                    x = one if x > one else (-one if x < -one else x)
                    t = -x if x < zero else x
                    poly = c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * (
                        c6 + t * c7))))))
                    angle = math.sqrt(one - t) * poly
                    angle = (pi - angle if x < zero else angle) * deg
                    a = angle * inv_f * inv_n[q]
                    angle_cost = half * a * a
                    angle_cost = cap if angle_cost > cap else angle_cost
                    dist = p[0, q] * a0 + p[1, q] * a1 + p[2, q] * a2 + a3
                    if ceiling_pass:
                        # A one-sided cost below ceiling_min_height_m above the camera;
                        # a surface tilted too far from facing down pays the cap.
                        below = low + dist  # dist is minus the height above the camera
                        dist = below if below > zero else zero
                        if angle > max_tilt:
                            angle_cost = cap
                    elif sided:
                        ahead, behind = dist - front, dist + back
                        dist = (ahead if ahead > zero else zero) + \
                            (behind if behind < zero else zero)
                    de = dist * inv_d[q]
                    dist_cost = half * de * de
                    total = angle_cost + (cap if dist_cost > cap else dist_cost)
                    # Stored on every pixel (a select, not a branch): a conditional
                    # store is not vectorized.
                    now = g[row, q]
                    g[row, q] = total if ceiling_pass or total < now else now
        else:
            for j in range(k):
                for q in range(w):
                    g[j, q] = geom[r, q, j]
        if do_color:
            if do_foot:
                # Before the colour is added: the wall labels' geometric costs decide.
                for q in range(w):
                    height = points[r, q, 0] * f0 + points[r, q, 1] * f1 + \
                        points[r, q, 2] * f2 + f3
                    wall = huge
                    for j in range(first_wall, k):
                        v = g[j, q]
                        wall = v if v < wall else wall
                    foot[q] = valid[r, q] and height < skirt and wall < other
            for d in range(3):
                for q in range(w):
                    p[d, q] = lab[r, q, d]
            for q in range(w):
                least[q] = huge
            for j in range(k):
                m0, m1, m2 = mean[j, 0], mean[j, 1], mean[j, 2]
                i0, i1, i2 = inv2var[j, 0], inv2var[j, 1], inv2var[j, 2]
                cj = const[j]
                for q in range(w):
                    d0, d1, d2 = p[0, q] - m0, p[1, q] - m1, p[2, q] - m2
                    v = d0 * d0 * i0 + d1 * d1 * i1 + d2 * d2 * i2 + cj
                    e[j, q] = v
                    lq = least[q]
                    least[q] = v if v < lq else lq
            for j in range(k):
                cc, fc = color_cap[j], foot_cap[j]
                # At a wall's foot a wall pays no more for colour than "other" does
                # (selects, not branches, so that the loop stays vectorized; one loop for
                # all labels: less code to compile on a first run).
                is_wall = j >= first_wall
                for q in range(w):
                    v = e[j, q]
                    at_foot = foot[q]
                    capped = least[q] + (fc if at_foot else cc)
                    ot = e[OTHER, q]
                    lim = ot if ot < capped else capped
                    capped = lim if at_foot and is_wall else capped
                    g[j, q] += color_weight * (capped if v > capped else v)
        for q in range(w):
            if valid[r, q]:
                b = 0
                for j in range(k):
                    v = g[j, q]
                    out[r, q, j] = v
                    if v < g[b, q]:
                        b = j
                best[r, q] = b
            else:
                for j in range(k):
                    out[r, q, j] = zero
                best[r, q] = -1


def _foot_tables(gravity, walls, params, n_labels):
    """``(foot_plane, foot_cap, do_foot)`` of the skirting rule for the kernel: the floor
    plane, ``skirting_m`` and ``other_cost`` as (6,) float32, the wall-foot caps, and
    whether the rule applies (a floor plane, a wall, ``skirting_m > 0``)."""
    do_foot = gravity is not None and gravity.floor_plane is not None and len(walls) > 0 \
        and params.skirting_m > 0
    plane = np.zeros(6, np.float32)
    if do_foot:
        plane[:4] = np.asarray(gravity.floor_plane, np.float64)[:4]
        plane[4], plane[5] = params.skirting_m, params.other_cost
    return plane, color_caps(params, n_labels, wall_foot=True), bool(do_foot)


def _call_kernel(features, geom, tables, n_labels, params, mean, std, do_geometry,
                 do_color, best, foot=None):
    points, normals, valid = cloud_arrays(features)
    h, w = valid.shape
    planes, plane_label, one_sided, base, up, scalars = tables
    if mean is None:
        mean, std = np.zeros((n_labels, 3)), np.ones((n_labels, 3))
    if foot is None:
        foot = (np.zeros(6, np.float32), color_caps(params, n_labels), False)
    foot_plane, foot_cap, do_foot = foot
    f32 = np.float32
    std = np.asarray(std, np.float64)
    inv2var = (1.0 / (2.0 * std ** 2)).astype(f32)
    const = (np.log(std).sum(axis=1) + 3 * 0.5 * math.log(2.0 * math.pi)).astype(f32)
    out = np.empty((h, w, n_labels), np.float32)
    if best is None:
        best = np.empty((h, w), np.int32)
    _structure_kernel(np.ascontiguousarray(points, np.float32),
                      np.ascontiguousarray(normals, np.float32),
                      # A cloud has no colour: the geometry alone reads none.
                      np.ascontiguousarray(features.lab, np.float32) if do_color else
                      np.zeros((1, 1, 3), np.float32),
                      np.ascontiguousarray(valid, bool),
                      np.zeros((1, 1, 1), np.float32) if geom is None else
                      np.ascontiguousarray(geom, np.float32),
                      planes.astype(f32), plane_label, one_sided, base.astype(f32),
                      up.astype(f32), np.concatenate([scalars, _CONSTANTS]).astype(f32),
                      CEILING,
                      np.ascontiguousarray(mean, f32), inv2var, const,
                      color_caps(params, n_labels), f32(params.color_weight), do_geometry,
                      do_color, foot_plane, foot_cap, FIRST_WALL, do_foot,
                      np.empty((3, w), f32), np.empty((3, w), f32),
                      np.empty(w, f32), np.empty(w, f32), np.empty((n_labels, w), f32),
                      np.empty((n_labels, w), f32), np.empty(w, f32), np.empty(w, bool),
                      out, best)
    return out


def _geometric_costs_numba(features: Features, gravity: GravityEstimate,
                           walls: Sequence[Wall], params: StructureParams | None = None,
                           best: np.ndarray | None = None) -> np.ndarray:
    params = params or StructureParams()
    return _call_kernel(features, None, _geometry_tables(gravity, walls, params),
                        FIRST_WALL + len(walls), params, None, None, True, False, best)


@dispatch(_geometric_costs_numba)
def geometric_costs(features: Features, gravity: GravityEstimate, walls: Sequence[Wall],
                    params: StructureParams | None = None,
                    best: np.ndarray | None = None) -> np.ndarray:
    """G(s, k) for the labels floor, ceiling, other, walls (formulas in
    :mod:`pcseg.structure.model`).

    Parameters
    ----------
    features : pcseg.crf.features.Features or pcseg.cloud.organized.OrganizedCloud
        Its points, normals and valid mask.
    gravity : pcseg.cloud.gravity.GravityEstimate
    walls : sequence of pcseg.structure.walls.Wall
    params : pcseg.structure.params.StructureParams, optional
    best : (H, W) int32, optional
        Receives the label of least cost (-1 on invalid pixels).

    Returns
    -------
    (H, W, 3 + len(walls)) float32
        0 where invalid.
    """
    params = params or StructureParams()
    points, normals, valid = cloud_arrays(features)
    h, w = valid.shape
    k = FIRST_WALL + len(walls)
    u = np.empty((h, w, k), np.float32)
    z = points[..., 2]
    sig_n = np.float32(params.normal_sigma_deg) + np.float32(params.normal_sigma_per_m) * z
    sig_d = np.float32(params.plane_sigma_m) + np.float32(params.plane_sigma_per_m2) * z * z
    cap = np.float32(params.max_cost)

    def plane_cost(plane, one_sided=False):
        n = plane[:3].astype(np.float32)
        dist = points @ n + np.float32(plane[3])  # > 0 on the room side
        if one_sided:
            back = np.float32(min(params.wall_back_margin_m, 1e6))
            dist = np.maximum(dist - np.float32(params.wall_front_margin_m), 0.0) + \
                np.minimum(dist + back, 0.0)
        a = _angle_deg_map(normals, n) / sig_n
        return np.minimum(0.5 * a * a, cap) + np.minimum(0.5 * (dist / sig_d) ** 2, cap)

    up = np.asarray(gravity.up, np.float32)
    if gravity.floor_plane is not None:
        u[..., FLOOR] = plane_cost(gravity.floor_plane)
    else:
        u[..., FLOOR] = params.absent_cost
    tilt = _angle_deg_map(normals, -up)
    a = tilt / (np.float32(params.ceiling_sigma_factor) * sig_n)
    ceiling_cost = np.minimum(0.5 * a * a, cap)
    if params.ceiling_max_tilt_deg < 90.0:
        ceiling_cost = np.where(tilt > np.float32(params.ceiling_max_tilt_deg), cap,
                                ceiling_cost)
    h_cam = points @ up  # height above the camera
    low = np.float32(params.ceiling_min_height_m)
    below = np.maximum(low - h_cam, 0.0) / sig_d
    u[..., CEILING] = ceiling_cost + np.minimum(0.5 * below ** 2, cap)
    u[..., OTHER] = params.other_cost
    for j, wall in enumerate(walls):
        if not wall.seen:
            u[..., FIRST_WALL + j] = params.absent_cost
            continue
        costs = [plane_cost(wall.planes[0], one_sided=True)]
        costs += [plane_cost(p) for p in wall.planes[1:]]
        u[..., FIRST_WALL + j] = np.min(np.stack(costs), axis=0)
    u[~valid] = 0.0
    if best is not None:
        best[...] = np.where(valid, u.argmin(axis=2), -1)
    return u


def _combined_unaries_numba(features: Features, geometric: np.ndarray,
                            color_mean: np.ndarray, color_std: np.ndarray,
                            params: StructureParams,
                            best: np.ndarray | None = None) -> np.ndarray:
    # The geometry is read from ``geometric``: no planes needed.
    k = geometric.shape[2]
    return _call_kernel(features, geometric, _no_geometry(k), k, params, color_mean,
                        color_std, False, True, best)


@dispatch(_combined_unaries_numba)
def combined_unaries(features: Features, geometric: np.ndarray, color_mean: np.ndarray,
                     color_std: np.ndarray, params: StructureParams,
                     best: np.ndarray | None = None) -> np.ndarray:
    """``G + color_weight * min(D_color, min_k D_color + cap_k)``, 0 on invalid pixels.

    ``cap_k`` is ``params.color_cap`` (the floor's ``params.floor_color_cap``).

    Parameters
    ----------
    features : pcseg.crf.features.Features
    geometric : (H, W, K) float32
        :func:`geometric_costs` of ``features``.
    color_mean, color_std : (K, 3) float
        Lab Gaussians per label.
    params : pcseg.structure.params.StructureParams
    best : (H, W) int32, optional
        Receives the label of least unary (-1 on invalid pixels).

    Returns
    -------
    (H, W, K) float32
    """
    u = capped_color_costs(gaussian_cost(features.lab, color_mean, color_std),
                           color_caps(params, geometric.shape[2]))
    u = geometric + np.float32(params.color_weight) * u
    u[~features.valid] = 0.0
    u = u.astype(np.float32, copy=False)
    if best is not None:
        best[...] = np.where(features.valid, u.argmin(axis=2), -1)
    return u


def _structure_unaries_numba(features: Features, gravity: GravityEstimate,
                             walls: Sequence[Wall], color_mean: np.ndarray,
                             color_std: np.ndarray, params: StructureParams,
                             geometric: np.ndarray | None = None,
                             best: np.ndarray | None = None) -> np.ndarray:
    k = FIRST_WALL + len(walls)
    # One pass: the geometry (unless given), the capped colour costs, the skirting rule.
    tables = _geometry_tables(gravity, walls, params) if geometric is None else \
        _no_geometry(k)
    return _call_kernel(features, geometric, tables, k, params, color_mean, color_std,
                        geometric is None, True, best,
                        _foot_tables(gravity, walls, params, k))


@dispatch(_structure_unaries_numba)
def structure_unaries(features: Features, gravity: GravityEstimate, walls: Sequence[Wall],
                      color_mean: np.ndarray, color_std: np.ndarray, params: StructureParams,
                      geometric: np.ndarray | None = None,
                      best: np.ndarray | None = None) -> np.ndarray:
    """The structure model's unaries: :func:`combined_unaries` of the geometric costs, with
    the skirting rule.

    At the foot of the walls (valid pixels less than ``params.skirting_m`` above the
    floor plane that a wall plane explains better than "other", ``G(s, wall) <
    other_cost`` for some wall) the wall labels' colour cost is bounded like the floor's
    (``color_caps(params, K, wall_foot=True)``) and by the "other" label's colour cost
    there: a skirting board, sockets or a shadow at the floor must not take the wall's
    foot off the wall, also when "other" holds few pixels and its Gaussian has taken a
    dark board's colour (synthetic room 103: the junction's blended normals leave the
    wall a geometric cost of about 4 against other's 6, more than 6 less the floor cap's
    2 times ``color_weight`` 2).

    Parameters
    ----------
    features : pcseg.crf.features.Features
    gravity : pcseg.cloud.gravity.GravityEstimate
    walls : sequence of pcseg.structure.walls.Wall
    color_mean, color_std : (K, 3) float
        Lab Gaussians per label, K = 3 + len(walls).
    params : pcseg.structure.params.StructureParams
    geometric : (H, W, K) float32, optional
        :func:`geometric_costs` of ``features`` when already computed; else computed in
        the same pass (the compiled path stores no (H, W, K) geometry).
    best : (H, W) int32, optional
        Receives the label of least unary (-1 on invalid pixels).

    Returns
    -------
    (H, W, K) float32
        0 on invalid pixels.
    """
    k = FIRST_WALL + len(walls)
    geom = geometric_costs(features, gravity, walls, params) if geometric is None \
        else geometric
    if best is None:
        best = np.empty(features.valid.shape, np.int32)
    u = combined_unaries(features, geom, color_mean, color_std, params, best)
    _, _, do_foot = _foot_tables(gravity, walls, params, k)
    if not do_foot:
        return u
    height = gravity.height_m(features.points)
    rows, cols = np.nonzero(features.valid & (height < np.float32(params.skirting_m)))
    # Only points that a wall plane explains better than "other" (not the floor).
    on_wall = geom[rows, cols, FIRST_WALL:].min(axis=1) < np.float32(params.other_cost)
    rows, cols = rows[on_wall], cols[on_wall]
    if len(rows):
        e = gaussian_cost(features.lab[rows, cols][None], color_mean, color_std)[0]
        c = capped_color_costs(e, color_caps(params, k, wall_foot=True))
        # A skirting board's colour says nothing of wall against "other": when the
        # "other" Gaussian has taken a dark board's colour (few other pixels in the frame)
        # the board must not leave the wall by colour, so a wall pays no more than other.
        c[:, FIRST_WALL:] = np.minimum(c[:, FIRST_WALL:], e[:, OTHER:OTHER + 1])
        v = geom[rows, cols] + np.float32(params.color_weight) * c
        u[rows, cols] = v
        best[rows, cols] = v.argmin(axis=1)
    return u


@kernel
def _lab_moments_kernel(lab, labels, counts, sums, sq):
    """Pixel count, Lab sum and sum of squares (float64) per label.

    Along a run of pixels of one label the sums are carried in locals and written back
    when the label changes: the same additions in the same order as adding into the
    arrays pixel by pixel (so the same sums to the bit), without a store and reload of
    each sum at every pixel (about 2.5 times faster on a 640x480 frame)."""
    h, w = labels.shape
    n = counts.shape[0]
    cur = -1
    m = 0
    s0 = s1 = s2 = q0 = q1 = q2 = 0.0
    for r in range(h):
        for c in range(w):
            k = labels[r, c]
            if k < 0 or k >= n:
                continue
            if k != cur:
                if cur >= 0:
                    counts[cur] += m
                    sums[cur, 0], sums[cur, 1], sums[cur, 2] = s0, s1, s2
                    sq[cur, 0], sq[cur, 1], sq[cur, 2] = q0, q1, q2
                cur, m = k, 0
                s0, s1, s2 = sums[k, 0], sums[k, 1], sums[k, 2]
                q0, q1, q2 = sq[k, 0], sq[k, 1], sq[k, 2]
            m += 1
            a0, a1, a2 = np.float64(lab[r, c, 0]), np.float64(lab[r, c, 1]), \
                np.float64(lab[r, c, 2])
            s0 += a0
            s1 += a1
            s2 += a2
            q0 += a0 * a0
            q1 += a1 * a1
            q2 += a2 * a2
    if cur >= 0:
        counts[cur] += m
        sums[cur, 0], sums[cur, 1], sums[cur, 2] = s0, s1, s2
        sq[cur, 0], sq[cur, 1], sq[cur, 2] = q0, q1, q2


def _lab_moments_numba(lab: np.ndarray, labels: np.ndarray,
                       n_labels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    counts = np.zeros(n_labels, np.int64)
    sums, sq = np.zeros((n_labels, 3)), np.zeros((n_labels, 3))
    _lab_moments_kernel(np.ascontiguousarray(lab, np.float32),
                        np.ascontiguousarray(labels, np.int32), counts, sums, sq)
    return counts, sums, sq


@dispatch(_lab_moments_numba)
def lab_moments(lab: np.ndarray, labels: np.ndarray,
                n_labels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-label pixel counts, Lab sums and sums of squares.

    Parameters
    ----------
    lab : (H, W, 3) float32
    labels : (H, W) int
        Labels outside 0..n_labels-1 (-1: unlabeled) are not counted.
    n_labels : int

    Returns
    -------
    counts : (K,) int64
    sums, sq : (K, 3) float64
    """
    sel = (labels >= 0) & (labels < n_labels)
    x = lab[sel].astype(np.float64)
    y = labels[sel]
    counts = np.bincount(y, minlength=n_labels).astype(np.int64)
    sums = np.zeros((n_labels, 3))
    sq = np.zeros((n_labels, 3))
    for c in range(3):  # bincount adds in the same order as np.add.at, ~10x faster
        sums[:, c] = np.bincount(y, weights=x[:, c], minlength=n_labels)
        sq[:, c] = np.bincount(y, weights=x[:, c] * x[:, c], minlength=n_labels)
    return counts, sums, sq
