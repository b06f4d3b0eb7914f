"""Local binary patterns: texture codes of the grey image and their distance between
adjacent pixels (D_LBP of the region potential, eq. 8).

The codes of a uint8 image come from OpenCV compares, not from a numba kernel: 0.16 ms
on a 640x480 frame against the kernel's 0.04, but nothing to compile on a first run (the
kernel took 0.33 s), and as fast without numba (issue 14).
"""

from __future__ import annotations

import cv2
import numpy as np

#: Popcount of every byte, for Hamming distances between LBP codes.
POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


#: The 8 neighbours (dy, dx) in bit order: clockwise from the top-left.
_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))


def lbp_codes(gray: np.ndarray) -> np.ndarray:
    """8-neighbour local binary pattern codes.

    Bit ``i`` is set where the ``i``-th neighbour (clockwise from the top-left) is at least
    as bright as the centre. Border pixels compare against their replicated edge.

    Parameters
    ----------
    gray : (H, W) uint8 or float
        Other types than uint8 are compared as float32.

    Returns
    -------
    codes : (H, W) uint8
    """
    gray = np.asarray(gray)
    if gray.dtype != np.uint8 or gray.ndim != 2 or 0 in gray.shape:
        return _lbp_codes_reference(gray)
    h, w = gray.shape
    padded = cv2.copyMakeBorder(gray, 1, 1, 1, 1, cv2.BORDER_REPLICATE)
    centre = padded[1:-1, 1:-1]
    codes = np.zeros((h, w), dtype=np.uint8)
    bit_mask = np.empty((h, w), dtype=np.uint8)
    for bit, (dy, dx) in enumerate(_OFFSETS):
        # 255 where the neighbour >= the centre, then that bit alone, OR-ed into the codes.
        cv2.compare(padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w], centre, cv2.CMP_GE,
                    dst=bit_mask)
        cv2.bitwise_and(bit_mask, 1 << bit, dst=bit_mask)
        cv2.bitwise_or(codes, bit_mask, dst=codes)
    return codes


def _lbp_codes_reference(gray: np.ndarray) -> np.ndarray:
    """:func:`lbp_codes` in numpy, on float32 values (the definition)."""
    g = np.pad(np.asarray(gray, dtype=np.float32), 1, mode="edge")
    h, w = gray.shape
    centre = g[1:-1, 1:-1]
    codes = np.zeros((h, w), dtype=np.uint8)
    for bit, (dy, dx) in enumerate(_OFFSETS):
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
