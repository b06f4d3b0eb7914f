"""Temporal consistency of a sequence's labels: the flicker between consecutive frames."""

from __future__ import annotations

import numpy as np


def flicker(labels: np.ndarray, reference: np.ndarray) -> float:
    """Fraction of pixels with a label in both maps whose labels differ.

    Parameters
    ----------
    labels : (H, W) int
    reference : (H, W) int
        -1 where there is nothing to compare with (e.g. the warped previous labels).

    Returns
    -------
    float
        NaN when no pixel can be compared.
    """
    both = (labels >= 0) & (reference >= 0)
    n = np.count_nonzero(both)
    return float(np.count_nonzero(both & (labels != reference)) / n) if n else float("nan")
