"""Flicker: the fraction of comparable pixels whose label changed."""

import numpy as np
import pytest

from pcseg.temporal import flicker


def test_flicker():
    a = np.array([[0, 1, -1], [2, 2, 2]])
    ref = np.array([[0, 0, 1], [2, -1, 1]])
    assert flicker(a, ref) == pytest.approx(2 / 4)
    assert np.isnan(flicker(a, np.full_like(a, -1)))
