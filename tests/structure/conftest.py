"""Fixtures of the structure tests."""

import numpy as np
import pytest


def _wall_purity(room, result):
    """{gt wall index: (majority label name, share of its pixels)} for visible walls."""
    out = {}
    for w in range(4):
        sel = (room.walls == w) & (result.labels >= 0)
        if sel.sum() > 300:
            counts = np.bincount(result.labels[sel], minlength=result.model.n_labels)
            out[w] = (result.model.names[counts.argmax()], counts.max() / sel.sum())
    return out


@pytest.fixture
def wall_purity():
    """``wall_purity(room, result)``: {gt wall index: (majority label name, share)}."""
    return _wall_purity
