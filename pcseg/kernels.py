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
    per-pixel decreases. Stops after a sweep that gains ``min_gain`` or less; returns the
    sweeps run.
    """
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    cost = np.empty(k, dtype=np.float64)
    for sweep in range(max_sweeps):
        gain = 0.0
        for colour in range(2):
            for r in range(h):
                for c in range((r + colour) % 2, w, 2):
                    if not valid[r, c]:
                        continue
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
        deltas[sweep] = gain
        if gain <= min_gain:
            return sweep + 1
    return max_sweeps


def _gaussian_unaries(x, valid, mean, inv2var, const, out):
    """``out[s, k] += sum_c (x_sc - mean_kc)^2 * inv2var_kc + const_k`` on valid pixels."""
    h, w, c = x.shape
    k = mean.shape[0]
    for r in range(h):
        for q in range(w):
            if not valid[r, q]:
                for j in range(k):
                    out[r, q, j] = 0.0
                continue
            for j in range(k):
                acc = const[j]
                for d in range(c):
                    diff = x[r, q, d] - mean[j, d]
                    acc += diff * diff * inv2var[j, d]
                out[r, q, j] += acc


icm_sweeps = _njit(_icm_sweeps)
gaussian_unaries = _njit(_gaussian_unaries)
