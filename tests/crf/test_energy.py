"""The energy of a labeling: tiny CRFs solved by hand, its parts, bad labels, frozen terms;
the compiled energy and starting labels agree with the numpy references."""

import itertools

import numpy as np
import pytest

from pcseg.compiled import use_backend
from pcseg.crf.energy import EnergyTerms, LabelTie, energy, energy_parts
from pcseg.crf.solvers import alpha_expansion, icm, initial_labels
from pcseg.errors import InputError
from tests.helpers import random_terms


def tiny_terms():
    """A 3x3, 2-label CRF whose optimum is worked out by hand.

    Unaries prefer label 1 on the middle column only, by 1.0 per pixel; the Potts weight
    1.5 on every edge makes an island of one column too costly on its own sides
    (6 cut edges x 1.5 = 9 > 3 gained), so the optimum is all zeros with energy 3.0.
    """
    u = np.zeros((3, 3, 2), np.float32)
    u[:, :, 1] = 1.0
    u[:, 1, 0] = 1.0
    u[:, 1, 1] = 0.0
    wr = np.full((3, 2), 1.5, np.float32)
    wd = np.full((2, 3), 1.5, np.float32)
    return EnergyTerms(u, wr, wd, np.ones((3, 3), bool))


def brute_force(terms):
    h, w = terms.shape
    best = None
    for combo in itertools.product(range(terms.n_labels), repeat=h * w):
        lab = np.array(combo, np.int32).reshape(h, w)
        e = energy(lab, terms)
        if best is None or e < best[0]:
            best = (e, lab)
    return best


def test_tiny_crf_known_optimum():
    t = tiny_terms()
    e_opt, lab_opt = brute_force(t)
    assert e_opt == pytest.approx(3.0)
    assert (lab_opt == 0).all()
    res = alpha_expansion(t)
    assert res.energy == pytest.approx(3.0)
    assert (res.labels == 0).all()


def test_tiny_crf_weak_potts_optimum_follows_unaries(backend):
    t = tiny_terms()
    t = EnergyTerms(t.unary, t.w_right * 0.2, t.w_down * 0.2, t.valid)
    e_opt, lab_opt = brute_force(t)
    # 6 cut edges x 0.3 = 1.8 < 3 gained: the middle column takes label 1.
    assert e_opt == pytest.approx(1.8)
    assert (lab_opt[:, 1] == 1).all() and (lab_opt[:, [0, 2]] == 0).all()
    assert alpha_expansion(t).energy == pytest.approx(e_opt)
    assert icm(t).energy == pytest.approx(e_opt)


def test_energy_parts_by_hand(backend):
    t = tiny_terms()
    lab = np.zeros((3, 3), np.int32)
    lab[1, 1] = 1
    tie_ref = np.full((3, 3), -1, np.int32)
    tie_ref[0, 0] = 1
    t = t.with_ties([LabelTie(tie_ref, 3.0, "inter-frame")])
    parts = energy_parts(lab, t)
    assert parts["unary"] == pytest.approx(2.0)      # (0,1),(2,1) cost 1; (1,1)=1 costs 0
    assert parts["pairwise"] == pytest.approx(6.0)   # four cut edges of 1.5
    assert parts["inter-frame"] == pytest.approx(3.0)
    assert parts["total"] == pytest.approx(11.0)
    # Folding the tie into the unaries keeps every energy.
    rng = np.random.default_rng(0)
    for _ in range(20):
        lab = rng.integers(0, 2, (3, 3)).astype(np.int32)
        assert energy(lab, t.folded()) == pytest.approx(energy(lab, t))


def test_energy_rejects_bad_labels(backend):
    t = tiny_terms()
    with pytest.raises(InputError, match="expected"):
        energy(np.zeros((2, 2), np.int32), t)
    with pytest.raises(InputError, match="0..1"):
        energy(np.full((3, 3), 5, np.int32), t)
    with pytest.raises(InputError, match="w_right"):
        EnergyTerms(t.unary, t.w_down, t.w_down, t.valid)


def test_energy_fast_and_reference_agree(numba_backend):
    t = random_terms(15, 12, 4, seed=5)
    rng = np.random.default_rng(6)
    t = t.with_ties([LabelTie(rng.integers(-1, 4, t.shape).astype(np.int32), 2.0, "inter-frame"),
                     LabelTie(rng.integers(0, 4, t.shape).astype(np.int32), 1.0, "inter-scale")])
    lab = rng.integers(0, 4, t.shape).astype(np.int32)
    fast_e = energy_parts(lab, t)
    with use_backend("numpy"):
        ref_e = energy_parts(lab, t)
    assert fast_e == pytest.approx(ref_e, rel=1e-6)


def test_start_labels_fast_and_reference_agree(numba_backend):
    """Holes in a warm start (-1, or labels the model does not have) take the tied
    unary minimum; the rest of the start is kept."""
    t = random_terms(17, 13, 4, seed=9)
    rng = np.random.default_rng(10)
    t = t.with_ties([LabelTie(rng.integers(-1, 4, t.shape).astype(np.int32), 2.0, "inter-frame")])
    init = rng.integers(-1, 6, t.shape).astype(np.int32)
    fast = initial_labels(t, init)
    with use_backend("numpy"):
        ref = initial_labels(t, init)
    assert (fast == ref).all()
    keep = t.valid & (init >= 0) & (init < 4)
    assert (fast[keep] == init[keep]).all() and (fast[~t.valid] == 0).all()
    holes = t.valid & ~keep
    assert holes.any() and (fast[holes] == t.argmin()[holes]).all()


def test_terms_are_frozen_and_their_tie_stack_is_computed_once():
    t = random_terms(6, 5, 3, seed=1)
    prev = np.random.default_rng(2).integers(-1, 3, t.shape).astype(np.int32)
    tied = t.with_ties([LabelTie(prev, 2.0, "inter-frame")])
    assert isinstance(tied.ties, tuple) and t.ties == ()
    assert tied.tie_arrays() is tied.tie_arrays()
    labels, weights = tied.tie_arrays()
    assert (labels[0] == prev).all() and (weights == 2.0).all()
    # New ties make new terms with their own stack.
    other = tied.with_ties([*tied.ties, LabelTie(prev, 1.0, "inter-scale")])
    assert other.tie_arrays()[0].shape == (2, 6, 5) and tied.tie_arrays()[0].shape == (1, 6, 5)
    with pytest.raises(AttributeError):
        tied.ties = ()
