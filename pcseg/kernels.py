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


def _njit(func, inline=False):
    """Compiled ``func``; ``inline=True`` for small helpers called per pixel by other
    kernels, so that the call costs nothing."""
    if not AVAILABLE:
        return None
    return numba.njit(cache=True, nogil=True, inline="always" if inline else "never")(func)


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

    The first pass (:func:`_icm_start`) also computes the energy of the starting labels,
    and every move updates it. ``parts0`` and ``parts`` receive (unary, pairwise, one per
    tie) before and after. Stops after a sweep that gains ``tol * |E_0|`` or less;
    returns the sweeps run.
    """
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    cost = np.empty(k, dtype=np.float64)
    dirty = np.empty((h, w), dtype=np.bool_)
    # Dirty pixels per checkerboard colour and row: rows with none are skipped whole.
    row_dirty = np.zeros((2, h), dtype=np.int64)
    icm_start(unary, best_u, w_right, w_down, valid, movable, labels, tie_labels, tie_weight,
              dirty, row_dirty, parts0)
    for i in range(parts0.shape[0]):
        parts[i] = 0.0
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
            other = 1 - colour
            for r in range(h):
                if row_dirty[colour, r] == 0:
                    continue
                for c in range((r + colour) % 2, w, 2):
                    if not dirty[r, c]:
                        continue
                    dirty[r, c] = False
                    row_dirty[colour, r] -= 1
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
                    # The neighbours have the other colour.
                    if c > 0 and movable[r, c - 1] and not dirty[r, c - 1]:
                        dirty[r, c - 1] = True
                        row_dirty[other, r] += 1
                    if c < w - 1 and movable[r, c + 1] and not dirty[r, c + 1]:
                        dirty[r, c + 1] = True
                        row_dirty[other, r] += 1
                    if r > 0 and movable[r - 1, c] and not dirty[r - 1, c]:
                        dirty[r - 1, c] = True
                        row_dirty[other, r - 1] += 1
                    if r < h - 1 and movable[r + 1, c] and not dirty[r + 1, c]:
                        dirty[r + 1, c] = True
                        row_dirty[other, r + 1] += 1
        deltas[sweep] = gain
        if gain <= min_gain:
            break
    parts[0] = du
    parts[1] = dp
    for i in range(parts0.shape[0]):
        parts[i] += parts0[i]
    return sweep + 1


def _icm_start(unary, best_u, w_right, w_down, valid, movable, labels, tie_labels, tie_weight,
               dirty, row_dirty, parts0):
    """The start of :func:`_icm_sweeps`, in one raster pass: the energy parts of
    ``labels`` into ``parts0`` (unary, pairwise, one per tie), and ``dirty`` = movable
    pixels that are not settled, counted per checkerboard colour and row in ``row_dirty``
    (2, H)."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    for i in range(parts0.shape[0]):
        parts0[i] = 0.0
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
            # Any neighbour with another label unsettles, valid or not (the edge weights
            # to invalid pixels are 0 by construction; this does not rely on it).
            if c < w - 1 and labels[r, c + 1] != cur:
                settled = False
                if valid[r, c + 1]:
                    p0 += w_right[r, c]
            if r < h - 1 and labels[r + 1, c] != cur:
                settled = False
                if valid[r + 1, c]:
                    p0 += w_down[r, c]
            if (c > 0 and labels[r, c - 1] != cur) or (r > 0 and labels[r - 1, c] != cur):
                settled = False
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0 and ref != cur:
                    parts0[2 + t] += tie_weight[t, r, c]
                    settled = False
            d = movable[r, c] and not settled
            dirty[r, c] = d
            if d:
                row_dirty[(r + c) % 2, r] += 1
    parts0[0] = u0
    parts0[1] = p0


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
    """Normalise normals, flip those facing away from the camera, zero invalid pixels.

    ``points``, ``normals`` and the outputs are (H, W, 3) float32 C-contiguous.
    """
    h, w = depth_valid.shape
    p = points.reshape(h, 3 * w)
    n = normals.reshape(h, 3 * w)
    op = out_points.reshape(h, 3 * w)
    on = out_normals.reshape(h, 3 * w)
    inf = np.float32(np.inf)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for r in range(h):
        # Branch-free, flat indices, and np.divide rather than `/` (numba checks every `/`
        # for a zero divisor, a branch that stops the loop vectorising). n / -norm equals
        # -(n / norm) exactly, so the sign is applied after the division.
        for c in range(w):
            j = 3 * c
            px, py, pz = p[r, j], p[r, j + 1], p[r, j + 2]
            nx, ny, nz = n[r, j], n[r, j + 1], n[r, j + 2]
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            ok = (depth_valid[r, c] & (norm > 1e-6) & (norm < inf) & (abs(px) < inf)
                  & (abs(py) < inf) & (abs(pz) < inf))
            out_valid[r, c] = ok
            norm = norm if ok else one
            sign = -one if nx * px + ny * py + nz * pz > 0 else one
            op[r, j] = px if ok else zero
            op[r, j + 1] = py if ok else zero
            op[r, j + 2] = pz if ok else zero
            on[r, j] = sign * np.divide(nx, norm) if ok else zero
            on[r, j + 1] = sign * np.divide(ny, norm) if ok else zero
            on[r, j + 2] = sign * np.divide(nz, norm) if ok else zero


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


def _tied_best(unary, tie_labels, tie_weight, r, c, cost):
    """The label of least unary at pixel (r, c) with the ties folded in (``cost`` (K,)
    float64 is scratch); inlined into the kernels below."""
    k = unary.shape[2]
    for j in range(k):
        cost[j] = unary[r, c, j]
    for t in range(tie_labels.shape[0]):
        ref = tie_labels[t, r, c]
        if ref >= 0:
            cost[ref] -= tie_weight[t, r, c]
    best = 0
    for j in range(1, k):
        if cost[j] < cost[best]:
            best = j
    return best


def _tied_argmin(unary, valid, tie_labels, tie_weight, out):
    """Per-pixel label of least unary with the ties folded in (-1 on invalid pixels)."""
    h, w, k = unary.shape
    cost = np.empty(k, dtype=np.float64)
    for r in range(h):
        for c in range(w):
            out[r, c] = tied_best(unary, tie_labels, tie_weight, r, c, cost) if valid[r, c] \
                else -1


def _start_labels(init, unary, valid, tie_labels, tie_weight, out):
    """Starting labels in one pass: ``init`` where it is a label (0..K-1), the label of
    least unary with the ties folded in on valid pixels where it is not, 0 on invalid
    pixels."""
    h, w, k = unary.shape
    cost = np.empty(k, dtype=np.float64)
    for r in range(h):
        for c in range(w):
            lab = init[r, c]
            if not valid[r, c]:
                out[r, c] = 0
            elif 0 <= lab < k:
                out[r, c] = lab
            else:
                out[r, c] = tied_best(unary, tie_labels, tie_weight, r, c, cost)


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
    """Mean ``1 - n_s . n_q`` over the valid 4-neighbours q of each valid pixel s.

    ``normals`` is (H, W, 3) float32 C-contiguous. Summed in float64 in the order left,
    right, up, down.
    """
    h, w, _ = normals.shape
    nf = normals.reshape(h, 3 * w)
    # Rows are split into x, y, z planes once (a strided load would be a gather in every
    # loop below). Each neighbour pair's term is computed once for both pixels (the
    # products commute, so it is bit-identical either way). A missing or invalid
    # neighbour adds +0.0 and no count, which leaves the sum bit-identical to skipping
    # it and keeps the loops free of branches, so that they vectorise.
    planes = np.empty((2, 3, w), dtype=np.float32)
    horiz = np.zeros(w + 1)
    horiz_n = np.zeros(w + 1)
    vert = np.zeros((2, w))
    vert_n = np.zeros((2, w))
    left, right, pair = horiz[:w], horiz[1:], horiz[1:w]
    left_n, right_n, pair_n = horiz_n[:w], horiz_n[1:], horiz_n[1:w]
    for r in range(h):
        # planes[r % 2] holds row r, the other one row r + 1.
        cur, below = planes[r % 2], planes[(r + 1) % 2]
        if r == 0:
            row = nf[0]
            for c in range(w):
                cur[0, c], cur[1, c], cur[2, c] = row[3 * c], row[3 * c + 1], row[3 * c + 2]
        if r < h - 1:
            row = nf[r + 1]
            for c in range(w):
                below[0, c], below[1, c], below[2, c] = (row[3 * c], row[3 * c + 1],
                                                         row[3 * c + 2])
        ax, ay, az = cur[0], cur[1], cur[2]
        bx, by, bz = cur[0][1:], cur[1][1:], cur[2][1:]
        va, vb = valid[r], valid[r][1:]
        for c in range(w - 1):
            ok = va[c] & vb[c]
            pair[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
            pair_n[c] = 1.0 if ok else 0.0
        # vert[r % 2] pairs row r with row r + 1; the other one, row r - 1 with row r.
        up, up_n = vert[(r + 1) % 2], vert_n[(r + 1) % 2]
        down, down_n = vert[r % 2], vert_n[r % 2]
        if r == 0:
            up[:] = 0.0
            up_n[:] = 0.0
        if r < h - 1:
            bx, by, bz = below[0], below[1], below[2]
            vb = valid[r + 1]
            for c in range(w):
                ok = va[c] & vb[c]
                down[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
                down_n[c] = 1.0 if ok else 0.0
        else:
            down[:] = 0.0
            down_n[:] = 0.0
        o = out[r]
        for c in range(w):
            acc = left[c] + right[c] + up[c] + down[c]
            n = left_n[c] + right_n[c] + up_n[c] + down_n[c]
            # np.divide: `/` would add numba's zero-divisor branch. No neighbour: 0 / 1.
            mean = np.divide(acc, max(n, 1.0))
            # Clamped as min(max(mean, 0), 2) would, NaN included.
            mean = 0.0 if 0.0 > mean else mean
            o[c] = 2.0 if mean > 2.0 else mean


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


def _orient_row(points, normals, valid, out_normals):
    """One row of :func:`_orient_normalize`, in place: ``valid`` (W,) bool goes in as the
    depth mask and comes out as the final mask, ``points`` (3W,) is zeroed where invalid,
    ``normals`` (3W,) float32 in, ``out_normals`` (3W,) float32 out.

    Same arithmetic as :func:`_orient_normalize`. Rows are flat (an (W, 3) view would not
    vectorise), and each array is read and written through a single argument, so that
    no runtime overlap check sends the loop to its scalar version.
    """
    inf = np.float32(np.inf)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for c in range(valid.shape[0]):
        j = 3 * c
        px, py, pz = points[j], points[j + 1], points[j + 2]
        nx, ny, nz = normals[j], normals[j + 1], normals[j + 2]
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        ok = (valid[c] & (norm > 1e-6) & (norm < inf) & (abs(px) < inf) & (abs(py) < inf)
              & (abs(pz) < inf))
        valid[c] = ok
        norm = norm if ok else one
        sign = -one if nx * px + ny * py + nz * pz > 0 else one
        points[j] = px if ok else zero
        points[j + 1] = py if ok else zero
        points[j + 2] = pz if ok else zero
        out_normals[j] = sign * np.divide(nx, norm) if ok else zero
        out_normals[j + 1] = sign * np.divide(ny, norm) if ok else zero
        out_normals[j + 2] = sign * np.divide(nz, norm) if ok else zero


def _box_row(padded, window, out):
    """``out[c] = sum_{k < window} padded[c + k]`` per channel, rounded to float32.

    ``padded`` is (N + window, 3) float64 (the row with its zero borders and one spare
    zero pixel), ``out`` (N, 3) float32.
    """
    n = out.shape[0]
    half = n // 2
    # A running sum is one long chain of dependent additions; the two halves of the row
    # run side by side so that two chains per channel overlap.
    a, a_ahead = padded, padded[window:]
    b, b_ahead = padded[half:], padded[half + window:]
    out_b = out[half:]
    a0 = a1 = a2 = b0 = b1 = b2 = 0.0
    for k in range(window):
        a0 += a[k, 0]
        a1 += a[k, 1]
        a2 += a[k, 2]
        b0 += b[k, 0]
        b1 += b[k, 1]
        b2 += b[k, 2]
    for c in range(half):
        out[c, 0] = a0
        out[c, 1] = a1
        out[c, 2] = a2
        out_b[c, 0] = b0
        out_b[c, 1] = b1
        out_b[c, 2] = b2
        a0 += a_ahead[c, 0] - a[c, 0]
        a1 += a_ahead[c, 1] - a[c, 1]
        a2 += a_ahead[c, 2] - a[c, 2]
        b0 += b_ahead[c, 0] - b[c, 0]
        b1 += b_ahead[c, 1] - b[c, 1]
        b2 += b_ahead[c, 2] - b[c, 2]
    if n - half > half:
        out_b[half, 0] = b0
        out_b[half, 1] = b1
        out_b[half, 2] = b2


def _smoothed_cloud(points, normals, depth, window, valid):
    """Orient, normalise and mask the normals, sum them over a ``window`` x ``window``
    box, then orient, normalise and mask the sums; in place.

    Equals :func:`_orient_normalize` (mask ``depth > 0``), ``cv2.boxFilter(...,
    normalize=False, borderType=cv2.BORDER_CONSTANT)`` on its normals, then
    :func:`_orient_normalize` again, in one pass over the rows. ``points`` (H, W, 3)
    float32 is zeroed where invalid; ``normals`` (H, W, 3) float32 holds the raw normals
    and receives the smoothed unit normals; ``valid`` (H, W) bool receives the mask.
    """
    h, w = depth.shape
    w3 = 3 * w
    before = window // 2
    after = window - 1 - before
    p = points.reshape(h, w3)
    n = normals.reshape(h, w3)
    # The oriented normals of the last window + 1 rows; row i - window leaves the
    # vertical sum when row i enters, so both must still be held.
    slots = window + 1
    ring = np.zeros((slots, w3), dtype=np.float32)
    # Vertical sums with their zero borders. Float64 like OpenCV's box filter on float32:
    # adding and removing rows leaves drift far below float32 resolution.
    padded = np.zeros((w + window, 3), dtype=np.float64)
    vsum = padded[before:before + w].reshape(-1)
    box = np.empty((w, 3), dtype=np.float32)
    box_flat = box.reshape(-1)
    for i in range(h + after):
        old = ring[(i - window) % slots]
        if i < h:
            new = ring[i % slots]
            for c in range(w):
                valid[i, c] = depth[i, c] > 0
            orient_row(p[i], n[i], valid[i], new)
            for j in range(w3):
                vsum[j] += np.float64(new[j]) - np.float64(old[j])
        else:
            for j in range(w3):
                vsum[j] -= old[j]
        # Raw row i has been read, so output row r = i - after (all of whose window is
        # now summed) may overwrite its normals.
        r = i - after
        if r >= 0:
            box_row(padded, window, box)
            orient_row(p[r], box_flat, valid[r], n[r])


def _lbp_codes(gray, out):
    """8-neighbour LBP codes of ``gray`` (H, W), bit i set where the i-th neighbour
    (clockwise from the top-left) is >= the centre, borders against their replicated
    edge; ``out`` (H, W) uint8."""
    h, w = gray.shape
    one, two, three, four = np.uint8(1), np.uint8(2), np.uint8(3), np.uint8(4)
    five, six, seven = np.uint8(5), np.uint8(6), np.uint8(7)
    for r in range(h):
        up, mid, down = gray[max(r - 1, 0)], gray[r], gray[min(r + 1, h - 1)]
        o = out[r]
        for c in (0, w - 1):
            cm, cp = max(c - 1, 0), min(c + 1, w - 1)
            g = mid[c]
            o[c] = (np.uint8(up[cm] >= g) | (np.uint8(up[c] >= g) << one)
                    | (np.uint8(up[cp] >= g) << two) | (np.uint8(mid[cp] >= g) << three)
                    | (np.uint8(down[cp] >= g) << four) | (np.uint8(down[c] >= g) << five)
                    | (np.uint8(down[cm] >= g) << six) | (np.uint8(mid[cm] >= g) << seven))
        # Interior columns through shifted views: no clamping, so the loop vectorises.
        ul, uc, ur = up[:w - 2], up[1:w - 1], up[2:]
        ml, mc, mr = mid[:w - 2], mid[1:w - 1], mid[2:]
        dl, dc, dr = down[:w - 2], down[1:w - 1], down[2:]
        oc = o[1:w - 1]
        for c in range(w - 2):
            g = mc[c]
            oc[c] = (np.uint8(ul[c] >= g) | (np.uint8(uc[c] >= g) << one)
                     | (np.uint8(ur[c] >= g) << two) | (np.uint8(mr[c] >= g) << three)
                     | (np.uint8(dr[c] >= g) << four) | (np.uint8(dc[c] >= g) << five)
                     | (np.uint8(dl[c] >= g) << six) | (np.uint8(ml[c] >= g) << seven))


def _otsu_valid(values, valid):
    """Otsu threshold of ``values[valid]``, as :func:`pcseg.features.otsu_threshold`
    computes it: the values rescaled to 0..255 and rounded (half to even), then OpenCV's
    ``THRESH_OTSU`` arithmetic on their histogram.

    ``values`` (H, W) float32, finite where valid; ``valid`` (H, W) bool.
    """
    h, w = valid.shape
    # Min and max over integer keys that sort like the (finite) float32 values: integer
    # reductions vectorise, floating-point ones (NaN order) do not.
    bits = values.view(np.int32)
    sign_free = np.int32(0x7fffffff)
    top, bottom = np.int32(0x7fffffff), np.int32(-0x80000000)
    count = 0
    lo_key, hi_key = top, bottom
    for r in range(h):
        br, mr = bits[r], valid[r]
        for c in range(w):
            b = br[c]
            key = b ^ ((b >> 31) & sign_free)
            ok = mr[c]
            lo_key = min(lo_key, key if ok else top)
            hi_key = max(hi_key, key if ok else bottom)
            count += ok
    if count == 0:
        return 0.0
    # The key map is its own inverse.
    ends = np.array([lo_key, hi_key], dtype=np.int32)
    ends ^= (ends >> 31) & sign_free
    lo = np.float64(ends.view(np.float32)[0])
    hi = np.float64(ends.view(np.float32)[1])
    if hi <= lo:
        return hi
    span = hi - lo
    # Bins first (vectorised; invalid pixels go to a spare bin 256), then the counts
    # into four interleaved histograms: most values share a few bins, and a single
    # histogram would chain every increment on the previous one.
    hist4 = np.zeros((4, 257), dtype=np.int64)
    bins = np.empty(w, dtype=np.int64)
    for r in range(h):
        vr, mr = values[r], valid[r]
        for c in range(w):
            b = np.rint(np.divide(np.float64(vr[c]) - lo, span) * 255.0)
            bins[c] = np.int64(b) if mr[c] else 256
        for c in range(w):
            hist4[c & 3, bins[c]] += 1
    hist = hist4[0, :256] + hist4[1, :256] + hist4[2, :256] + hist4[3, :256]
    # OpenCV's getThreshVal_Otsu_8u, operation for operation (ties keep the first bin).
    scale = np.divide(1.0, count)
    mu = 0.0
    for i in range(256):
        mu += i * np.float64(hist[i])
    mu *= scale
    mu1 = 0.0
    q1 = 0.0
    max_sigma = 0.0
    max_val = 0.0
    flt_epsilon = 1.1920928955078125e-07
    for i in range(256):
        p_i = hist[i] * scale
        mu1 *= q1
        q1 += p_i
        q2 = 1.0 - q1
        if min(q1, q2) < flt_epsilon or max(q1, q2) > 1.0 - flt_epsilon:
            continue
        mu1 = np.divide(mu1 + i * p_i, q1)
        mu2 = np.divide(mu - q1 * mu1, q2)
        sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2)
        if sigma > max_sigma:
            max_sigma = sigma
            max_val = np.float64(i)
    return lo + max_val / 255.0 * span


def _nearest_region(comp, nearest, valid, out, sizes):
    """Region of every valid pixel from its nearest inner pixel, and region sizes.

    ``comp`` (H, W) int32: component ids (1..R) of the inner pixels, 0 elsewhere.
    ``nearest`` (H, W) int32: 1-based index, in raster order, of each pixel's nearest
    inner pixel (``cv2.distanceTransformWithLabels`` with ``DIST_LABEL_PIXEL`` on the
    non-inner mask). ``out`` (H, W) int32 receives ``comp - 1`` of that pixel, -1 where
    not valid; ``sizes`` (R,) int64 is incremented by the valid pixels of each region.
    """
    h, w = comp.shape
    # ids[k] = component of the k-th inner pixel. Written for every pixel and advanced
    # only past inner ones: no branch.
    ids = np.empty(h * w + 1, dtype=np.int32)
    k = 0
    for r in range(h):
        cr = comp[r]
        for c in range(w):
            ids[k] = cr[c] - 1
            k += cr[c] > 0
    if w == 0:
        return
    for r in range(h):
        nr, vr, o = nearest[r], valid[r], out[r]
        for c in range(w):
            o[c] = ids[nr[c] - 1] if vr[c] else -1
        # Sizes by runs: regions are contiguous, and one increment per pixel would chain
        # on the same counter.
        prev = o[0]
        run = 0
        for c in range(w):
            j = o[c]
            if j != prev:
                if prev >= 0:
                    sizes[prev] += run
                prev = j
                run = 0
            run += 1
        if prev >= 0:
            sizes[prev] += run


def _remap_labels(labels, table):
    """``labels = table[labels]`` in place where ``labels >= 0``; ``labels`` (H, W)."""
    h, w = labels.shape
    for r in range(h):
        lr = labels[r]
        for c in range(w):
            k = lr[c]
            lr[c] = table[k] if k >= 0 else k


icm_start = _njit(_icm_start)
icm_sweeps = _njit(_icm_sweeps)
label_moments = _njit(_label_moments)
warp_zbuffer = _njit(_warp_zbuffer)
region_potts = _njit(_region_potts)
block_majority = _njit(_block_majority)
energy_parts = _njit(_energy_parts)
normal_edge_strength = _njit(_normal_edge_strength)
coarsen = _njit(_coarsen)
tied_best = _njit(_tied_best, inline=True)
tied_argmin = _njit(_tied_argmin)
start_labels = _njit(_start_labels)
orient_normalize = _njit(_orient_normalize)
gaussian_unaries = _njit(_gaussian_unaries)
orient_row = _njit(_orient_row)
box_row = _njit(_box_row)
smoothed_cloud = _njit(_smoothed_cloud)
lbp_codes = _njit(_lbp_codes)
otsu_valid = _njit(_otsu_valid)
nearest_region = _njit(_nearest_region)
remap_labels = _njit(_remap_labels)
