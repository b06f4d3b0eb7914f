"""Per-pixel features and edge regions; the compiled paths agree with the numpy
references (on a real frame)."""

import cv2
import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.crf.features import (
    compute_features,
    edge_regions,
    lab_color,
    lbp_codes,
    masked_otsu_threshold,
    median_u8,
    normal_edge_strength,
    otsu_threshold,
)
from tests.helpers import random_terms


def _features_both_ways(color, cloud, edge_mode="both"):
    fast = compute_features(color, cloud, edge_mode)
    with use_backend("numpy"):
        ref = compute_features(color, cloud, edge_mode)
    return fast, ref


@pytest.mark.parametrize("edge_mode", ["both", "normal", "color", "none"])
def test_features_fast_and_reference_agree_on_real_frame(numba_backend, nyu_frame, edge_mode):
    cloud = organized_cloud(nyu_frame.depth_m, nyu_frame.intrinsics)
    fast, ref = _features_both_ways(nyu_frame.color, cloud, edge_mode)
    np.testing.assert_allclose(fast.lab, ref.lab, atol=1e-3)
    assert (fast.lbp == ref.lbp).all()
    np.testing.assert_allclose(fast.normal_strength, ref.normal_strength, atol=1e-5)
    assert (fast.edges == ref.edges).all()
    assert (fast.regions == ref.regions).all()


def test_features_fast_and_reference_agree_without_smoothing(numba_backend, nyu_small):
    # Unsmoothed normals: a rough strength map, many edges and small regions.
    f = nyu_small
    cloud = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=0)
    fast, ref = _features_both_ways(f.color, cloud)
    assert (fast.edges == ref.edges).all()
    assert (fast.regions == ref.regions).all()
    assert fast.n_regions > 10


def test_lab_in_place_equals_a_separate_buffer():
    rng = np.random.default_rng(11)
    color = rng.integers(0, 256, (37, 53, 3)).astype(np.uint8)
    expected = cv2.cvtColor(color.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    assert (lab_color(color) == expected).all()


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


def test_edge_strength_fast_and_reference_agree(numba_backend):
    # The data of the energy agreement test in test_energy.py, which this was part of.
    valid = random_terms(15, 12, 4, seed=5).valid
    rng = np.random.default_rng(6)
    for low in (-1, 0, 0):
        rng.integers(low, 4, valid.shape)
    n = rng.normal(size=(15, 12, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    fast_s = normal_edge_strength(n, valid)
    with use_backend("numpy"):
        ref_s = normal_edge_strength(n, valid)
    np.testing.assert_allclose(fast_s, ref_s, atol=1e-5)


def test_edge_strength_fast_and_reference_agree_on_real_frame(numba_backend, nyu_frame):
    cloud = organized_cloud(nyu_frame.depth_m, nyu_frame.intrinsics)
    rng = np.random.default_rng(13)
    cases = [(cloud.normals, cloud.valid)]
    for shape in ((1, 1), (1, 6), (6, 1), (2, 3)):
        n = rng.normal(size=shape + (3,)).astype(np.float32)
        cases.append((n / np.linalg.norm(n, axis=2, keepdims=True), rng.random(shape) > 0.3))
    fast = [normal_edge_strength(n, v) for n, v in cases]
    with use_backend("numpy"):
        for (n, v), s in zip(cases, fast):
            np.testing.assert_allclose(s, normal_edge_strength(n, v), atol=1e-5)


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


def test_edge_regions_fast_and_reference_agree(numba_backend):
    rng = np.random.default_rng(16)
    cases = []
    for shape in ((1, 1), (1, 12), (12, 1), (30, 40)):
        for edge_rate in (0.0, 0.3, 0.7, 1.0):
            cases.append((rng.random(shape) < edge_rate, rng.random(shape) > 0.2))
    fast = [edge_regions(e, v) for e, v in cases]
    with use_backend("numpy"):
        for (e, v), regions in zip(cases, fast):
            assert regions.dtype == np.int32 and (regions == edge_regions(e, v)).all()
