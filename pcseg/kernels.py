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


def _icm_sweeps(unary, w_right, w_down, valid, labels, tie_labels, tie_weight, max_sweeps,
                min_gain, deltas):
    """Checkerboard ICM in place; ``deltas[i]`` receives the energy decrease of sweep i.

    Every pixel of one checkerboard colour takes the label minimising
    ``U[s, k] + sum_n w_sn [k != L_n] + sum_t w_t(s) [k != P_t(s)]`` given the other
    colour. That cost is ``U[s, k] - sum_{n: L_n = k} w_sn - ...`` plus a constant of the
    pixel, so only the neighbours' own labels are touched. Pixels of one colour do not
    neighbour each other, so the energy decrease of a half-sweep is exactly the sum of the
    per-pixel decreases. Only pixels whose neighbourhood changed are revisited, which makes
    no difference to the result. Stops after a sweep that gains ``min_gain`` or less;
    returns the sweeps run.
    """
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    cost = np.empty(k, dtype=np.float64)
    # A pixel whose own and neighbours' labels did not change since it was last visited
    # would make the same choice again: only "dirty" pixels are visited (all at first).
    dirty = valid.copy()
    for sweep in range(max_sweeps):
        gain = 0.0
        for colour in range(2):
            for r in range(h):
                for c in range((r + colour) % 2, w, 2):
                    if not dirty[r, c]:
                        continue
                    dirty[r, c] = False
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
                    cur = labels[r, c]
                    best = cur
                    for j in range(k):
                        if cost[j] < cost[best]:
                            best = j
                    if best != cur:
                        gain += cost[cur] - cost[best]
                        labels[r, c] = best
                        if c > 0 and valid[r, c - 1]:
                            dirty[r, c - 1] = True
                        if c < w - 1 and valid[r, c + 1]:
                            dirty[r, c + 1] = True
                        if r > 0 and valid[r - 1, c]:
                            dirty[r - 1, c] = True
                        if r < h - 1 and valid[r + 1, c]:
                            dirty[r + 1, c] = True
        deltas[sweep] = gain
        if gain <= min_gain:
            return sweep + 1
    return max_sweeps


def _gaussian_unaries(x, y, valid, mean, inv2var, const, out):
    """``out[s, k] = sum_c (z_sc - mean_kc)^2 * inv2var_kc + const_k`` on valid pixels,
    with z the 6 channels of x (H, W, 3) and y (H, W, 3); 0 elsewhere."""
    h, w, _ = x.shape
    k = mean.shape[0]
    for r in range(h):
        for q in range(w):
            if not valid[r, q]:
                for j in range(k):
                    out[r, q, j] = 0.0
                continue
            z0, z1, z2 = x[r, q, 0], x[r, q, 1], x[r, q, 2]
            z3, z4, z5 = y[r, q, 0], y[r, q, 1], y[r, q, 2]
            for j in range(k):
                d0, d1, d2 = z0 - mean[j, 0], z1 - mean[j, 1], z2 - mean[j, 2]
                d3, d4, d5 = z3 - mean[j, 3], z4 - mean[j, 4], z5 - mean[j, 5]
                out[r, q, j] = (const[j] + d0 * d0 * inv2var[j, 0] + d1 * d1 * inv2var[j, 1]
                                + d2 * d2 * inv2var[j, 2] + d3 * d3 * inv2var[j, 3]
                                + d4 * d4 * inv2var[j, 4] + d5 * d5 * inv2var[j, 5])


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


def _block_unary(unary, valid, tie_labels, tie_weight, out):
    """``out[B, k] = sum_{s in B, valid} (U[s, k] + sum_t w_t(s) [k != P_t(s)])`` over 2x2
    blocks B (``out`` is (ceil(H/2), ceil(W/2), K), zero-filled by the caller)."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            br, bc = r // 2, c // 2
            for j in range(k):
                out[br, bc, j] += unary[r, c, j]
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0:
                    wt = tie_weight[t, r, c]
                    for j in range(k):
                        out[br, bc, j] += wt
                    out[br, bc, ref] -= wt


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
    counts = np.zeros(n_labels, dtype=np.int64)
    for br in range(h2):
        for bc in range(w2):
            counts[:] = 0
            any_valid = False
            for r in range(2 * br, min(2 * br + 2, h)):
                for c in range(2 * bc, min(2 * bc + 2, w)):
                    lab = labels[r, c]
                    if valid[r, c] and 0 <= lab < n_labels:
                        counts[lab] += 1
                        any_valid = True
            out[br, bc] = np.argmax(counts) if any_valid else -1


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
block_unary = _njit(_block_unary)
tied_argmin = _njit(_tied_argmin)
orient_normalize = _njit(_orient_normalize)
gaussian_unaries = _njit(_gaussian_unaries)
