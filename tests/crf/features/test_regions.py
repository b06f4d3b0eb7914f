"""Edge regions: the compiled path agrees with the numpy reference."""

import numpy as np

from pcseg.compiled import use_backend
from pcseg.crf.features.regions import edge_regions


def test_edge_regions_fast_and_reference_agree(numba_backend):
    rng = np.random.default_rng(16)
    cases = []
    for shape in ((1, 1), (1, 12), (12, 1), (30, 40)):
        for edge_rate in (0.0, 0.3, 0.7, 1.0):
            cases.append((rng.random(shape) < edge_rate, rng.random(shape) > 0.2))
    fast = [edge_regions(e, v) for e, v in cases]
    with use_backend("numpy"):
        for (e, v), regions in zip(cases, fast):
            assert regions.dtype == np.int32 and (regions == edge_regions(e, v)).all()
