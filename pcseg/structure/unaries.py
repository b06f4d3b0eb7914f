"""The structure model's per-pixel work in one compiled pass: geometric costs, capped colour
costs, their sum and its argmin; and the per-label Lab moments that refit the colours.

:func:`geometric_costs` is ``G(s, k)`` of :mod:`pcseg.structure.model` (floor, ceiling,
other, walls; formulas in that module's docstring), :func:`combined_unaries` the unary
``U = G + color_weight * min(D_color, min_k D_color + cap_k)`` with 0 on invalid pixels,
and :func:`lab_moments` the pixel count, Lab sum and sum of squares per label that
:func:`pcseg.structure.model.fit_colors` turns into Gaussians.

Each is a numpy reference (the public function's body: the definition) and a compiled
path (:mod:`pcseg.compiled`). The geometry and the colour sum share one kernel,
:func:`_structure_kernel` (a flag picks what it computes), so that structure mode compiles
one kernel for its unaries rather than several; it writes the (H, W, K) float32 result
once, with no (H, W) or (H, W, K) temporaries. The compiled path computes in float64
scalars where the reference uses float32 arrays: costs agree to about 1e-6 relative, so
a pixel right at a threshold (a tilt of exactly ``ceiling_max_tilt_deg``) may fall on the
other side.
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


def color_caps(params: StructureParams, n_labels: int) -> np.ndarray:
    """(K,) float32 cap of each label's colour cost above the pixel's best label."""
    cap = np.full(n_labels, params.color_cap, np.float32)
    # Nothing lies flush on a floor but floor (rugs are floor too): colour alone must not
    # take a pixel on the floor plane off the floor (a shadow, a dark board).
    cap[FLOOR] = min(params.floor_color_cap, params.color_cap)
    return cap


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


_F = np.float32
_HALF, _ZERO = _F(0.5), _F(0.0)


@kernel(inline=True)
def _acos_deg(x):
    """arccos(x) in degrees for float32 x (clipped to [-1, 1]): Abramowitz and Stegun
    4.4.46, |error| < 1.2e-6 degrees plus float32 rounding, as numpy's float32 arccos.
    A libm acos call is not vectorized and cost most of the kernel's time."""
    x = min(max(x, _F(-1.0)), _F(1.0))
    t = abs(x)
    p = (_F(1.5707963050) + t * (_F(-0.2145988016) + t * (_F(0.0889789874) + t * (
        _F(-0.0501743046) + t * (_F(0.0308918810) + t * (_F(-0.0170881256) + t * (
            _F(0.0066700901) + t * _F(-0.0012624911))))))))
    a = np.sqrt(_F(1.0) - t) * p
    if x < _ZERO:
        a = _F(math.pi) - a
    return a * _F(180.0 / math.pi)


@kernel
def _structure_kernel(points, normals, lab, valid, geom, planes, plane_label, one_sided,
                      base, up, scalars, ceiling, mean, inv2var, const, color_cap,
                      color_weight, do_geometry, do_color, out, best):
    """Per valid pixel: the geometric costs (``do_geometry``; else read from ``geom``),
    plus ``color_weight`` times the capped Gaussian colour costs (``do_color``), into
    ``out[s, :]``; ``best[s]`` the first label of least cost. 0 and -1 on invalid pixels.
    Every float input is float32 and so is the arithmetic, as in the numpy reference.
    """
    h, w = valid.shape
    k = out.shape[2]
    n_planes = planes.shape[0]
    sn0, sn1, sd0, sd1 = scalars[0], scalars[1], scalars[2], scalars[3]
    front, back, ceil_factor, max_tilt = scalars[4], scalars[5], scalars[6], scalars[7]
    low, cap = scalars[8], scalars[9]
    one = _F(1.0)
    # Row by row through planar buffers: each loop over a row's pixels is contiguous and
    # branch-free, so it compiles to SIMD (the interleaved (H, W, 3) layout prevents it).
    p = np.empty((3, w), np.float32)
    n = np.empty((3, w), np.float32)
    inv_n = np.empty(w, np.float32)
    inv_d = np.empty(w, np.float32)
    g = np.empty((k, w), np.float32)
    e = np.empty((k, w), np.float32)
    least = np.empty(w, np.float32)
    arg = np.empty(w, np.int32)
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
            for i in range(n_planes):
                a0, a1, a2, a3 = planes[i, 0], planes[i, 1], planes[i, 2], planes[i, 3]
                lbl = plane_label[i]
                sided = one_sided[i]
                for q in range(w):
                    dist = p[0, q] * a0 + p[1, q] * a1 + p[2, q] * a2 + a3
                    if sided:
                        dist = max(dist - front, _ZERO) + min(dist + back, _ZERO)
                    a = _acos_deg(n[0, q] * a0 + n[1, q] * a1 + n[2, q] * a2) * inv_n[q]
                    t = dist * inv_d[q]
                    g[lbl, q] = min(g[lbl, q], min(_HALF * a * a, cap) + min(_HALF * t * t, cap))
            u0, u1, u2 = up[0], up[1], up[2]
            inv_f = one / ceil_factor
            for q in range(w):
                tilt = _acos_deg(-(n[0, q] * u0 + n[1, q] * u1 + n[2, q] * u2))
                a = tilt * inv_f * inv_n[q]
                cost = cap if tilt > max_tilt else min(_HALF * a * a, cap)
                below = max(low - (p[0, q] * u0 + p[1, q] * u1 + p[2, q] * u2), _ZERO) * inv_d[q]
                g[ceiling, q] = cost + min(_HALF * below * below, cap)
        else:
            for j in range(k):
                for q in range(w):
                    g[j, q] = geom[r, q, j]
        if do_color:
            for d in range(3):
                for q in range(w):
                    p[d, q] = lab[r, q, d]
            for q in range(w):
                least[q] = np.inf
            for j in range(k):
                m0, m1, m2 = mean[j, 0], mean[j, 1], mean[j, 2]
                i0, i1, i2 = inv2var[j, 0], inv2var[j, 1], inv2var[j, 2]
                cj = const[j]
                for q in range(w):
                    d0, d1, d2 = p[0, q] - m0, p[1, q] - m1, p[2, q] - m2
                    v = d0 * d0 * i0 + d1 * d1 * i1 + d2 * d2 * i2 + cj
                    e[j, q] = v
                    least[q] = min(least[q], v)
            for j in range(k):
                cw, cc = color_weight, color_cap[j]
                for q in range(w):
                    g[j, q] += cw * min(e[j, q], least[q] + cc)
        for q in range(w):
            least[q] = g[0, q]
            arg[q] = 0
        for j in range(1, k):
            for q in range(w):
                v = g[j, q]
                if v < least[q]:
                    least[q] = v
                    arg[q] = j
        for q in range(w):
            if valid[r, q]:
                for j in range(k):
                    out[r, q, j] = g[j, q]
                best[r, q] = arg[q]
            else:
                for j in range(k):
                    out[r, q, j] = _ZERO
                best[r, q] = -1


def _call_kernel(features, geom, tables, n_labels, params, mean, std, do_geometry,
                 do_color, best):
    points, normals, valid = cloud_arrays(features)
    h, w = valid.shape
    planes, plane_label, one_sided, base, up, scalars = tables
    if mean is None:
        mean, std = np.zeros((n_labels, 3)), np.ones((n_labels, 3))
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
                      up.astype(f32), scalars.astype(f32), CEILING,
                      np.ascontiguousarray(mean, f32), inv2var, const,
                      color_caps(params, n_labels), f32(params.color_weight), do_geometry,
                      do_color, out, best)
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
    u = gaussian_cost(features.lab, color_mean, color_std)
    least = u.min(axis=2, keepdims=True)
    u = np.minimum(u, least + color_caps(params, u.shape[2]))
    u = geometric + np.float32(params.color_weight) * u
    u[~features.valid] = 0.0
    u = u.astype(np.float32, copy=False)
    if best is not None:
        best[...] = np.where(features.valid, u.argmin(axis=2), -1)
    return u


@kernel
def _lab_moments_kernel(lab, labels, counts, sums, sq):
    """Pixel count, Lab sum and sum of squares (float64) per label."""
    h, w = labels.shape
    n = counts.shape[0]
    for r in range(h):
        for c in range(w):
            k = labels[r, c]
            if k < 0 or k >= n:
                continue
            counts[k] += 1
            for d in range(3):
                a = np.float64(lab[r, c, d])
                sums[k, d] += a
                sq[k, d] += a * a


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
