"""Local binary patterns: texture codes of the grey image and their distance between
adjacent pixels (D_LBP of the region potential, eq. 8).

The codes have a numba kernel beside their numpy reference; :mod:`pcseg.compiled`
chooses between them.
"""

from __future__ import annotations

import numpy as np

from pcseg.compiled import dispatch, kernel

#: Popcount of every byte, for Hamming distances between LBP codes.
POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


@kernel
def _lbp_kernel(gray, out):
    """8-neighbour LBP codes of ``gray`` (H, W), bit i set where the i-th neighbour
    (clockwise from the top-left) is >= the centre, borders against their replicated
    edge; ``out`` (H, W) uint8."""
    h, w = gray.shape
    one, two, three, four = np.uint8(1), np.uint8(2), np.uint8(3), np.uint8(4)
    five, six, seven = np.uint8(5), np.uint8(6), np.uint8(7)
    for r in range(h):
        # Conditional expressions, not min/max: each builtin is compiled on its own.
        up, mid, down = gray[r - 1 if r > 0 else 0], gray[r], gray[r + 1 if r < h - 1 else r]
        o = out[r]
        for c in (0, w - 1):
            cm, cp = (c - 1 if c > 0 else 0), (c + 1 if c < w - 1 else c)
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


def _lbp_codes_numba(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    # uint8 compares as it is; anything else as float32, like the numpy path.
    gray = np.ascontiguousarray(gray, dtype=np.uint8 if gray.dtype == np.uint8
                                else np.float32)
    codes = np.empty(gray.shape, dtype=np.uint8)
    _lbp_kernel(gray, codes)
    return codes


@dispatch(_lbp_codes_numba)
def lbp_codes(gray: np.ndarray) -> np.ndarray:
    """8-neighbour local binary pattern codes.

    Bit ``i`` is set where the ``i``-th neighbour (clockwise from the top-left) is at least
    as bright as the centre. Border pixels compare against their replicated edge.

    Parameters
    ----------
    gray : (H, W) uint8 or float

    Returns
    -------
    codes : (H, W) uint8
    """
    g = np.pad(np.asarray(gray, dtype=np.float32), 1, mode="edge")
    h, w = gray.shape
    centre = g[1:-1, 1:-1]
    codes = np.zeros((h, w), dtype=np.uint8)
    offsets = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
    for bit, (dy, dx) in enumerate(offsets):
        codes |= (g[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] >= centre).astype(np.uint8) << bit
    return codes


def lbp_distance(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised Hamming distance of adjacent pixels' LBP codes, D_LBP in [0, 1].

    Parameters
    ----------
    codes : (H, W) uint8

    Returns
    -------
    d_right : (H, W-1) float32
        Between (r, c) and (r, c+1).
    d_down : (H-1, W) float32
        Between (r, c) and (r+1, c).
    """
    d_right = POPCOUNT[codes[:, :-1] ^ codes[:, 1:]].astype(np.float32) / 8.0
    d_down = POPCOUNT[codes[:-1, :] ^ codes[1:, :]].astype(np.float32) / 8.0
    return d_right, d_down
