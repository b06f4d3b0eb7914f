"""Haar pyramid of the energy terms (Kato, Berthod & Zerubia's hierarchical MRF).

Level i+1 groups the 2x2 blocks of level i. The coarse problem is derived from the fine
one rather than re-measured:

- a coarse unary is the sum of its block's fine unaries (the unnormalised Haar
  approximation), ``U'[B, k] = sum_{s in B} U[s, k]``;
- a coarse edge weight is the sum of the fine edges that cross between the two blocks,
  ``w'[B, B'] = sum_{r in B, s in B', (r, s) adjacent} w[r, s]``;
- a block is valid when any of its pixels is.

Edges inside a block cost nothing for a block-constant labeling, so a coarse labeling has
exactly the energy of the block-constant fine labeling it stands for (ties, such as the
inter-frame term, are folded into the coarse unaries). Odd sizes are padded with
invalid pixels.

Coarsening and block majority have a numba kernel beside their numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.crf.energy import EnergyTerms


def _pad_even(a: np.ndarray, fill: float = 0) -> np.ndarray:
    h, w = a.shape[:2]
    ph, pw = h % 2, w % 2
    if not (ph or pw):
        return a
    pad = [(0, ph), (0, pw)] + [(0, 0)] * (a.ndim - 2)
    return np.pad(a, pad, constant_values=fill)


@kernel
def _coarsen_kernel(unary, valid, tie_labels, tie_weight, w_right, w_down, out_unary,
                    out_valid, out_right, out_down, out_best):
    """One Haar pyramid level up (see :func:`coarsen`):
    ``out_unary[B, k] = sum_{s in B, valid} (U[s, k] + sum_t w_t(s) [k != P_t(s)])``,
    ``out_valid[B]`` = any pixel of B valid, the coarse edges the sums of the fine edges
    crossing between adjacent blocks, and ``out_best[B]`` the label of least coarse
    unary (-1 for empty blocks). Outputs have the coarse shapes."""
    h, w, k = unary.shape
    h2, w2 = out_valid.shape
    n_ties = tie_labels.shape[0]
    for br in range(h2):
        r0, r1 = 2 * br, 2 * br + 1
        for bc in range(w2):
            c0, c1 = 2 * bc, 2 * bc + 1
            full = (r1 < h and c1 < w and valid[r0, c0] and valid[r0, c1] and valid[r1, c0]
                    and valid[r1, c1])
            # The common cases, a full block with no tie or tied to one label throughout:
            # each label's sum, tie, spread and the argmin in one pass, one write a label.
            # The same operations in the same order and precision as the general case
            # below (float32 sums and tie subtractions, the float64 spread added last).
            ref = -1
            simple = full and n_ties == 0
            if full and n_ties == 1:
                ref = tie_labels[0, r0, c0]
                simple = (ref >= 0 and tie_labels[0, r0, c1] == ref
                          and tie_labels[0, r1, c0] == ref and tie_labels[0, r1, c1] == ref)
            if simple:
                spread = 0.0
                t00 = t01 = t10 = t11 = np.float32(0.0)
                if ref >= 0:
                    t00, t01 = tie_weight[0, r0, c0], tie_weight[0, r0, c1]
                    t10, t11 = tie_weight[0, r1, c0], tie_weight[0, r1, c1]
                    spread += t00
                    spread += t01
                    spread += t10
                    spread += t11
                b = 0
                least = np.float32(0.0)
                for j in range(k):
                    x = unary[r0, c0, j] + unary[r0, c1, j] + unary[r1, c0, j] + unary[r1, c1, j]
                    if j == ref:
                        x -= t00
                        x -= t01
                        x -= t10
                        x -= t11
                    v = np.float32(x + spread) if spread != 0.0 else x
                    out_unary[br, bc, j] = v
                    if j == 0 or v < least:
                        least = v
                        b = j
                out_valid[br, bc] = True
                out_best[br, bc] = b
            else:
                if full:
                    for j in range(k):
                        out_unary[br, bc, j] = (unary[r0, c0, j] + unary[r0, c1, j]
                                                + unary[r1, c0, j] + unary[r1, c1, j])
                    any_valid = True
                else:
                    for j in range(k):
                        out_unary[br, bc, j] = 0.0
                    any_valid = False
                    for r in range(r0, r0 + 2 if r0 + 2 < h else h):
                        for c in range(c0, c0 + 2 if c0 + 2 < w else w):
                            if valid[r, c]:
                                any_valid = True
                                for j in range(k):
                                    out_unary[br, bc, j] += unary[r, c, j]
                out_valid[br, bc] = any_valid
                # A tie adds its weight to every label but the reference: the block's total
                # tie weight once per label, and one subtraction per pixel.
                spread = 0.0
                for r in range(r0, r0 + 2 if r0 + 2 < h else h):
                    for c in range(c0, c0 + 2 if c0 + 2 < w else w):
                        if valid[r, c]:
                            for t in range(n_ties):
                                p = tie_labels[t, r, c]
                                if p >= 0:
                                    spread += tie_weight[t, r, c]
                                    out_unary[br, bc, p] -= tie_weight[t, r, c]
                if spread != 0.0:
                    for j in range(k):
                        out_unary[br, bc, j] += spread
                b = -1
                if any_valid:
                    b = 0
                    for j in range(1, k):
                        if out_unary[br, bc, j] < out_unary[br, bc, b]:
                            b = j
                out_best[br, bc] = b
            if bc < w2 - 1:
                acc = w_right[r0, c1]
                if r1 < h:
                    acc += w_right[r1, c1]
                out_right[br, bc] = acc
            if br < h2 - 1:
                acc = w_down[r1, c0]
                if c1 < w:
                    acc += w_down[r1, c1]
                out_down[br, bc] = acc


def _coarsen_numba(terms: EnergyTerms) -> EnergyTerms:
    h, w = terms.shape
    H2, W2 = (h + 1) // 2, (w + 1) // 2
    k = terms.n_labels
    cu = np.empty((H2, W2, k), dtype=np.float32)
    cv = np.empty((H2, W2), dtype=bool)
    cwr = np.empty((H2, W2 - 1), dtype=np.float32)
    cwd = np.empty((H2 - 1, W2), dtype=np.float32)
    best = np.empty((H2, W2), dtype=np.int32)
    _coarsen_kernel(terms.unary, terms.valid, *terms.tie_arrays(), terms.w_right,
                    terms.w_down, cu, cv, cwr, cwd, best)
    return EnergyTerms(cu, cwr, cwd, cv, best=best)


@dispatch(_coarsen_numba)
def coarsen(terms: EnergyTerms) -> EnergyTerms:
    """One level up: 2x2 blocks of ``terms``, ties folded into the coarse unaries.

    Parameters
    ----------
    terms : EnergyTerms
        (H, W, K) unaries.

    Returns
    -------
    EnergyTerms
        (ceil(H/2), ceil(W/2), K) unaries.
    """
    h, w = terms.shape
    H2, W2 = (h + 1) // 2, (w + 1) // 2
    k = terms.n_labels
    valid = _pad_even(terms.valid, False)
    t = terms.folded()
    unary = _pad_even(np.where(t.valid[..., None], t.unary, 0.0).astype(np.float32))
    cu = unary.reshape(H2, 2, W2, 2, k).sum(axis=(1, 3), dtype=np.float32)
    cv = valid.reshape(H2, 2, W2, 2).any(axis=(1, 3))
    # Full-size (H, W) edge arrays padded to even size; the crossing edges between
    # blocks are those leaving the right column (odd c) or the bottom row (odd r).
    wr = np.zeros(valid.shape, dtype=np.float32)
    wr[:h, :w - 1] = terms.w_right
    wd = np.zeros(valid.shape, dtype=np.float32)
    wd[:h - 1, :w] = terms.w_down
    cwr = wr[:, 1::2].reshape(H2, 2, W2).sum(axis=1)[:, :-1]
    cwd = wd[1::2, :].reshape(H2, W2, 2).sum(axis=2)[:-1, :]
    return EnergyTerms(cu, np.ascontiguousarray(cwr), np.ascontiguousarray(cwd), cv)


def build_pyramid(terms: EnergyTerms, levels: int) -> list[EnergyTerms]:
    """Terms at levels 0 (finest, ``terms`` itself) .. levels-1 (coarsest, no ties).

    Parameters
    ----------
    terms : EnergyTerms
    levels : int
        At least 1; a level is only added while both sides stay >= 2 pixels.

    Returns
    -------
    list of EnergyTerms
    """
    pyramid = [terms]
    while len(pyramid) < levels and min(pyramid[-1].shape) >= 4:
        pyramid.append(coarsen(pyramid[-1]))
    return pyramid


def upsample_labels(labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Project labels one level down: each coarse label covers its 2x2 block.

    Parameters
    ----------
    labels : (h, w) int32
    shape : (H, W)
        Fine shape, with ceil(H/2) == h and ceil(W/2) == w.

    Returns
    -------
    (H, W) int32
    """
    up = np.repeat(np.repeat(labels, 2, axis=0), 2, axis=1)
    return np.ascontiguousarray(up[:shape[0], :shape[1]])


@kernel(opt=3)  # faster at level 3 for little more compile (issue 14)
def _block_majority_kernel(labels, valid, n_labels, out, votes):
    """Majority valid label of each 2x2 block (lowest label on ties), -1 for empty blocks;
    ``votes`` (4,) int32 scratch."""
    h, w = labels.shape
    h2, w2 = out.shape
    for br in range(h2):
        r0, r1 = 2 * br, 2 * br + 1
        for bc in range(w2):
            c0, c1 = 2 * bc, 2 * bc + 1
            a = labels[r0, c0]
            # The common case, a full block of one label (warm starts are smooth).
            if (r1 < h and c1 < w and 0 <= a < n_labels and labels[r0, c1] == a
                    and labels[r1, c0] == a and labels[r1, c1] == a and valid[r0, c0]
                    and valid[r0, c1] and valid[r1, c0] and valid[r1, c1]):
                out[br, bc] = a
                continue
            # The block's labels, -1 where invalid, out of range or outside the image (a
            # block cut by the image border has fewer pixels).
            n = 0
            for r in range(r0, r1 + 1):
                for c in range(c0, c1 + 1):
                    x = -1
                    if r < h and c < w and valid[r, c] and 0 <= labels[r, c] < n_labels:
                        x = labels[r, c]
                    votes[n] = x
                    n += 1
            best, best_count = -1, 0
            for i in range(4):
                x = votes[i]
                if x < 0:
                    continue
                count = 0
                for j in range(4):
                    count += votes[j] == x
                if count > best_count or (count == best_count and x < best):
                    best, best_count = x, count
            out[br, bc] = best


def _downsample_labels_numba(labels: np.ndarray, valid: np.ndarray,
                             n_labels: int) -> np.ndarray:
    out = np.empty(((labels.shape[0] + 1) // 2, (labels.shape[1] + 1) // 2), np.int32)
    _block_majority_kernel(np.ascontiguousarray(labels, np.int32), valid, n_labels, out,
                           np.empty(4, np.int32))
    return out


@dispatch(_downsample_labels_numba)
def downsample_labels(labels: np.ndarray, valid: np.ndarray, n_labels: int) -> np.ndarray:
    """Majority label of each 2x2 block (ignoring invalid pixels), -1 for empty blocks.

    Parameters
    ----------
    labels : (H, W) int
    valid : (H, W) bool
    n_labels : int

    Returns
    -------
    (ceil(H/2), ceil(W/2)) int32
    """
    lab = _pad_even(np.where(valid, labels, -1), -1)
    H2, W2 = lab.shape[0] // 2, lab.shape[1] // 2
    blocks = lab.reshape(H2, 2, W2, 2).transpose(0, 2, 1, 3).reshape(H2, W2, 4)
    counts = np.stack([(blocks == k).sum(axis=2) for k in range(n_labels)], axis=2)
    out = counts.argmax(axis=2).astype(np.int32)
    out[counts.max(axis=2) == 0] = -1
    return out
