"""Alpha-expansion: Boykov-Veksler-Zabih expansion moves, each solved exactly by a graph
cut (PyMaxflow)."""

from __future__ import annotations

from types import ModuleType

import numpy as np

from pcseg.crf.energy import EnergyTerms, energy
from pcseg.crf.solvers.result import SolveResult, final_labels, initial_labels


class _MoveProblem:
    """The part of the energy that expansion moves on ``free`` pixels can change.

    Only the free pixels' unaries and the edges with at least one free end are kept, so a
    move costs time in proportion to the free pixels, not to the frame.
    """

    def __init__(self, t: EnergyTerms, free: np.ndarray) -> None:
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

    def energy(self, flat: np.ndarray) -> float:
        """Energy of the kept terms for flat labels (the rest does not change)."""
        u = np.take_along_axis(self.unary, flat[self.free][:, None], axis=1).sum()
        return float(u + (self.w * (flat[self.p] != flat[self.q])).sum())

    def move(self, flat: np.ndarray, alpha: int, maxflow: ModuleType) -> np.ndarray:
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


def _dense_move(t: EnergyTerms, lab: np.ndarray, alpha: int, maxflow: ModuleType,
                free: np.ndarray) -> np.ndarray:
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


def alpha_expansion(terms: EnergyTerms, init: np.ndarray | None = None, max_cycles: int = 5,
                    free: np.ndarray | None = None) -> SolveResult:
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
    lab = initial_labels(t, init)
    free = t.valid if free is None else (free & t.valid)
    e0 = energy(lab, t)
    trace = [(0, e0)]
    if not free.any():
        return SolveResult(final_labels(lab, t), e0, trace=trace)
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
        return SolveResult(final_labels(lab, t), e, trace=trace)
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
    return SolveResult(final_labels(lab, t), energy(lab, t), trace=trace)
