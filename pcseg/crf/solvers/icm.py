"""Iterated conditional modes with checkerboard updates.

All pixels of one colour of the checkerboard are updated given the other colour: they do
not neighbour each other, so each update is the exact conditional minimum. The numpy
reference updates a whole colour at once; the compiled path (a numba kernel, chosen by
:mod:`pcseg.compiled`) visits only the pixels whose neighbourhood changed, counts the
energy while it sweeps, and makes the same choices up to float round-off.
"""

from __future__ import annotations

import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.crf.energy import EnergyTerms, energy, energy_parts, named_parts
from pcseg.crf.solvers.result import SolveResult, final_labels, initial_labels
from pcseg.errors import InputError


def neighbour_costs(labels: np.ndarray, w_right: np.ndarray, w_down: np.ndarray,
                    n_labels: int) -> np.ndarray:
    """Pairwise cost of each label at each pixel given its neighbours' labels.

    ``C[s, k] = sum_{n in N(s)} w_sn [k != L_n]``.

    Parameters
    ----------
    labels : (H, W) int32
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
    n_labels : int

    Returns
    -------
    (H, W, K) float32
    """
    h, w = labels.shape
    onehot = np.zeros((h, w, n_labels), dtype=np.float32)
    np.put_along_axis(onehot, labels[:, :, None], 1.0, axis=2)
    agree = np.zeros_like(onehot)
    total = np.zeros((h, w), dtype=np.float32)
    agree[:, :-1] += w_right[:, :, None] * onehot[:, 1:]
    agree[:, 1:] += w_right[:, :, None] * onehot[:, :-1]
    agree[:-1, :] += w_down[:, :, None] * onehot[1:, :]
    agree[1:, :] += w_down[:, :, None] * onehot[:-1, :]
    total[:, :-1] += w_right
    total[:, 1:] += w_right
    total[:-1, :] += w_down
    total[1:, :] += w_down
    return total[:, :, None] - agree


@kernel
def _icm_sweeps_kernel(unary, best_u, w_right, w_down, valid, movable, init, labels,
                       tie_labels, tie_weight, max_sweeps, tol, deltas, parts0, parts, cost,
                       dirty, row_dirty, row_first, cols):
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

    ``labels`` receives the result: the first pass (:func:`_icm_start_kernel`) fills it
    from ``init`` (:func:`pcseg.crf.energy.start_labels`: the tied unary minimum in its
    holes, 0 on invalid pixels) and computes the energy of these starting labels, every
    move updates it, and the invalid pixels get -1 at the end
    (:func:`~pcseg.crf.solvers.result.final_labels`): no pass over the frame of its own
    for either. ``parts0`` and ``parts`` receive (unary, pairwise, one per
    tie) before and after. Stops after a sweep that gains ``tol * |E_0|`` or less;
    returns the sweeps run. Scratch from the caller (no numpy call in a kernel: each is
    compiled on its own, the first run pays for it): ``cost`` (K,) float64, ``dirty``
    (H, W) bool, ``row_dirty`` (2, H) int64 zeros (dirty pixels per checkerboard colour
    and row: rows with none are skipped whole, and a row's scan stops after its last dirty
    pixel) and ``row_first`` (2, H) int64 (the column of the first dirty pixel, where the
    scan starts; W for none), ``cols`` (W // 2 + 1,) int64 (the dirty columns of one row
    and colour, listed before they are visited). Only the other colour is marked dirty
    during a half-sweep, so its own counts, first columns and lists stay exact while it
    runs.
    """
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    _icm_start_kernel(unary, best_u, w_right, w_down, valid, movable, init, labels,
                      tie_labels, tie_weight, cost, dirty, row_dirty, row_first, parts0)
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
                left = row_dirty[colour, r]
                if left == 0:
                    continue
                row_dirty[colour, r] = 0  # all visited below
                first = row_first[colour, r]
                row_first[colour, r] = w
                # The row's dirty columns of this colour first, without a branch per
                # pixel (a dirty test per pixel mispredicted at every dirty one); the
                # colour's own marks do not change while it is visited.
                n_cols = 0
                for c in range(first, w, 2):
                    cols[n_cols] = c
                    n_cols += dirty[r, c]
                    if n_cols == left:
                        break
                for i_col in range(n_cols):
                    c = cols[i_col]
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
                    # The neighbours have the other colour.
                    if c > 0 and movable[r, c - 1] and not dirty[r, c - 1]:
                        dirty[r, c - 1] = True
                        row_dirty[other, r] += 1
                        if c - 1 < row_first[other, r]:
                            row_first[other, r] = c - 1
                    if c < w - 1 and movable[r, c + 1] and not dirty[r, c + 1]:
                        dirty[r, c + 1] = True
                        row_dirty[other, r] += 1
                        if c + 1 < row_first[other, r]:
                            row_first[other, r] = c + 1
                    if r > 0 and movable[r - 1, c] and not dirty[r - 1, c]:
                        dirty[r - 1, c] = True
                        row_dirty[other, r - 1] += 1
                        if c < row_first[other, r - 1]:
                            row_first[other, r - 1] = c
                    if r < h - 1 and movable[r + 1, c] and not dirty[r + 1, c]:
                        dirty[r + 1, c] = True
                        row_dirty[other, r + 1] += 1
                        if c < row_first[other, r + 1]:
                            row_first[other, r + 1] = c
        deltas[sweep] = gain
        if gain <= min_gain:
            break
    parts[0] = du
    parts[1] = dp
    for i in range(parts0.shape[0]):
        parts[i] += parts0[i]
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                labels[r, c] = -1
    return sweep + 1


@kernel
def _icm_start_kernel(unary, best_u, w_right, w_down, valid, movable, init, labels,
                      tie_labels, tie_weight, cost, dirty, row_dirty, row_first, parts0):
    """The start of :func:`_icm_sweeps_kernel`, in one raster pass: ``labels`` from
    ``init`` (``init`` where it is a label 0..K-1, the tied unary minimum on valid pixels
    where it is not, 0 on invalid pixels), the energy parts of these labels into
    ``parts0`` (unary, pairwise, one per tie), and ``dirty`` = movable pixels that are not
    settled, counted per checkerboard colour and row in ``row_dirty`` (2, H) with the column
    of each row and colour's first in ``row_first`` (2, H; W for none). ``cost`` (K,)
    float64 scratch."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    for i in range(parts0.shape[0]):
        parts0[i] = 0.0
    u0 = 0.0
    p0 = 0.0
    for r in range(h):
        # The starting labels one row ahead: a pixel's settled test reads the row below.
        row_first[0, r] = w
        row_first[1, r] = w
        first = 0 if r == 0 else r + 1
        last = r + 2 if r + 1 < h else h
        for rr in range(first, last):
            for c in range(w):
                lab = init[rr, c]
                if not valid[rr, c]:
                    labels[rr, c] = 0
                elif 0 <= lab < k:
                    labels[rr, c] = lab
                else:
                    # As pcseg.crf.energy._tied_best (kernels of other files are not
                    # called: see pcseg.compiled).
                    for j in range(k):
                        cost[j] = unary[rr, c, j]
                    for t in range(n_ties):
                        ref = tie_labels[t, rr, c]
                        if ref >= 0:
                            cost[ref] -= tie_weight[t, rr, c]
                    b = 0
                    for j in range(1, k):
                        if cost[j] < cost[b]:
                            b = j
                    labels[rr, c] = b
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
                colour = (r + c) % 2
                row_dirty[colour, r] += 1
                if row_first[colour, r] == w:
                    row_first[colour, r] = c
    parts0[0] = u0
    parts0[1] = p0


def _icm_numba(terms: EnergyTerms, init: np.ndarray | None = None, max_sweeps: int = 30,
               tol: float = 1e-6, free: np.ndarray | None = None) -> SolveResult:
    if init is None:
        init = np.full(terms.shape, -1, np.int32)  # all holes: the tied unary minimum
    elif init.shape != terms.shape:
        raise InputError(f"initial labels have shape {init.shape}; expected {terms.shape}")
    lab = np.empty(terms.shape, np.int32)
    tie_labels, tie_weight = terms.tie_arrays()
    deltas = np.zeros(max_sweeps, dtype=np.float64)
    parts0 = np.zeros(2 + len(terms.ties), dtype=np.float64)
    parts = np.zeros_like(parts0)
    movable = terms.valid if free is None else (terms.valid & free)
    # The kernel fills the starting labels (initial_labels), computes the energy and its
    # parts as it sweeps and puts -1 on invalid pixels (final_labels): no separate passes.
    n = _icm_sweeps_kernel(terms.unary, terms.unary_argmin(), terms.w_right, terms.w_down,
                           terms.valid, movable, np.ascontiguousarray(init, np.int32), lab,
                           tie_labels, tie_weight, max_sweeps, tol, deltas, parts0, parts,
                           np.empty(terms.n_labels, np.float64),
                           np.empty(terms.shape, np.bool_),
                           np.zeros((2, terms.shape[0]), np.int64),
                           np.empty((2, terms.shape[0]), np.int64),
                           np.empty(terms.shape[1] // 2 + 1, np.int64))
    e0 = float(parts0.sum())
    trace = [(0, e)
             for e in (e0 - np.concatenate([[0.0], np.cumsum(deltas[:n])])).tolist()]
    named = named_parts(parts, terms.ties)
    return SolveResult(lab, named["total"], named, trace=trace)


@dispatch(_icm_numba)
def icm(terms: EnergyTerms, init: np.ndarray | None = None, max_sweeps: int = 30,
        tol: float = 1e-6, free: np.ndarray | None = None) -> SolveResult:
    """Iterated conditional modes with checkerboard updates.

    Parameters
    ----------
    terms : EnergyTerms
    init : (H, W) int32, optional
        Starting labels (default: the unary minimum).
    max_sweeps : int
        A sweep updates both checkerboard colours.
    tol : float
        Stop after a sweep that lowers the energy by at most ``tol * |E_init|`` (0: run
        until no label changes).
    free : (H, W) bool, optional
        Pixels allowed to change (default: all valid ones); the others keep ``init``.

    Returns
    -------
    SolveResult
        ``trace`` holds the energy after every sweep (level 0).
    """
    t = terms.folded()
    lab = initial_labels(t, init)
    h, w = lab.shape
    parity = (np.add.outer(np.arange(h), np.arange(w)) % 2).astype(bool)
    movable = t.valid if free is None else (t.valid & free)
    masks = (movable & ~parity, movable & parity)
    trace = [(0, energy(lab, t))]
    min_gain = tol * abs(trace[0][1])
    for _ in range(max_sweeps):
        for mask in masks:
            cost = t.unary + neighbour_costs(lab, t.w_right, t.w_down, t.n_labels)
            cur = np.take_along_axis(cost, lab[:, :, None], axis=2)[:, :, 0]
            best = cost.argmin(axis=2).astype(np.int32)
            # Keep the current label on ties, as the compiled kernel does.
            best_cost = np.take_along_axis(cost, best[:, :, None], axis=2)[:, :, 0]
            upd = mask & (best_cost < cur)
            lab[upd] = best[upd]
        trace.append((0, energy(lab, t)))
        if trace[-2][1] - trace[-1][1] <= min_gain:
            break
    labels = final_labels(lab, t)
    # Parts of the unfolded terms, so that they name the ties as the compiled path does.
    return SolveResult(labels, trace[-1][1], energy_parts(labels, terms), trace=trace)
