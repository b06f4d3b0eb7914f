import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.crf import models
from pcseg.crf.energy import EnergyTerms, energy
from pcseg.crf.features import compute_features
from pcseg.crf.solvers import alpha_expansion, icm, solve
from pcseg.errors import InputError
from pcseg.pipeline.frame import LabelConfig, build_terms


@pytest.fixture(scope="module")
def real_terms():
    """Energy terms of the real NYU frame at 640x480 with a k-means model."""
    from tests.helpers import nyu_frame as _nyu_frame
    f = _nyu_frame()
    cloud = organized_cloud(f.depth_m, f.intrinsics)
    feats = compute_features(f.color, cloud)
    model, init = models.kmeans_init(feats.lab, feats.normals, feats.valid, 5, seed=0)
    return build_terms(feats, model, LabelConfig()), init


def test_expansion_le_icm_le_initial_on_real_frame(real_terms):
    terms, init = real_terms
    e_init = energy(init, terms)
    r_icm = icm(terms, init)
    r_exp = alpha_expansion(terms, init)
    assert r_exp.energy <= r_icm.energy <= e_init
    assert r_icm.energy < e_init  # ICM does move
    # Traces never go up.
    for res in (r_icm, r_exp):
        es = [e for _, e in res.trace]
        assert all(b <= a + 1e-6 * abs(a) for a, b in zip(es, es[1:]))
    # The reported energy is the shared energy function's.
    assert r_exp.energy == pytest.approx(energy(r_exp.labels, terms))
    assert (r_exp.labels[~terms.valid] == -1).all()


def test_multiscale_on_real_frame(real_terms):
    terms, init = real_terms
    for solver in ("icm", "expansion"):
        res = solve(terms, solver, levels=3)
        assert res.energy == pytest.approx(energy(res.labels, terms))
        assert set(res.level_ms) == {0, 1, 2}
        assert [lvl for lvl, _ in res.trace][0] == 2   # coarsest solved first
    ms_exp = solve(terms, "expansion", levels=3).energy
    single_exp = alpha_expansion(terms).energy
    # Multi-scale expansion lands within 1 % of single-scale expansion.
    assert ms_exp <= single_exp * 1.01


def test_stronger_beta_removes_minority_label():
    # Label 1 is preferred on a 1-pixel line of 16 pixels inside a 20x20 field of label 0:
    # it costs 34 cut edges, so it survives while 34 beta < 16 and goes when beta is large.
    # (A line rather than a square: a square's corners are a local minimum of ICM.)
    h = w = 20
    u = np.zeros((h, w, 2), np.float32)
    u[:, :, 1] = 1.0
    u[9, 2:18, 0], u[9, 2:18, 1] = 1.0, 0.0
    valid = np.ones((h, w), bool)
    for beta, expect_minority in ((0.1, True), (5.0, False)):
        t = EnergyTerms(u, np.full((h, w - 1), beta, np.float32),
                        np.full((h - 1, w), beta, np.float32), valid)
        for solver in ("icm", "expansion"):
            lab = solve(t, solver, levels=1).labels
            assert ((lab == 1).sum() == 16) == expect_minority
            if not expect_minority:
                assert (lab == 0).all()


def test_stronger_beta_smooths_real_frame(nyu_small):
    from pcseg.pipeline.frame import label_frame
    weak = label_frame(nyu_small, LabelConfig(beta=0.5, rounds=1))
    strong = label_frame(nyu_small, LabelConfig(beta=50.0, rounds=1))

    def boundary(lab):
        return (lab[:, 1:] != lab[:, :-1]).sum() + (lab[1:] != lab[:-1]).sum()

    assert boundary(strong.labels) < 0.7 * boundary(weak.labels)


def test_unknown_solver_lists_choices(real_terms):
    terms, _ = real_terms
    with pytest.raises(InputError, match="icm, expansion"):
        solve(terms, "gibbs")


def test_uncertain_band_matches_full_top_down_solve(real_terms):
    terms, _ = real_terms
    for solver in ("icm", "expansion"):
        full = solve(terms, solver, levels=3, band_px=None)
        band = solve(terms, solver, levels=3, band_px=1)
        assert band.energy == pytest.approx(full.energy, rel=1e-4)
        assert band.energy == pytest.approx(energy(band.labels, terms))


def test_free_mask_keeps_fixed_pixels(backend, real_terms):
    terms, init = real_terms
    free = np.zeros(terms.shape, bool)
    free[100:200, 100:300] = True
    for func in (icm, alpha_expansion):
        res = func(terms, init, free=free)
        fixed = terms.valid & ~free
        assert (res.labels[fixed] == init[fixed]).all()
        assert res.energy <= energy(init, terms)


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
