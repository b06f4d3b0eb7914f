"""LBP codes: OpenCV's compares on uint8 agree with the numpy definition."""

import cv2
import numpy as np

from pcseg.crf.features.lbp import _lbp_codes_reference, lbp_codes


def test_lbp_codes_of_uint8_agree_with_the_float_definition(nyu_frame):
    rng = np.random.default_rng(12)
    images = [cv2.cvtColor(nyu_frame.color, cv2.COLOR_RGB2GRAY)]
    images += [rng.integers(0, 4, shape).astype(np.uint8)
               for shape in ((1, 1), (1, 9), (9, 1), (2, 2), (5, 7))]
    images += [rng.integers(0, 256, (31, 17)).astype(np.uint8)]
    for g in images:
        codes = lbp_codes(g)
        assert codes.dtype == np.uint8 and codes.shape == g.shape
        assert (codes == _lbp_codes_reference(g)).all()
        # A non-contiguous view gives the same codes.
        assert (lbp_codes(np.asfortranarray(g)) == codes).all()


def test_lbp_codes_of_float_compare_as_float32():
    g = np.array([[0.0, 1 / 3, 2 / 3], [1.0, 1 / 3, 0.0]])
    codes = lbp_codes(g)
    # Centre (0, 1) = 1/3, row 0 replicated above it: top-left 0 no (bit 0), top 1/3
    # yes (1), top-right 2/3 yes (2), right 2/3 yes (3), down-right 0 no (4), down 1/3
    # yes (5), down-left 1 yes (6), left 0 no (7).
    assert codes.dtype == np.uint8
    assert codes[0, 1] == 0b01101110
    assert (codes == _lbp_codes_reference(g.astype(np.float32))).all()


def test_a_bright_centre_has_no_bit_and_a_dark_one_all():
    g = np.full((3, 3), 5, np.uint8)
    g[1, 1] = 9
    assert lbp_codes(g)[1, 1] == 0
    g[1, 1] = 1
    assert lbp_codes(g)[1, 1] == 255
