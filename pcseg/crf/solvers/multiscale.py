"""The top-down multi-scale scheme: solve the coarsest level of the Haar pyramid, project
the labels to the next finer level, tie each pixel to its parent's label (beta2, the
inter-scale clique C3) and solve that level, down to the finest.

The energy and parts of the result are those of :func:`pcseg.crf.energy.energy` on the
finest level, so different solvers compare.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from pcseg.crf.energy import EnergyTerms, LabelTie, energy_parts
from pcseg.crf.pyramid import build_pyramid, downsample_labels, upsample_labels
from pcseg.crf.solvers.expansion import alpha_expansion
from pcseg.crf.solvers.icm import icm
from pcseg.crf.solvers.result import SolveResult
from pcseg.errors import InputError, check_choice

log = logging.getLogger(__name__)

#: Solver names, for :func:`solve` and the ``--solver`` option.
SOLVERS = ("icm", "expansion")

_SOLVER_FUNCS = {"icm": icm, "expansion": alpha_expansion}


def uncertain_pixels(parent: np.ndarray, best: np.ndarray, valid: np.ndarray,
                     band_px: int) -> np.ndarray:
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


def solve(terms: EnergyTerms, solver: str = "icm", levels: int = 3, beta2: float = 1.0,
          init: np.ndarray | None = None, band_px: int | None = None,
          **options) -> SolveResult:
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
            t = t.with_ties([*t.ties, LabelTie(parent, beta2, "inter-scale")])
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
