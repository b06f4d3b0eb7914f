"""The compiled kernels and their numpy references agree (on a real frame)."""

import numpy as np
import pytest

from pcseg import kernels, models
from pcseg.solvers import icm

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed")


def test_icm_fast_and_reference_agree_on_real_frame():
    from conftest import _nyu_frame
    from pcseg.features import compute_features
    from pcseg.geometry import organized_cloud
    from pcseg.pipeline import LabelConfig, build_terms
    from pcseg.energy import LabelTie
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
    from test_energy import random_terms
    from pcseg.energy import LabelTie
    from pcseg.pyramid import coarsen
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
    from test_energy import random_terms
    from pcseg.energy import LabelTie, energy_parts
    from pcseg.features import normal_edge_strength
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
    from pcseg.pyramid import downsample_labels
    rng = np.random.default_rng(7)
    lab = rng.integers(-1, 3, shape).astype(np.int32)
    valid = rng.random(shape) > 0.3
    fast = downsample_labels(lab, valid, 3)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    assert (fast == downsample_labels(lab, valid, 3)).all()


def test_region_potts_fast_and_reference_agree(monkeypatch, nyu_small):
    from pcseg.features import compute_features
    from pcseg.geometry import organized_cloud
    from pcseg.pipeline import LabelConfig, pairwise_weights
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
    from pcseg.datasets import open_sequence
    from pcseg.geometry import organized_cloud
    from pcseg.temporal import estimate_motion, warp_labels
    from conftest import SAMPLES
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
