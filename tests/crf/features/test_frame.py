"""compute_features: the compiled paths agree with the numpy references on a real
frame, for every edge mode."""

import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.crf.features.frame import compute_features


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
