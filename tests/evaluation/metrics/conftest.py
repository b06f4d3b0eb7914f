"""Label maps with hand-worked scores, shared by the metric tests."""

import numpy as np
import pytest

# 4x4: class 1 left, class 2 right, last row unlabeled (0).
GT4 = np.array([[1, 1, 2, 2],
                [1, 1, 2, 2],
                [1, 1, 2, 2],
                [0, 0, 0, 0]])
# One class-2 pixel called 1 at (0, 2), one class-1 pixel without prediction at (2, 1);
# the unlabeled row is wrong on purpose and must not count.
PRED4 = np.array([[1, 1, 1, 2],
                  [1, 1, 2, 2],
                  [1, -1, 2, 2],
                  [2, 2, 2, 2]])


def _shifted_pair(shift=3, h=6, w=12, split=4):
    """gt: class 1 in columns < split, class 2 after; pred: the same split + shift."""
    gt = np.where(np.arange(w) < split, 1, 2)[None, :].repeat(h, axis=0)
    pred = np.where(np.arange(w) < split + shift, 1, 2)[None, :].repeat(h, axis=0)
    return pred, gt


def _plane_points(h, w, z_m=2.0, f_px=500.0):
    """Back-projected points of a fronto-parallel plane at z_m: pixel pitch z_m / f_px."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    z = np.full((h, w), z_m)
    return np.dstack([(u - cx) * z / f_px, (v - cy) * z / f_px, z])


@pytest.fixture
def gt4():
    """4x4 ground truth: class 1 left, class 2 right, last row unlabeled (0)."""
    return GT4.copy()


@pytest.fixture
def pred4():
    """Prediction of ``gt4``: one class-2 pixel called 1, one hole, a wrong unlabeled row."""
    return PRED4.copy()


@pytest.fixture
def shifted_pair():
    """``shifted_pair(shift=3, h=6, w=12, split=4)`` -> (pred, gt), a vertical boundary
    shifted by ``shift`` columns."""
    return _shifted_pair


@pytest.fixture
def plane_points():
    """``plane_points(h, w, z_m=2.0, f_px=500.0)``: the (h, w, 3) points of a
    fronto-parallel plane (pixel pitch z_m / f_px)."""
    return _plane_points
