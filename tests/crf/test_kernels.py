"""The compiled kernels and their numpy references agree (on a real frame)."""

import numpy as np
import pytest

from pcseg import kernels
from pcseg.crf import models
from pcseg.crf.solvers import icm

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed")


def test_icm_fast_and_reference_agree_on_real_frame():
    from tests.helpers import nyu_frame as _nyu_frame
    from pcseg.crf.features import compute_features
    from pcseg.cloud.organized import organized_cloud
    from pcseg.pipeline.frame import LabelConfig, build_terms
    from pcseg.crf.energy import LabelTie
    f = _nyu_frame()
    cloud = organized_cloud(f.depth_m, f.intrinsics)
    feats = compute_features(f.color, cloud)
    model, init = models.kmeans_init(feats.lab, feats.normals, feats.valid, 5, seed=0)
    terms = build_terms(feats, model, LabelConfig())
    rng = np.random.default_rng(0)
    prev = np.where(rng.random(init.shape) < 0.5, init, -1).astype(np.int32)
    terms = terms.with_ties([LabelTie(prev, 3.0, "inter-frame")])
    fast = icm(terms, init, fast=True)
    ref = icm(terms, init, fast=False)
    assert fast.energy == pytest.approx(ref.energy, rel=1e-6)
    assert (fast.labels != ref.labels).mean() < 1e-3
    assert [e for _, e in fast.trace] == pytest.approx([e for _, e in ref.trace], rel=1e-6)


def test_unaries_fast_and_reference_agree():
    rng = np.random.default_rng(1)
    lab = rng.normal(50, 20, (30, 40, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (30, 40, 3)).astype(np.float32)
    valid = rng.random((30, 40)) > 0.2
    labels = np.where(valid, rng.integers(0, 4, (30, 40)), -1)
    model = models.fit(lab, normals, labels, 4)
    fast = models.unaries(model, lab, normals, valid)
    ref = models.gaussian_cost(lab, model.color_mean, model.color_std) + \
        models.gaussian_cost(normals, model.normal_mean, model.normal_std)
    ref[~valid] = 0
    np.testing.assert_allclose(fast, ref, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("shape", [(15, 12), (14, 11), (16, 16)])
def test_coarsen_and_argmin_fast_and_reference_agree(monkeypatch, shape):
    from tests.helpers import random_terms
    from pcseg.crf.energy import LabelTie
    from pcseg.crf.pyramid import coarsen
    t = random_terms(*shape, 4, seed=3)
    prev = np.random.default_rng(4).integers(-1, 4, t.shape).astype(np.int32)
    t = t.with_ties([LabelTie(prev, 2.5, "inter-frame")])
    fast_c, fast_a = coarsen(t), t.argmin()
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref_c, ref_a = coarsen(t), t.argmin()
    np.testing.assert_allclose(fast_c.unary, ref_c.unary, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(fast_c.w_right, ref_c.w_right, rtol=1e-6)
    np.testing.assert_allclose(fast_c.w_down, ref_c.w_down, rtol=1e-6)
    assert (fast_c.valid == ref_c.valid).all()
    assert (fast_a == ref_a).all()


def test_energy_and_edge_strength_fast_and_reference_agree(monkeypatch):
    from tests.helpers import random_terms
    from pcseg.crf.energy import LabelTie, energy_parts
    from pcseg.crf.features import normal_edge_strength
    t = random_terms(15, 12, 4, seed=5)
    rng = np.random.default_rng(6)
    t = t.with_ties([LabelTie(rng.integers(-1, 4, t.shape).astype(np.int32), 2.0, "inter-frame"),
                     LabelTie(rng.integers(0, 4, t.shape).astype(np.int32), 1.0, "inter-scale")])
    lab = rng.integers(0, 4, t.shape).astype(np.int32)
    n = rng.normal(size=(15, 12, 3)).astype(np.float32)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    fast_e, fast_s = energy_parts(lab, t), normal_edge_strength(n, t.valid)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref_e, ref_s = energy_parts(lab, t), normal_edge_strength(n, t.valid)
    assert fast_e == pytest.approx(ref_e, rel=1e-6)
    np.testing.assert_allclose(fast_s, ref_s, atol=1e-5)


@pytest.mark.parametrize("shape", [(13, 10), (12, 11), (13, 11)])
def test_block_majority_fast_and_reference_agree(monkeypatch, shape):
    from pcseg.crf.pyramid import downsample_labels
    rng = np.random.default_rng(7)
    lab = rng.integers(-1, 3, shape).astype(np.int32)
    valid = rng.random(shape) > 0.3
    fast = downsample_labels(lab, valid, 3)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    assert (fast == downsample_labels(lab, valid, 3)).all()


def test_region_potts_fast_and_reference_agree(monkeypatch, nyu_small):
    from pcseg.crf.features import compute_features
    from pcseg.cloud.organized import organized_cloud
    from pcseg.pipeline.frame import LabelConfig, pairwise_weights
    f = nyu_small
    feats = compute_features(f.color, organized_cloud(f.depth_m, f.intrinsics))
    for cfg in (LabelConfig(), LabelConfig(pairwise="potts"), LabelConfig(use_lbp=False)):
        fast = pairwise_weights(feats, cfg)
        monkeypatch.setattr(kernels, "AVAILABLE", False)
        ref = pairwise_weights(feats, cfg)
        monkeypatch.setattr(kernels, "AVAILABLE", True)
        for a, b in zip(fast, ref):
            np.testing.assert_allclose(a, b, atol=1e-6)


def test_warp_fast_and_reference_agree(monkeypatch):
    from pcseg.io.datasets import open_sequence
    from pcseg.cloud.organized import organized_cloud
    from pcseg.temporal.cliques import estimate_motion, warp_labels
    from tests.helpers import SAMPLES
    frames = list(open_sequence(SAMPLES / "sevenscenes_3"))
    cloud = organized_cloud(frames[0].depth_m, frames[0].intrinsics)
    labels = np.where(cloud.valid, (np.arange(640)[None, :] // 64) % 5, -1).astype(np.int32)
    labels = np.broadcast_to(labels, cloud.valid.shape).copy()
    T = estimate_motion(frames[0], frames[2]).transform
    fast = warp_labels(labels, cloud.points, T, frames[2].intrinsics, frames[2].depth_m)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = warp_labels(labels, cloud.points, T, frames[2].intrinsics, frames[2].depth_m)
    # Float rounding at pixel centres may move a few points to the neighbouring pixel.
    assert (fast == ref).mean() > 0.995
    assert (fast >= 0).mean() == pytest.approx((ref >= 0).mean(), abs=0.005)


def test_fit_fast_and_reference_agree(monkeypatch):
    rng = np.random.default_rng(8)
    lab = rng.normal(50, 20, (30, 40, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (30, 40, 3)).astype(np.float32)
    labels = rng.integers(-1, 4, (30, 40)).astype(np.int32)
    fast = models.fit(lab, normals, labels, 5)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = models.fit(lab, normals, labels, 5)
    for name in ("color_mean", "color_std", "normal_mean", "normal_std"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-5)


def _features_both_ways(monkeypatch, color, cloud, edge_mode="both"):
    from pcseg.crf.features import compute_features
    fast = compute_features(color, cloud, edge_mode)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = compute_features(color, cloud, edge_mode)
    monkeypatch.setattr(kernels, "AVAILABLE", True)
    return fast, ref


@pytest.mark.parametrize("smooth", [9, 4, 2, 0])
def test_organized_cloud_fast_and_reference_agree(monkeypatch, nyu_frame, smooth):
    from pcseg.cloud.organized import organized_cloud
    f = nyu_frame
    fast = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=smooth)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=smooth)
    assert (fast.valid == ref.valid).all()
    assert (fast.points == ref.points).all()
    np.testing.assert_allclose(fast.normals, ref.normals, atol=1e-5)
    assert fast.points.dtype == fast.normals.dtype == np.float32


def test_smoothed_cloud_kernel_matches_box_filter_on_odd_shapes(monkeypatch):
    # Windows wider than the image, even windows (OpenCV's anchor), odd widths, holes.
    from pcseg.cloud.organized import orient_and_mask, smooth_normals
    rng = np.random.default_rng(9)
    for h, w, window in ((7, 5, 9), (1, 13, 3), (12, 1, 4), (31, 27, 9), (20, 33, 2)):
        points = rng.normal(0, 1, (h, w, 3)).astype(np.float32)
        points[..., 2] = np.abs(points[..., 2]) + 0.5
        normals = rng.normal(0, 1, (h, w, 3)).astype(np.float32)
        normals[rng.random((h, w)) < 0.1] = np.nan
        depth = np.where(rng.random((h, w)) < 0.2, 0.0, points[..., 2]).astype(np.float32)
        monkeypatch.setattr(kernels, "AVAILABLE", False)
        first = orient_and_mask(points, normals, depth > 0)
        ref = orient_and_mask(first.points, smooth_normals(first.normals, window), first.valid)
        monkeypatch.setattr(kernels, "AVAILABLE", True)
        p, n, valid = points.copy(), normals.copy(), np.empty((h, w), bool)
        kernels.smoothed_cloud(p, n, depth, window, valid)
        assert (valid == ref.valid).all()
        assert (p == ref.points).all()
        np.testing.assert_allclose(n, ref.normals, atol=1e-5)


def test_orient_and_mask_fast_and_reference_agree(monkeypatch):
    from pcseg.cloud.organized import orient_and_mask
    rng = np.random.default_rng(10)
    points = rng.normal(0, 1, (17, 23, 3)).astype(np.float32)
    points[0, 0] = np.inf
    normals = rng.normal(0, 1, (17, 23, 3)).astype(np.float32)
    normals[1, 1] = 0.0
    normals[2, 2, 1] = np.nan
    depth_valid = rng.random((17, 23)) > 0.2
    fast = orient_and_mask(points, normals, depth_valid)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = orient_and_mask(points, normals, depth_valid)
    assert (fast.valid == ref.valid).all() and (fast.points == ref.points).all()
    np.testing.assert_allclose(fast.normals, ref.normals, atol=1e-6)


@pytest.mark.parametrize("edge_mode", ["both", "normal", "color", "none"])
def test_features_fast_and_reference_agree_on_real_frame(monkeypatch, nyu_frame, edge_mode):
    from pcseg.cloud.organized import organized_cloud
    cloud = organized_cloud(nyu_frame.depth_m, nyu_frame.intrinsics)
    fast, ref = _features_both_ways(monkeypatch, nyu_frame.color, cloud, edge_mode)
    np.testing.assert_allclose(fast.lab, ref.lab, atol=1e-3)
    assert (fast.lbp == ref.lbp).all()
    np.testing.assert_allclose(fast.normal_strength, ref.normal_strength, atol=1e-5)
    assert (fast.edges == ref.edges).all()
    assert (fast.regions == ref.regions).all()


def test_features_fast_and_reference_agree_without_smoothing(monkeypatch, nyu_small):
    # Unsmoothed normals: a rough strength map, many edges and small regions.
    from pcseg.cloud.organized import organized_cloud
    f = nyu_small
    cloud = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=0)
    fast, ref = _features_both_ways(monkeypatch, f.color, cloud)
    assert (fast.edges == ref.edges).all()
    assert (fast.regions == ref.regions).all()
    assert fast.n_regions > 10


def test_lab_in_place_equals_a_separate_buffer():
    import cv2
    from pcseg.crf.features import lab_color
    rng = np.random.default_rng(11)
    color = rng.integers(0, 256, (37, 53, 3)).astype(np.uint8)
    expected = cv2.cvtColor(color.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    assert (lab_color(color) == expected).all()


def test_lbp_fast_and_reference_agree(monkeypatch, nyu_frame):
    import cv2
    from pcseg.crf.features import lbp_codes
    rng = np.random.default_rng(12)
    images = [cv2.cvtColor(nyu_frame.color, cv2.COLOR_RGB2GRAY)]
    images += [rng.integers(0, 4, shape).astype(np.uint8)
               for shape in ((1, 1), (1, 9), (9, 1), (2, 2), (5, 7))]
    images += [rng.integers(0, 4, (6, 8)).astype(np.float64) / 3]
    fast = [lbp_codes(g) for g in images]
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    for g, codes in zip(images, fast):
        assert codes.dtype == np.uint8 and (codes == lbp_codes(g)).all()


def test_edge_strength_fast_and_reference_agree_on_real_frame(monkeypatch, nyu_frame):
    from pcseg.crf.features import normal_edge_strength
    from pcseg.cloud.organized import organized_cloud
    cloud = organized_cloud(nyu_frame.depth_m, nyu_frame.intrinsics)
    rng = np.random.default_rng(13)
    cases = [(cloud.normals, cloud.valid)]
    for shape in ((1, 1), (1, 6), (6, 1), (2, 3)):
        n = rng.normal(size=shape + (3,)).astype(np.float32)
        cases.append((n / np.linalg.norm(n, axis=2, keepdims=True), rng.random(shape) > 0.3))
    fast = [normal_edge_strength(n, v) for n, v in cases]
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    for (n, v), s in zip(cases, fast):
        np.testing.assert_allclose(s, normal_edge_strength(n, v), atol=1e-5)


def test_masked_otsu_fast_and_reference_agree(monkeypatch):
    from pcseg.crf.features import masked_otsu_threshold, otsu_threshold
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
        monkeypatch.setattr(kernels, "AVAILABLE", False)
        assert masked_otsu_threshold(values, mask) == otsu_threshold(values[mask])
        monkeypatch.setattr(kernels, "AVAILABLE", True)


def test_median_u8_equals_numpy_median():
    from pcseg.crf.features import median_u8
    rng = np.random.default_rng(15)
    for shape in ((1, 1), (1, 2), (3, 5), (4, 6), (7, 7), (480, 640)):
        for hi in (2, 256):
            image = rng.integers(0, hi, shape).astype(np.uint8)
            assert median_u8(image) == np.median(image)


def test_edge_regions_fast_and_reference_agree(monkeypatch):
    from pcseg.crf.features import edge_regions
    rng = np.random.default_rng(16)
    cases = []
    for shape in ((1, 1), (1, 12), (12, 1), (30, 40)):
        for edge_rate in (0.0, 0.3, 0.7, 1.0):
            cases.append((rng.random(shape) < edge_rate, rng.random(shape) > 0.2))
    fast = [edge_regions(e, v) for e, v in cases]
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    for (e, v), regions in zip(cases, fast):
        assert regions.dtype == np.int32 and (regions == edge_regions(e, v)).all()


def test_start_labels_fast_and_reference_agree(monkeypatch):
    """Holes in a warm start (-1, or labels the model does not have) take the tied
    unary minimum; the rest of the start is kept."""
    from tests.helpers import random_terms
    from pcseg.crf.energy import LabelTie
    from pcseg.crf.solvers import _start
    t = random_terms(17, 13, 4, seed=9)
    rng = np.random.default_rng(10)
    t = t.with_ties([LabelTie(rng.integers(-1, 4, t.shape).astype(np.int32), 2.0, "inter-frame")])
    init = rng.integers(-1, 6, t.shape).astype(np.int32)
    fast = _start(t, init)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    ref = _start(t, init)
    assert (fast == ref).all()
    keep = t.valid & (init >= 0) & (init < 4)
    assert (fast[keep] == init[keep]).all() and (fast[~t.valid] == 0).all()
    holes = t.valid & ~keep
    assert holes.any() and (fast[holes] == t.argmin()[holes]).all()
