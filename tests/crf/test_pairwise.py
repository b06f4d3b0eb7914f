"""Pairwise models: the compiled region weights agree with the numpy reference."""

import numpy as np

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.crf.features import compute_features
from pcseg.crf.pairwise import pairwise_weights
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
