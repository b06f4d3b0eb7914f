"""The Haar pyramid's compiled coarsening and block majority agree with the numpy
references."""

import numpy as np
import pytest

from pcseg.compiled import use_backend
from pcseg.crf.energy import LabelTie
from pcseg.crf.pyramid import coarsen, downsample_labels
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


@pytest.mark.parametrize("shape", [(13, 10), (12, 11), (13, 11)])
def test_block_majority_fast_and_reference_agree(numba_backend, shape):
    rng = np.random.default_rng(7)
    lab = rng.integers(-1, 3, shape).astype(np.int32)
    valid = rng.random(shape) > 0.3
    fast = downsample_labels(lab, valid, 3)
    with use_backend("numpy"):
        assert (fast == downsample_labels(lab, valid, 3)).all()
