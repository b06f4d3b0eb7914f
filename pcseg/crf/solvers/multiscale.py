"""Minimisers of the energy in :mod:`pcseg.energy`, single- and multi-scale.

- :func:`icm`: iterated conditional modes with checkerboard updates, vectorised (all
  pixels of one colour of the checkerboard change at once; they do not neighbour each
  other, so each update is the exact conditional minimum given the other colour).
- :func:`alpha_expansion`: Boykov-Veksler-Zabih expansion moves, each solved exactly by
  a graph cut (PyMaxflow).
- :func:`solve`: the top-down multi-scale scheme: solve the coarsest level of the Haar
  pyramid, project the labels to the next finer level, tie each pixel to its parent's
  label (beta2, the inter-scale clique C3) and solve that level, down to the finest.

Every solver returns its labels with the energy computed by :func:`pcseg.energy.energy`
on the finest level, so different solvers compare.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from pcseg import kernels
from pcseg.crf.energy import LabelTie, energy, energy_parts, named_parts
from pcseg.errors import InputError, check_choice
from pcseg.crf.pyramid import build_pyramid, downsample_labels, upsample_labels

log = logging.getLogger(__name__)

SOLVERS = ("icm", "expansion")


@dataclass
class SolveResult:
    """Output of a solver.

    Attributes
    ----------
    labels : (H, W) int32
        0..K-1 on valid pixels, -1 elsewhere.
    energy : float
        Energy of ``labels`` under the finest-level terms.
    parts : dict
        The energy split into unary, pairwise and ties.
    trace : list of (int, float)
        (level, energy at that level) after every sweep / move, coarsest level first.
    level_ms : dict
        Milliseconds spent solving each level.
    """

    labels: np.ndarray
    energy: float
    parts: dict = field(default_factory=dict)
    trace: list = field(default_factory=list)
    level_ms: dict = field(default_factory=dict)


def _start(terms, init):
    if init is None:
        lab = terms.argmin()
    else:
        if init.shape != terms.shape:
            raise InputError(f"initial labels have shape {init.shape}; expected {terms.shape}")
        if kernels.AVAILABLE:
            # Unusable starting labels (a warped previous frame's holes) are filled
            # where they are: the argmin of the whole frame is not needed.
            lab = np.empty(terms.shape, dtype=np.int32)
            kernels.start_labels(np.ascontiguousarray(init, dtype=np.int32), terms.unary,
                                 terms.valid, *terms.tie_arrays(), lab)
            return lab
        lab = np.where(terms.valid, init, 0).astype(np.int32, copy=False)
        bad = (lab < 0) | (lab >= terms.n_labels)
        if bad.any():
            lab[bad] = terms.argmin()[bad]
    lab[~terms.valid] = 0
    return lab


def _finish(labels, terms):
    return np.where(terms.valid, labels, -1).astype(np.int32, copy=False)


def neighbour_costs(labels, w_right, w_down, n_labels):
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


def icm(terms, init=None, max_sweeps=30, tol=1e-6, free=None, fast=None):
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
    fast : bool, optional
        Use the compiled kernel (default: when numba is installed). Both visit pixels in
        the same order and make the same choices up to float round-off.

    Returns
    -------
    SolveResult
        ``trace`` holds the energy after every sweep (level 0).
    """
    if kernels.AVAILABLE if fast is None else fast:
        return _icm_compiled(terms, init, max_sweeps, tol, free)
    t = terms.folded()
    lab = _start(t, init)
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
    labels = _finish(lab, t)
    # Parts of the unfolded terms, so that they name the ties as the compiled path does.
    return SolveResult(labels, trace[-1][1], energy_parts(labels, terms), trace=trace)


def _icm_compiled(terms, init, max_sweeps, tol, free):
    lab = _start(terms, init)
    tie_labels, tie_weight = terms.tie_arrays()
    deltas = np.zeros(max_sweeps, dtype=np.float64)
    parts0 = np.zeros(2 + len(terms.ties), dtype=np.float64)
    parts = np.zeros_like(parts0)
    movable = terms.valid if free is None else (terms.valid & free)
    # The kernel computes the energy and its parts as it sweeps (no separate passes).
    n = kernels.icm_sweeps(terms.unary, terms.unary_argmin(), terms.w_right, terms.w_down,
                           terms.valid, movable, lab, tie_labels, tie_weight, max_sweeps, tol,
                           deltas, parts0, parts)
    e0 = float(parts0.sum())
    trace = [(0, e)
             for e in (e0 - np.concatenate([[0.0], np.cumsum(deltas[:n])])).tolist()]
    named = named_parts(parts, terms.ties)
    return SolveResult(_finish(lab, terms), named["total"], named, trace=trace)


class _MoveProblem:
    """The part of the energy that expansion moves on ``free`` pixels can change.

    Only the free pixels' unaries and the edges with at least one free end are kept, so a
    move costs time in proportion to the free pixels, not to the frame.
    """

    def __init__(self, t, free):
        h, w = t.shape
        self.free = np.flatnonzero(free)
        self.unary = t.unary.reshape(-1, t.n_labels)[self.free].astype(np.float64)
        node = np.full(h * w, -1, dtype=np.int64)
        node[self.free] = np.arange(self.free.size)
        idx = np.arange(h * w).reshape(h, w)
        p = np.concatenate([idx[:, :-1].ravel(), idx[:-1, :].ravel()])
        q = np.concatenate([idx[:, 1:].ravel(), idx[1:, :].ravel()])
        wgt = np.concatenate([t.w_right.ravel(), t.w_down.ravel()]).astype(np.float64)
        keep = (wgt > 0) & ((node[p] >= 0) | (node[q] >= 0))
        self.p, self.q, self.w = p[keep], q[keep], wgt[keep]
        self.np_, self.nq = node[self.p], node[self.q]

    def energy(self, flat):
        """Energy of the kept terms for flat labels (the rest does not change)."""
        u = np.take_along_axis(self.unary, flat[self.free][:, None], axis=1).sum()
        return float(u + (self.w * (flat[self.p] != flat[self.q])).sum())

    def move(self, flat, alpha, maxflow):
        """Best labeling within one alpha-expansion of ``flat`` (one graph cut).

        Node x_s = 1 switches s to alpha, x_s = 0 keeps its label; only free pixels are
        nodes, the others keep their labels (x = 0). For a Potts edge of weight w between
        p and q, with E_ab the cost at (x_p, x_q) = (a, b): E_00 = w [l_p != l_q],
        E_01 = w [l_p != alpha], E_10 = w [l_q != alpha], E_11 = 0, and
        E = E_00 + (E_10 - E_00) x_p - E_10 x_q + D (1 - x_p) x_q with
        D = E_01 + E_10 - E_00 >= 0 (Potts is a metric), so the move is a graph cut. With
        q fixed (x_q = 0) the edge is the unary (E_10 - E_00) x_p of p; with p fixed it is
        (E_01 - E_00) x_q of q.
        """
        n = self.free.size
        cur = flat[self.free]
        cost0 = np.take_along_axis(self.unary, cur[:, None], axis=1)[:, 0].copy()
        cost1 = self.unary[:, alpha].copy()
        lp, lq = flat[self.p], flat[self.q]
        e00 = self.w * (lp != lq)
        e01 = self.w * (lp != alpha)
        e10 = self.w * (lq != alpha)
        fp, fq = self.np_ >= 0, self.nq >= 0
        cost1 += np.bincount(self.np_[fp], weights=(e10 - e00)[fp], minlength=n)
        both = fp & fq
        cost1 -= np.bincount(self.nq[both], weights=e10[both], minlength=n)
        only_q = fq & ~fp
        cost1 += np.bincount(self.nq[only_q], weights=(e01 - e00)[only_q], minlength=n)
        d = (e01 + e10 - e00)[both]
        g = maxflow.Graph[float](n, int(both.sum()))
        g.add_nodes(n)
        keep = d > 0
        if keep.any():
            g.add_edges(self.np_[both][keep], self.nq[both][keep], d[keep],
                        np.zeros(int(keep.sum())))
        # x = 1 (sink side) pays the source capacity, x = 0 the sink capacity.
        m = np.minimum(cost0, cost1)
        g.add_grid_tedges(np.arange(n), cost1 - m, cost0 - m)
        g.maxflow()
        new = flat.copy()
        new[self.free[g.get_grid_segments(np.arange(n))]] = alpha
        return new


def _dense_move(t, lab, alpha, maxflow, free):
    """:meth:`_MoveProblem.move` on (H, W) arrays: faster when most pixels are free.

    Node x_s = 1 switches s to alpha, x_s = 0 keeps its label; only ``free`` pixels are
    nodes, the others keep their labels (x = 0). For a Potts edge of weight w between p
    and q, with E_ab the cost at (x_p, x_q) = (a, b): E_00 = w [l_p != l_q],
    E_01 = w [l_p != alpha], E_10 = w [l_q != alpha], E_11 = 0, and
    E = E_00 + (E_10 - E_00) x_p - E_10 x_q + D (1 - x_p) x_q with
    D = E_01 + E_10 - E_00 >= 0 (Potts is a metric), so the move is a graph cut. With q
    fixed (x_q = 0) the edge is the unary (E_10 - E_00) x_p of p; with p fixed it is
    (E_01 - E_00) x_q of q.
    """
    flat = np.flatnonzero(free)
    n = flat.size
    if n == 0:
        return lab
    node = np.full(lab.size, -1, dtype=np.int64)
    node[flat] = np.arange(n)
    node = node.reshape(lab.shape)
    cost0 = np.take_along_axis(t.unary, lab[:, :, None], axis=2)[:, :, 0][free].astype(np.float64)
    cost1 = t.unary[:, :, alpha][free].astype(np.float64)
    g = maxflow.Graph[float](n, 2 * n)
    g.add_nodes(n)
    for a, b, wgt in (((slice(None), slice(None, -1)), (slice(None), slice(1, None)), t.w_right),
                      ((slice(None, -1), slice(None)), (slice(1, None), slice(None)), t.w_down)):
        lp, lq = lab[a], lab[b]
        e00 = wgt * (lp != lq)
        e01 = wgt * (lp != alpha)
        e10 = wgt * (lq != alpha)
        fp, fq = free[a], free[b]
        ip, iq = node[a], node[b]
        cost1 += np.bincount(ip[fp], weights=(e10 - e00)[fp], minlength=n)
        both = fp & fq
        cost1 -= np.bincount(iq[both], weights=e10[both], minlength=n)
        only_q = fq & ~fp
        cost1 += np.bincount(iq[only_q], weights=(e01 - e00)[only_q], minlength=n)
        d = (e01 + e10 - e00)[both]
        keep = d > 0
        if keep.any():
            g.add_edges(ip[both][keep], iq[both][keep], d[keep], np.zeros(int(keep.sum())))
    # x = 1 (sink side) pays the source capacity, x = 0 the sink capacity.
    m = np.minimum(cost0, cost1)
    g.add_grid_tedges(np.arange(n), cost1 - m, cost0 - m)
    g.maxflow()
    switch = g.get_grid_segments(np.arange(n))
    new = lab.copy()
    new.ravel()[flat[switch]] = alpha
    return new


def alpha_expansion(terms, init=None, max_cycles=5, free=None):
    """Alpha-expansion graph cuts (PyMaxflow).

    Parameters
    ----------
    terms : EnergyTerms
    init : (H, W) int32, optional
        Starting labels (default: the unary minimum).
    max_cycles : int
        A cycle tries an expansion move for every label; stops after a cycle that
        lowers the energy by less than 1e-6 relative.
    free : (H, W) bool, optional
        Pixels allowed to change (default: all valid ones); the others keep ``init``. When
        more than half the valid pixels are free, the moves work on whole-frame arrays.

    Returns
    -------
    SolveResult
        ``trace`` holds the energy after every accepted move (level 0).
    """
    import maxflow

    t = terms.folded()
    lab = _start(t, init)
    free = t.valid if free is None else (free & t.valid)
    e0 = energy(lab, t)
    trace = [(0, e0)]
    if not free.any():
        return SolveResult(_finish(lab, t), e0, trace=trace)
    if free.sum() > 0.5 * t.valid.sum():
        # Most pixels are free: whole-frame array slices beat gathering edge lists.
        e = e0
        for _ in range(max_cycles):
            e_cycle = e
            for alpha in range(t.n_labels):
                new = _dense_move(t, lab, alpha, maxflow, free)
                e_new = energy(new, t)
                if e_new < e - 1e-9 * max(1.0, abs(e)):
                    lab, e = new, e_new
                    trace.append((0, e))
            if e_cycle - e <= 1e-6 * max(1.0, abs(e_cycle)):
                break
        return SolveResult(_finish(lab, t), e, trace=trace)
    problem = _MoveProblem(t, free)
    flat = lab.ravel().copy()
    local0 = local = problem.energy(flat)
    for _ in range(max_cycles):
        local_cycle = local
        for alpha in range(t.n_labels):
            new = problem.move(flat, alpha, maxflow)
            local_new = problem.energy(new)
            # The cut is optimal within the move; guard only against float round-off.
            if local_new < local - 1e-9 * max(1.0, abs(e0)):
                flat, local = new, local_new
                trace.append((0, e0 + local - local0))
        if local_cycle - local <= 1e-6 * max(1.0, abs(e0)):
            break
    lab = flat.reshape(lab.shape)
    return SolveResult(_finish(lab, t), energy(lab, t), trace=trace)


_SOLVER_FUNCS = {"icm": icm, "expansion": alpha_expansion}


def uncertain_pixels(parent, best, valid, band_px):
    """Pixels a finer level still has to decide: near a parent-label boundary, or where
    the unaries (ties included) prefer another label than the parent's.

    Parameters
    ----------
    parent : (H, W) int32
        Parent labels projected to this level.
    best : (H, W) int32
        Label of least unary (ties included) at this level.
    valid : (H, W) bool
    band_px : int
        Half-width of the band around parent boundaries.

    Returns
    -------
    (H, W) bool
    """
    import cv2
    edge = np.zeros(parent.shape, dtype=np.uint8)
    diff_r = parent[:, 1:] != parent[:, :-1]
    diff_d = parent[1:, :] != parent[:-1, :]
    edge[:, 1:] |= diff_r
    edge[:, :-1] |= diff_r
    edge[1:, :] |= diff_d
    edge[:-1, :] |= diff_d
    if band_px > 0:
        edge = cv2.dilate(edge, np.ones((2 * band_px + 1, 2 * band_px + 1), np.uint8))
    return valid & ((edge > 0) | (best != parent))


def solve(terms, solver="icm", levels=3, beta2=1.0, init=None, band_px=None, **options):
    """Top-down multi-scale minimisation.

    Level n-1 (coarsest) is solved from the unary minimum (or from ``init`` reduced by
    block majority); each finer level starts from its parent's labels and is solved with
    the inter-scale tie ``beta2 [L_s != L_parent(s)]`` added (eq. 6). ``levels=1`` is the
    single-scale solver.

    Parameters
    ----------
    terms : EnergyTerms
        Finest-level terms (ties such as the inter-frame one included).
    solver : {"icm", "expansion"}
    levels : int
        Pyramid levels, >= 1.
    beta2 : float
        Inter-scale weight.
    init : (H, W) int32, optional
        Warm start (e.g. the previous frame's labels).
    band_px : int, optional
        Expansion: below the coarsest level, only :func:`uncertain_pixels` may change:
        those within ``band_px`` of a parent-label boundary or whose unaries disagree with
        the parent (Kohli et al.'s uncertain pixels). None (default) lets every pixel
        change, the plain top-down scheme. ICM ignores it: it only revisits pixels whose
        neighbourhood changed, and settles the others at their first visit.
    **options
        Passed to the solver (``max_sweeps`` for ICM, ``max_cycles`` for expansion).

    Returns
    -------
    SolveResult
        With ``energy`` and ``parts`` of the finest-level energy (without the
        inter-scale ties, which only exist between levels).
    """
    check_choice("solver", solver, SOLVERS)
    if levels < 1:
        raise InputError(f"levels is {levels}; expected at least 1")
    func = _SOLVER_FUNCS[solver]
    pyramid = build_pyramid(terms, levels)
    start = None
    if init is not None:
        inits = [np.asarray(init, dtype=np.int32)]
        for lvl in pyramid[:-1]:
            inits.append(downsample_labels(inits[-1], lvl.valid, lvl.n_labels))
        start = inits[-1]
    trace, level_ms = [], {}
    labels = res = None
    for i in range(len(pyramid) - 1, -1, -1):
        t0 = time.perf_counter()
        t = pyramid[i]
        free = None
        if labels is not None:
            parent = upsample_labels(labels, t.shape)
            t = t.with_ties(t.ties + [LabelTie(parent, beta2, "inter-scale")])
            start = parent
            # ICM needs no band: it only revisits pixels whose neighbourhood changed, and
            # a pixel inside a parent region whose unaries agree with the parent keeps its
            # label at its first visit, which costs what finding the band would.
            if band_px is not None and solver != "icm":
                free = uncertain_pixels(parent, t.argmin(), t.valid, band_px)
        res = func(t, start, free=free, **options)
        labels = res.labels
        trace.extend((i, e) for _, e in res.trace)
        level_ms[i] = (time.perf_counter() - t0) * 1e3
        log.debug("level %d (%dx%d): energy %.1f in %.1f ms", i, t.shape[1], t.shape[0],
                  res.energy, level_ms[i])
    parts = _finest_parts(res, labels, terms, len(pyramid) > 1)
    return SolveResult(labels, parts["total"], parts, trace, level_ms)


def _finest_parts(res, labels, terms, tied):
    """Energy parts of the finest level without the inter-scale tie (which only exists
    between levels); taken from the solver when it reports them, else recomputed."""
    own = [tie.name for tie in terms.ties]
    if not res.parts or "inter-scale" in own:
        return energy_parts(labels, terms)
    parts = dict(res.parts)
    if tied:
        parts["total"] -= parts.pop("inter-scale")
    return parts
