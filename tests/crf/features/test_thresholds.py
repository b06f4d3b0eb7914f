"""Otsu thresholds and the histogram median."""

import numpy as np

from pcseg.crf.features.thresholds import masked_otsu_threshold, median_u8, otsu_threshold


def test_masked_otsu_equals_otsu_of_the_masked_values(backend):
    rng = np.random.default_rng(14)
    for trial in range(60):
        h, w = rng.integers(1, 40, 2)
        values = (rng.random((h, w)) ** rng.integers(1, 5)).astype(np.float32)
        if trial % 3 == 1:
            values = (values - 0.5) * 100  # negative values too
        if trial % 5 == 2:
            values = np.round(values * 7) / 7  # many ties
        if trial % 11 == 3:
            values[:] = 0.25  # constant
        mask = rng.random((h, w)) > rng.random()
        assert masked_otsu_threshold(values, mask) == otsu_threshold(values[mask])


def test_median_u8_equals_numpy_median():
    rng = np.random.default_rng(15)
    for shape in ((1, 1), (1, 2), (3, 5), (4, 6), (7, 7), (480, 640)):
        for hi in (2, 256):
            image = rng.integers(0, hi, shape).astype(np.uint8)
            assert median_u8(image) == np.median(image)


def test_masked_otsu_on_edge_cases(backend):
    # No pixel masked, one pixel, signed zeros as the least value, and float64 values
    # (which the compiled path hands to the reference).
    values = np.array([[0.0, -0.0, 0.5], [1.0, 0.25, 3.0]], dtype=np.float32)
    assert masked_otsu_threshold(values, np.zeros(values.shape, bool)) == 0.0
    one = np.zeros(values.shape, bool)
    one[1, 2] = True
    assert masked_otsu_threshold(values, one) == 3.0
    for mask in (values >= 0, values < 2, np.ones(values.shape, bool)):
        assert masked_otsu_threshold(values, mask) == otsu_threshold(values[mask])
        wide = values.astype(np.float64)
        assert masked_otsu_threshold(wide, mask) == otsu_threshold(wide[mask])
