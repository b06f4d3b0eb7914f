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
"""

from __future__ import annotations

import numpy as np

from pcseg import kernels
from pcseg.crf.energy import EnergyTerms


def _pad_even(a, fill=0):
    h, w = a.shape[:2]
    ph, pw = h % 2, w % 2
    if not (ph or pw):
        return a
    pad = [(0, ph), (0, pw)] + [(0, 0)] * (a.ndim - 2)
    return np.pad(a, pad, constant_values=fill)


def coarsen(terms):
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
    if kernels.AVAILABLE:
        cu = np.empty((H2, W2, k), dtype=np.float32)
        cv = np.empty((H2, W2), dtype=bool)
        cwr = np.empty((H2, W2 - 1), dtype=np.float32)
        cwd = np.empty((H2 - 1, W2), dtype=np.float32)
        best = np.empty((H2, W2), dtype=np.int32)
        kernels.coarsen(terms.unary, terms.valid, *terms.tie_arrays(), terms.w_right,
                        terms.w_down, cu, cv, cwr, cwd, best)
        return EnergyTerms(cu, cwr, cwd, cv, best=best)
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


def build_pyramid(terms, levels):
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


def upsample_labels(labels, shape):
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


def downsample_labels(labels, valid, n_labels):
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
    if kernels.AVAILABLE:
        out = np.empty(((labels.shape[0] + 1) // 2, (labels.shape[1] + 1) // 2), np.int32)
        kernels.block_majority(np.ascontiguousarray(labels, np.int32), valid, n_labels, out)
        return out
    lab = _pad_even(np.where(valid, labels, -1), -1)
    H2, W2 = lab.shape[0] // 2, lab.shape[1] // 2
    blocks = lab.reshape(H2, 2, W2, 2).transpose(0, 2, 1, 3).reshape(H2, W2, 4)
    counts = np.stack([(blocks == k).sum(axis=2) for k in range(n_labels)], axis=2)
    out = counts.argmax(axis=2).astype(np.int32)
    out[counts.max(axis=2) == 0] = -1
    return out
