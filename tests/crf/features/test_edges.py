"""Normal-angle edge strength: the compiled path agrees with the numpy reference."""

import numpy as np

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.crf.features.edges import normal_edge_strength
from tests.helpers import random_terms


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
