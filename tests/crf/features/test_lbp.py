"""LBP codes: the compiled path agrees with the numpy reference."""

import cv2
import numpy as np

from pcseg.compiled import use_backend
from pcseg.crf.features.lbp import lbp_codes


def test_lbp_fast_and_reference_agree(numba_backend, nyu_frame):
    rng = np.random.default_rng(12)
    images = [cv2.cvtColor(nyu_frame.color, cv2.COLOR_RGB2GRAY)]
    images += [rng.integers(0, 4, shape).astype(np.uint8)
               for shape in ((1, 1), (1, 9), (9, 1), (2, 2), (5, 7))]
    images += [rng.integers(0, 4, (6, 8)).astype(np.float64) / 3]
    fast = [lbp_codes(g) for g in images]
    with use_backend("numpy"):
        for g, codes in zip(images, fast):
            assert codes.dtype == np.uint8 and (codes == lbp_codes(g)).all()
