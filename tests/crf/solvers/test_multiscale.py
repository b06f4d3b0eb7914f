"""The top-down multi-scale solve: levels, the uncertain band, smoothing strength, solver
names."""

import numpy as np
import pytest

from pcseg.crf.energy import EnergyTerms, energy
from pcseg.crf.solvers import alpha_expansion, icm, solve
from pcseg.errors import InputError
from pcseg.pipeline.frame import LabelConfig
from tests.helpers import random_terms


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


def test_multiscale_levels_one_is_single_scale(backend):
    t = random_terms(12, 12, 3, seed=5)
    a = solve(t, "icm", levels=1)
    b = icm(t)
    assert a.energy == pytest.approx(b.energy)
    assert (a.labels == b.labels).all()


def test_uncertain_band_matches_full_top_down_solve(real_terms):
    terms, _ = real_terms
    for solver in ("icm", "expansion"):
        full = solve(terms, solver, levels=3, band_px=None)
        band = solve(terms, solver, levels=3, band_px=1)
        assert band.energy == pytest.approx(full.energy, rel=1e-4)
        assert band.energy == pytest.approx(energy(band.labels, terms))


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
    # The paper preset (untempered unaries), where beta 0.5 barely smooths.
    weak = label_frame(nyu_small, LabelConfig.paper(beta=0.5, rounds=1))
    strong = label_frame(nyu_small, LabelConfig.paper(beta=50.0, rounds=1))

    def boundary(lab):
        return (lab[:, 1:] != lab[:, :-1]).sum() + (lab[1:] != lab[:-1]).sum()

    assert boundary(strong.labels) < 0.7 * boundary(weak.labels)


def test_unknown_solver_lists_choices(real_terms):
    terms, _ = real_terms
    with pytest.raises(InputError, match="icm, expansion"):
        solve(terms, "gibbs")
