"""ICM: the energy parts it counts while sweeping, and its compiled path against the numpy
reference."""

import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.crf import models
from pcseg.crf.energy import energy
from pcseg.crf.features import compute_features
from pcseg.crf.solvers import icm, solve
from pcseg.pipeline.frame import LabelConfig, build_terms


@pytest.mark.parametrize("levels", [1, 3])
def test_icm_reports_the_parts_of_the_shared_energy(backend, real_terms, levels):
    """ICM counts the energy while it sweeps; the counts must be the energy function's."""
    from pcseg.crf.energy import LabelTie, energy_parts
    terms, init = real_terms
    rng = np.random.default_rng(3)
    prev = np.where(rng.random(init.shape) < 0.7, init, -1).astype(np.int32)
    tied = terms.with_ties([LabelTie(prev, 3.0, "inter-frame")])
    free = np.zeros(terms.shape, bool)
    free[50:400, 80:600] = True
    for res in (solve(tied, "icm", levels, init=init), icm(tied, init, free=free)):
        parts = energy_parts(res.labels, tied)
        assert res.parts.keys() == parts.keys()
        for key, value in parts.items():
            assert res.parts[key] == pytest.approx(value, rel=1e-6, abs=1e-3), key
        assert res.trace[0][1] >= res.trace[-1][1]
    first = icm(tied, init, free=free)
    assert first.trace[0][1] == pytest.approx(energy(init, tied), rel=1e-6)


def test_icm_fast_and_reference_agree_on_real_frame(numba_backend):
    from pcseg.compiled import use_backend
    from pcseg.crf.energy import LabelTie
    from tests.helpers import nyu_frame as _nyu_frame
    f = _nyu_frame()
    cloud = organized_cloud(f.depth_m, f.intrinsics)
    feats = compute_features(f.color, cloud)
    model, init = models.kmeans_init(feats.lab, feats.normals, feats.valid, 5, seed=0)
    terms = build_terms(feats, model, LabelConfig())
    rng = np.random.default_rng(0)
    prev = np.where(rng.random(init.shape) < 0.5, init, -1).astype(np.int32)
    terms = terms.with_ties([LabelTie(prev, 3.0, "inter-frame")])
    fast = icm(terms, init)
    with use_backend("numpy"):
        ref = icm(terms, init)
    assert fast.energy == pytest.approx(ref.energy, rel=1e-6)
    assert (fast.labels != ref.labels).mean() < 1e-3
    assert [e for _, e in fast.trace] == pytest.approx([e for _, e in ref.trace], rel=1e-6)


@pytest.mark.parametrize("start", ["holes", "none", "one row"])
def test_icm_starting_labels_and_invalid_pixels_agree(numba_backend, start):
    """The compiled ICM fills the starting labels and marks the invalid pixels itself: the
    same labels, energies and trace as the reference, which uses initial_labels and
    final_labels."""
    from pcseg.compiled import use_backend
    from pcseg.crf.energy import LabelTie
    from pcseg.crf.solvers import initial_labels
    from tests.helpers import random_terms
    shape = (1, 23) if start == "one row" else (13, 17)
    terms = random_terms(*shape, 4, seed=5, invalid_frac=0.2)
    rng = np.random.default_rng(6)
    prev = rng.integers(-1, 4, shape).astype(np.int32)
    terms = terms.with_ties([LabelTie(prev, 0.7, "inter-frame")])
    # -2, -1, 4 and 5 are holes: the tied unary minimum fills them.
    init = None if start == "none" else rng.integers(-2, 6, shape).astype(np.int32)
    fast = icm(terms, init)
    with use_backend("numpy"):
        ref = icm(terms, init)
        start_energy = energy(initial_labels(terms, init), terms)
    assert (fast.labels == ref.labels).all()
    assert (fast.labels[~terms.valid] == -1).all() and (fast.labels[terms.valid] >= 0).all()
    assert fast.trace[0][1] == pytest.approx(start_energy, rel=1e-6)
    assert [e for _, e in fast.trace] == pytest.approx([e for _, e in ref.trace], rel=1e-6)


@pytest.mark.parametrize("shape", [(11, 2), (9, 31), (6, 40)])
def test_icm_sparse_dirty_rows_agree(numba_backend, shape):
    """A warm start from a converged labeling with a few pixels changed (first and last
    columns among them) leaves rows with a few dirty pixels each, which the compiled path
    lists before it visits them: the same labels and trace as the reference."""
    from pcseg.compiled import use_backend
    from tests.helpers import random_terms
    terms = random_terms(*shape, 3, seed=8, invalid_frac=0.1)
    with use_backend("numpy"):
        settled = icm(terms).labels
    h, w = shape
    rng = np.random.default_rng(9)
    init = settled.copy()
    for r, c in [(0, 0), (0, w - 1), (h - 1, w - 1), (h // 2, w - 2), (h // 2, 1)]:
        init[r, c] = (init[r, c] + 1 + rng.integers(2)) % 3
    init[~terms.valid] = -1
    fast = icm(terms, init)
    with use_backend("numpy"):
        ref = icm(terms, init)
    assert (fast.labels == ref.labels).all()
    assert [e for _, e in fast.trace] == pytest.approx([e for _, e in ref.trace], rel=1e-6)
    assert len(fast.trace) > 1
