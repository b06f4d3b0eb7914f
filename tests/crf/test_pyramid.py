"""The Haar pyramid: a coarse labeling has the energy of the block-constant fine one; the
compiled coarsening and block majority agree with the numpy references."""

import numpy as np
import pytest

from pcseg.compiled import use_backend
from pcseg.crf.energy import LabelTie, energy
from pcseg.crf.pyramid import build_pyramid, coarsen, downsample_labels, upsample_labels
from tests.helpers import random_terms


@pytest.mark.parametrize("shape", [(15, 12), (14, 11), (16, 16)])
def test_coarsen_and_argmin_fast_and_reference_agree(numba_backend, shape):
    t = random_terms(*shape, 4, seed=3)
    prev = np.random.default_rng(4).integers(-1, 4, t.shape).astype(np.int32)
    t = t.with_ties([LabelTie(prev, 2.5, "inter-frame")])
    fast_c, fast_a = coarsen(t), t.argmin()
    with use_backend("numpy"):
        ref_c, ref_a = coarsen(t), t.argmin()
    np.testing.assert_allclose(fast_c.unary, ref_c.unary, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(fast_c.w_right, ref_c.w_right, rtol=1e-6)
    np.testing.assert_allclose(fast_c.w_down, ref_c.w_down, rtol=1e-6)
    assert (fast_c.valid == ref_c.valid).all()
    assert (fast_a == ref_a).all()


@pytest.mark.parametrize("shape", [(15, 12), (16, 16)])
def test_coarsen_with_a_blocky_tie_agrees(numba_backend, shape):
    # A tie constant over 4x4 tiles (as warped previous labels are): most blocks are tied
    # to one label, the compiled kernel's shortcut.
    t = random_terms(*shape, 4, seed=5)
    tiles = np.random.default_rng(6).integers(-1, 4, (shape[0] // 4 + 1, shape[1] // 4 + 1))
    prev = np.repeat(np.repeat(tiles, 4, 0), 4, 1)[:shape[0], :shape[1]].astype(np.int32)
    t = t.with_ties([LabelTie(np.ascontiguousarray(prev), 2.5, "inter-frame")])
    fast = coarsen(t)
    with use_backend("numpy"):
        ref = coarsen(t)
    np.testing.assert_allclose(fast.unary, ref.unary, rtol=1e-5, atol=1e-5)
    assert (fast.best == np.where(ref.valid, ref.unary.argmin(axis=2), -1)).all()


@pytest.mark.parametrize("shape", [(13, 10), (12, 11), (13, 11)])
def test_block_majority_fast_and_reference_agree(numba_backend, shape):
    rng = np.random.default_rng(7)
    lab = rng.integers(-1, 3, shape).astype(np.int32)
    valid = rng.random(shape) > 0.3
    fast = downsample_labels(lab, valid, 3)
    with use_backend("numpy"):
        assert (fast == downsample_labels(lab, valid, 3)).all()


@pytest.mark.parametrize("shape", [(13, 10), (12, 12)])
def test_block_majority_of_blocky_labels_agrees(numba_backend, shape):
    # Labels constant over 3x3 tiles (as a warm start is): most 2x2 blocks are uniform,
    # the compiled kernel's shortcut; some hold an out-of-range label or invalid pixels.
    rng = np.random.default_rng(8)
    tiles = rng.integers(-1, 4, (shape[0] // 3 + 1, shape[1] // 3 + 1)).astype(np.int32)
    lab = np.ascontiguousarray(np.repeat(np.repeat(tiles, 3, 0), 3, 1)[:shape[0], :shape[1]])
    valid = rng.random(shape) > 0.1
    fast = downsample_labels(lab, valid, 3)
    with use_backend("numpy"):
        ref = downsample_labels(lab, valid, 3)
    assert (fast == ref).all()
    assert not (fast == 3).any()  # out of range for 3 labels: never a majority
    assert (fast >= 0).mean() > 0.5


@pytest.mark.parametrize("shape", [(16, 12), (15, 11), (9, 14)])
def test_coarse_energy_equals_fine_energy_of_block_constant_labeling(backend, shape):
    fine = random_terms(*shape, k=4, seed=shape[0])
    prev = np.random.default_rng(1).integers(-1, 4, shape).astype(np.int32)
    fine = fine.with_ties([LabelTie(prev, 3.0, "inter-frame")])
    coarse = coarsen(fine)
    rng = np.random.default_rng(2)
    for _ in range(10):
        lab_c = rng.integers(0, 4, coarse.shape).astype(np.int32)
        lab_f = upsample_labels(lab_c, fine.shape)
        assert energy(lab_c, coarse) == pytest.approx(energy(lab_f, fine), rel=1e-5)
    # Two levels up as well.
    pyr = build_pyramid(fine, 3)
    lab_c = rng.integers(0, 4, pyr[2].shape).astype(np.int32)
    lab_f = upsample_labels(upsample_labels(lab_c, pyr[1].shape), fine.shape)
    assert energy(lab_c, pyr[2]) == pytest.approx(energy(lab_f, fine), rel=1e-5)
