"""Compiled inner loops (numba), used when numba is installed (``pip install pcseg[fast]``).

Each kernel has a numpy reference implementation in the module that uses it; both are
tested to agree. ``pcseg.kernels.AVAILABLE`` says whether the compiled versions are in use;
set the environment variable ``PCSEG_NO_NUMBA=1`` to force the numpy paths.
"""

from __future__ import annotations

import logging
import os

import numpy as np

log = logging.getLogger(__name__)

try:
    if os.environ.get("PCSEG_NO_NUMBA"):
        raise ImportError("disabled by PCSEG_NO_NUMBA")
    import numba
    AVAILABLE = True
except ImportError as exc:  # numba is optional: the numpy paths are the reference
    numba = None
    AVAILABLE = False
    log.debug("numba kernels unavailable (%s); using numpy", exc)


def _njit(func):
    return numba.njit(cache=True, nogil=True)(func) if AVAILABLE else None


def _icm_sweeps(unary, best_u, w_right, w_down, valid, movable, labels, tie_labels,
                tie_weight, max_sweeps, tol, deltas, parts0, parts):
    """Checkerboard ICM in place; ``deltas[i]`` receives the energy decrease of sweep i.

    Every pixel of one checkerboard colour takes the label minimising
    ``U[s, k] + sum_n w_sn [k != L_n] + sum_t w_t(s) [k != P_t(s)]`` given the other
    colour. That cost is ``U[s, k] - sum_{n: L_n = k} w_sn - ...`` plus a constant of the
    pixel, so only the neighbours' own labels are touched. Pixels of one colour do not
    neighbour each other, so the energy decrease of a half-sweep is exactly the sum of the
    per-pixel decreases.

    Only "dirty" pixels are visited: a pixel whose own and neighbours' labels did not
    change since it was last visited would make the same choice again. At the start a
    pixel is clean when it is settled: its unary minimum ``best_u`` (ties not included),
    its neighbours and its tie references all agree with its label, so no term can pay
    for a move. Neither makes a difference to the result.

    The first pass, in raster order, also computes the energy of the starting labels,
    and every move updates it. ``parts0`` and ``parts`` receive (unary, pairwise, one per
    tie) before and after. Stops after a sweep that gains ``tol * |E_0|`` or less;
    returns the sweeps run.
    """
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    cost = np.empty(k, dtype=np.float64)
    dirty = np.empty((h, w), dtype=np.bool_)
    for i in range(parts0.shape[0]):
        parts0[i] = 0.0
        parts[i] = 0.0
    u0 = 0.0
    p0 = 0.0
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                dirty[r, c] = False
                continue
            cur = labels[r, c]
            u0 += unary[r, c, cur]
            settled = best_u[r, c] == cur
            if c < w - 1 and valid[r, c + 1] and labels[r, c + 1] != cur:
                p0 += w_right[r, c]
                settled = False
            if r < h - 1 and valid[r + 1, c] and labels[r + 1, c] != cur:
                p0 += w_down[r, c]
                settled = False
            if (c > 0 and labels[r, c - 1] != cur) or (r > 0 and labels[r - 1, c] != cur):
                settled = False
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0 and ref != cur:
                    parts0[2 + t] += tie_weight[t, r, c]
                    settled = False
            dirty[r, c] = movable[r, c] and not settled
    parts0[0] = u0
    parts0[1] = p0
    e0 = 0.0
    for i in range(parts0.shape[0]):
        e0 += parts0[i]
    min_gain = tol * abs(e0)
    du = 0.0
    dp = 0.0
    sweep = 0
    for sweep in range(max_sweeps):
        gain = 0.0
        for colour in range(2):
            for r in range(h):
                for c in range((r + colour) % 2, w, 2):
                    if not dirty[r, c]:
                        continue
                    dirty[r, c] = False
                    cur = labels[r, c]
                    for j in range(k):
                        cost[j] = unary[r, c, j]
                    if c > 0:
                        cost[labels[r, c - 1]] -= w_right[r, c - 1]
                    if c < w - 1:
                        cost[labels[r, c + 1]] -= w_right[r, c]
                    if r > 0:
                        cost[labels[r - 1, c]] -= w_down[r - 1, c]
                    if r < h - 1:
                        cost[labels[r + 1, c]] -= w_down[r, c]
                    for t in range(n_ties):
                        ref = tie_labels[t, r, c]
                        if ref >= 0:
                            cost[ref] -= tie_weight[t, r, c]
                    best = cur
                    for j in range(k):
                        if cost[j] < cost[best]:
                            best = j
                    if best == cur:
                        continue
                    gain += cost[cur] - cost[best]
                    du += unary[r, c, best] - unary[r, c, cur]
                    # Edges to neighbours labeled cur start to cost, to best stop.
                    if c > 0:
                        n = labels[r, c - 1]
                        dp += w_right[r, c - 1] * ((n == cur) - (n == best))
                    if c < w - 1:
                        n = labels[r, c + 1]
                        dp += w_right[r, c] * ((n == cur) - (n == best))
                    if r > 0:
                        n = labels[r - 1, c]
                        dp += w_down[r - 1, c] * ((n == cur) - (n == best))
                    if r < h - 1:
                        n = labels[r + 1, c]
                        dp += w_down[r, c] * ((n == cur) - (n == best))
                    for t in range(n_ties):
                        ref = tie_labels[t, r, c]
                        if ref == cur:
                            parts[2 + t] += tie_weight[t, r, c]
                        elif ref == best:
                            parts[2 + t] -= tie_weight[t, r, c]
                    labels[r, c] = best
                    if c > 0 and movable[r, c - 1]:
                        dirty[r, c - 1] = True
                    if c < w - 1 and movable[r, c + 1]:
                        dirty[r, c + 1] = True
                    if r > 0 and movable[r - 1, c]:
                        dirty[r - 1, c] = True
                    if r < h - 1 and movable[r + 1, c]:
                        dirty[r + 1, c] = True
        deltas[sweep] = gain
        if gain <= min_gain:
            break
    parts[0] = du
    parts[1] = dp
    for i in range(parts0.shape[0]):
        parts[i] += parts0[i]
    return sweep + 1


def _gaussian_unaries(x, y, valid, mean, inv2var, const, out, best):
    """``out[s, k] = sum_c (z_sc - mean_kc)^2 * inv2var_kc + const_k`` on valid pixels,
    with z the 6 channels of x (H, W, 3) and y (H, W, 3); 0 elsewhere. ``best[s]``
    receives the label of least unary (-1 on invalid pixels)."""
    h, w, _ = x.shape
    k = mean.shape[0]
    # Row by row through planar buffers: the loop over a row's pixels is then contiguous
    # and compiles to SIMD, which the interleaved (H, W, 3) layout prevents.
    z = np.empty((6, w), dtype=np.float32)
    row = np.empty((k, w), dtype=np.float32)
    for r in range(h):
        for q in range(w):
            z[0, q], z[1, q], z[2, q] = x[r, q, 0], x[r, q, 1], x[r, q, 2]
            z[3, q], z[4, q], z[5, q] = y[r, q, 0], y[r, q, 1], y[r, q, 2]
        for j in range(k):
            m0, m1, m2 = mean[j, 0], mean[j, 1], mean[j, 2]
            m3, m4, m5 = mean[j, 3], mean[j, 4], mean[j, 5]
            i0, i1, i2 = inv2var[j, 0], inv2var[j, 1], inv2var[j, 2]
            i3, i4, i5 = inv2var[j, 3], inv2var[j, 4], inv2var[j, 5]
            cj = const[j]
            for q in range(w):
                d0, d1, d2 = z[0, q] - m0, z[1, q] - m1, z[2, q] - m2
                d3, d4, d5 = z[3, q] - m3, z[4, q] - m4, z[5, q] - m5
                row[j, q] = (cj + d0 * d0 * i0 + d1 * d1 * i1 + d2 * d2 * i2 + d3 * d3 * i3
                             + d4 * d4 * i4 + d5 * d5 * i5)
        for q in range(w):
            if not valid[r, q]:
                for j in range(k):
                    out[r, q, j] = 0.0
                best[r, q] = -1
                continue
            b = 0
            for j in range(k):
                out[r, q, j] = row[j, q]
                if row[j, q] < row[b, q]:
                    b = j
            best[r, q] = b


def _orient_normalize(points, normals, depth_valid, out_points, out_normals, out_valid):
    """Normalise normals, flip those facing away from the camera, zero invalid pixels."""
    h, w = depth_valid.shape
    for r in range(h):
        for c in range(w):
            px, py, pz = points[r, c, 0], points[r, c, 1], points[r, c, 2]
            nx, ny, nz = normals[r, c, 0], normals[r, c, 1], normals[r, c, 2]
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            ok = (depth_valid[r, c] and np.isfinite(norm) and norm > 1e-6
                  and np.isfinite(px) and np.isfinite(py) and np.isfinite(pz))
            out_valid[r, c] = ok
            if not ok:
                for d in range(3):
                    out_points[r, c, d] = 0.0
                    out_normals[r, c, d] = 0.0
                continue
            if nx * px + ny * py + nz * pz > 0:
                norm = -norm
            out_points[r, c, 0], out_points[r, c, 1], out_points[r, c, 2] = px, py, pz
            out_normals[r, c, 0] = nx / norm
            out_normals[r, c, 1] = ny / norm
            out_normals[r, c, 2] = nz / norm


def _coarsen(unary, valid, tie_labels, tie_weight, w_right, w_down, out_unary, out_valid,
             out_right, out_down, out_best):
    """One Haar pyramid level up (see :func:`pcseg.pyramid.coarsen`):
    ``out_unary[B, k] = sum_{s in B, valid} (U[s, k] + sum_t w_t(s) [k != P_t(s)])``,
    ``out_valid[B]`` = any pixel of B valid, the coarse edges the sums of the fine edges
    crossing between adjacent blocks, and ``out_best[B]`` the label of least coarse
    unary (-1 for empty blocks). Outputs have the coarse shapes."""
    h, w, k = unary.shape
    h2, w2 = out_valid.shape
    n_ties = tie_labels.shape[0]
    for br in range(h2):
        r0 = 2 * br
        for bc in range(w2):
            c0 = 2 * bc
            if (r0 + 1 < h and c0 + 1 < w and valid[r0, c0] and valid[r0, c0 + 1]
                    and valid[r0 + 1, c0] and valid[r0 + 1, c0 + 1]):
                # The common case, a full block: one write per label.
                for j in range(k):
                    out_unary[br, bc, j] = (unary[r0, c0, j] + unary[r0, c0 + 1, j]
                                            + unary[r0 + 1, c0, j] + unary[r0 + 1, c0 + 1, j])
                any_valid = True
            else:
                for j in range(k):
                    out_unary[br, bc, j] = 0.0
                any_valid = False
                for r in range(r0, min(r0 + 2, h)):
                    for c in range(c0, min(c0 + 2, w)):
                        if valid[r, c]:
                            any_valid = True
                            for j in range(k):
                                out_unary[br, bc, j] += unary[r, c, j]
            out_valid[br, bc] = any_valid
            # A tie adds its weight to every label but the reference: the block's total
            # tie weight once per label, and one subtraction per pixel.
            spread = 0.0
            for r in range(r0, min(r0 + 2, h)):
                for c in range(c0, min(c0 + 2, w)):
                    if valid[r, c]:
                        for t in range(n_ties):
                            ref = tie_labels[t, r, c]
                            if ref >= 0:
                                spread += tie_weight[t, r, c]
                                out_unary[br, bc, ref] -= tie_weight[t, r, c]
            if spread != 0.0:
                for j in range(k):
                    out_unary[br, bc, j] += spread
            if bc < w2 - 1:
                acc = w_right[r0, c0 + 1]
                if r0 + 1 < h:
                    acc += w_right[r0 + 1, c0 + 1]
                out_right[br, bc] = acc
            if br < h2 - 1:
                acc = w_down[r0 + 1, c0]
                if c0 + 1 < w:
                    acc += w_down[r0 + 1, c0 + 1]
                out_down[br, bc] = acc
            b = -1
            if any_valid:
                b = 0
                for j in range(1, k):
                    if out_unary[br, bc, j] < out_unary[br, bc, b]:
                        b = j
            out_best[br, bc] = b


def _tied_argmin(unary, valid, tie_labels, tie_weight, out):
    """Per-pixel label of least unary with the ties folded in (-1 on invalid pixels)."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    cost = np.empty(k, dtype=np.float64)
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                out[r, c] = -1
                continue
            for j in range(k):
                cost[j] = unary[r, c, j]
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0:
                    cost[ref] -= tie_weight[t, r, c]
            best = 0
            for j in range(1, k):
                if cost[j] < cost[best]:
                    best = j
            out[r, c] = best


def _energy_parts(unary, w_right, w_down, valid, labels, tie_labels, tie_weight, out):
    """out[0] = unary sum, out[1] = Potts sum, out[2 + t] = tie t's sum (labels on valid
    pixels must be in range; invalid pixels are skipped, their edges have weight 0)."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    for i in range(out.shape[0]):
        out[i] = 0.0
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            lab = labels[r, c]
            out[0] += unary[r, c, lab]
            if c < w - 1 and labels[r, c + 1] != lab and valid[r, c + 1]:
                out[1] += w_right[r, c]
            if r < h - 1 and labels[r + 1, c] != lab and valid[r + 1, c]:
                out[1] += w_down[r, c]
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0 and ref != lab:
                    out[2 + t] += tie_weight[t, r, c]


def _normal_edge_strength(normals, valid, out):
    """Mean ``1 - n_s . n_q`` over the valid 4-neighbours q of each valid pixel s."""
    h, w, _ = normals.shape
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                out[r, c] = 0.0
                continue
            acc = 0.0
            n = 0
            for dr, dc in ((0, -1), (0, 1), (-1, 0), (1, 0)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and valid[rr, cc]:
                    acc += 1.0 - (normals[r, c, 0] * normals[rr, cc, 0]
                                  + normals[r, c, 1] * normals[rr, cc, 1]
                                  + normals[r, c, 2] * normals[rr, cc, 2])
                    n += 1
            out[r, c] = min(max(acc / n, 0.0), 2.0) if n else 0.0


def _block_majority(labels, valid, n_labels, out):
    """Majority valid label of each 2x2 block (lowest label on ties), -1 for empty blocks."""
    h, w = labels.shape
    h2, w2 = out.shape
    for br in range(h2):
        r0, r1 = 2 * br, min(2 * br + 1, h - 1)
        for bc in range(w2):
            c0, c1 = 2 * bc, min(2 * bc + 1, w - 1)
            # The four labels, -1 where invalid or out of range; a block cut by the
            # image border repeats its pixels, so each must count once.
            a = labels[r0, c0] if valid[r0, c0] and 0 <= labels[r0, c0] < n_labels else -1
            b = labels[r0, c1] if c1 > c0 and valid[r0, c1] and 0 <= labels[r0, c1] < n_labels \
                else -1
            c = labels[r1, c0] if r1 > r0 and valid[r1, c0] and 0 <= labels[r1, c0] < n_labels \
                else -1
            d = labels[r1, c1] if (r1 > r0 and c1 > c0 and valid[r1, c1]
                                   and 0 <= labels[r1, c1] < n_labels) else -1
            best, best_count = -1, 0
            for x in (a, b, c, d):
                if x < 0:
                    continue
                n = (a == x) + (b == x) + (c == x) + (d == x)
                if n > best_count or (n == best_count and x < best):
                    best, best_count = x, n
            out[br, bc] = best


def _region_potts(regions, codes, valid, beta, eps, use_regions, use_lbp, popcount, w_right,
                  w_down):
    """Eq. 8 edge weights straight from region ids and LBP codes (see
    :func:`pcseg.energy.potts_weights`)."""
    h, w = valid.shape
    for r in range(h):
        for c in range(w):
            for dr, dc in ((0, 1), (1, 0)):
                rr, cc = r + dr, c + dc
                if rr >= h or cc >= w:
                    continue
                wt = 0.0
                if valid[r, c] and valid[rr, cc]:
                    if use_regions and regions[r, c] != regions[rr, cc]:
                        wt = beta * eps
                    elif use_lbp:
                        wt = beta * (1.0 - popcount[codes[r, c] ^ codes[rr, cc]] / 8.0)
                    else:
                        wt = beta
                if dr == 0:
                    w_right[r, c] = wt
                else:
                    w_down[r, c] = wt


def _warp_zbuffer(labels, points, rot, trans, fx, fy, cx, cy, depth, tol_m, tol_rel, out):
    """Project labeled points into another camera, keep the nearest per pixel, and keep it
    only where its depth agrees with ``depth`` (see :func:`pcseg.temporal.warp_labels`)."""
    h, w = labels.shape
    h2, w2 = depth.shape
    zbuf = np.full((h2, w2), np.inf)
    out[:, :] = -1
    for r in range(h):
        for c in range(w):
            lab = labels[r, c]
            if lab < 0:
                continue
            px, py, pz = points[r, c, 0], points[r, c, 1], points[r, c, 2]
            x = rot[0, 0] * px + rot[0, 1] * py + rot[0, 2] * pz + trans[0]
            y = rot[1, 0] * px + rot[1, 1] * py + rot[1, 2] * pz + trans[1]
            z = rot[2, 0] * px + rot[2, 1] * py + rot[2, 2] * pz + trans[2]
            if z <= 1e-6:
                continue
            u = int(np.rint(fx * x / z + cx))
            v = int(np.rint(fy * y / z + cy))
            if 0 <= u < w2 and 0 <= v < h2 and z < zbuf[v, u]:
                zbuf[v, u] = z
                out[v, u] = lab
    for v in range(h2):
        for u in range(w2):
            d = depth[v, u]
            if out[v, u] >= 0 and not (d > 0 and abs(zbuf[v, u] - d) <= max(tol_m, tol_rel * d)):
                out[v, u] = -1


def _label_moments(lab, normals, labels, counts, sums, sq):
    """Pixel count, sum and sum of squares of the 6 features (Lab, normal) per label."""
    h, w = labels.shape
    for r in range(h):
        for c in range(w):
            k = labels[r, c]
            if k < 0 or k >= counts.shape[0]:
                continue
            counts[k] += 1
            for d in range(3):
                a = np.float64(lab[r, c, d])
                b = np.float64(normals[r, c, d])
                sums[k, d] += a
                sq[k, d] += a * a
                sums[k, 3 + d] += b
                sq[k, 3 + d] += b * b


icm_sweeps = _njit(_icm_sweeps)
label_moments = _njit(_label_moments)
warp_zbuffer = _njit(_warp_zbuffer)
region_potts = _njit(_region_potts)
block_majority = _njit(_block_majority)
energy_parts = _njit(_energy_parts)
normal_edge_strength = _njit(_normal_edge_strength)
coarsen = _njit(_coarsen)
tied_argmin = _njit(_tied_argmin)
orient_normalize = _njit(_orient_normalize)
gaussian_unaries = _njit(_gaussian_unaries)
