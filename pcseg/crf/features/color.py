"""Lab colour: the colour feature of the Gaussian class models (eq. 9)."""

from __future__ import annotations

import cv2
import numpy as np


def lab_color(color: np.ndarray) -> np.ndarray:
    """RGB uint8 -> CIE Lab float32.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB

    Returns
    -------
    lab : (H, W, 3) float32
        L in [0, 100], a and b roughly in [-127, 127].
    """
    # One pass into float32 (astype then / makes two (H, W, 3) temporaries; this is the
    # same float32 division), converted in place (Lab is per pixel): one (H, W, 3)
    # buffer instead of three.
    scaled = np.divide(color, np.float32(255.0), dtype=np.float32)
    return cv2.cvtColor(scaled, cv2.COLOR_RGB2Lab, dst=scaled)
