"""Alpha-expansion against ICM and the starting labels; both single-level solvers keep
the pixels outside their free mask."""

import numpy as np
import pytest

from pcseg.crf.energy import energy
from pcseg.crf.solvers import alpha_expansion, icm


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


def test_free_mask_keeps_fixed_pixels(backend, real_terms):
    terms, init = real_terms
    free = np.zeros(terms.shape, bool)
    free[100:200, 100:300] = True
    for func in (icm, alpha_expansion):
        res = func(terms, init, free=free)
        fixed = terms.valid & ~free
        assert (res.labels[fixed] == init[fixed]).all()
        assert res.energy <= energy(init, terms)
