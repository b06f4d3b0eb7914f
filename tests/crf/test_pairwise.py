"""Pairwise models: the region/LBP Potts weights of eq. 8; the compiled region weights agree
with the numpy reference."""

import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.crf.features import compute_features
from pcseg.crf.pairwise import pairwise_weights, potts_weights
from pcseg.pipeline import LabelConfig


def test_region_potts_fast_and_reference_agree(numba_backend, nyu_small):
    f = nyu_small
    feats = compute_features(f.color, organized_cloud(f.depth_m, f.intrinsics))
    for cfg in (LabelConfig(), LabelConfig(pairwise="potts"), LabelConfig(use_lbp=False)):
        fast = pairwise_weights(feats, cfg)
        with use_backend("numpy"):
            ref = pairwise_weights(feats, cfg)
        for a, b in zip(fast, ref):
            np.testing.assert_allclose(a, b, atol=1e-6)


def test_potts_weights_eq8():
    regions = np.array([[0, 0, 1], [0, 0, 1]], np.int32)
    valid = np.ones((2, 3), bool)
    d_right = np.array([[0.25, 0.5], [0.0, 0.0]], np.float32)
    d_down = np.array([[0.125, 1.0, 0.0]], np.float32)
    wr, wd = potts_weights(regions, d_right, d_down, valid, beta=0.5, eps=0.1)
    assert wr == pytest.approx(np.array([[0.5 * 0.75, 0.5 * 0.1], [0.5, 0.05]]))
    assert wd == pytest.approx(np.array([[0.5 * 0.875, 0.0, 0.5]]))
    wr, wd = potts_weights(regions, d_right, d_down, valid, 0.5, 0.1, use_regions=False,
                           use_lbp=False)
    assert (wr == 0.5).all() and (wd == 0.5).all()
