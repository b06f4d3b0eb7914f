"""pcseg.cloud.planes: the RANSAC plane fit and the angle between directions."""

import numpy as np
import pytest

from pcseg.cloud.planes import angle_deg, fit_plane
from pcseg.errors import InputError


def test_fit_plane_is_robust_and_repeatable():
    rng = np.random.default_rng(1)
    n = np.array([0.2, -0.9, 0.3])
    n /= np.linalg.norm(n)
    u = np.cross(n, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ab = rng.uniform(-1, 1, (800, 2))
    pts = ab[:, :1] * u + ab[:, 1:] * v - 1.5 * n + rng.normal(0, 0.003, (800, 1)) * n
    pts = np.concatenate([pts, rng.uniform(-2, 2, (200, 3))])  # 20% outliers
    plane, inliers, rms = fit_plane(pts, 0.01)
    assert angle_deg(plane[:3], n) < 0.5 and plane[3] == pytest.approx(1.5, abs=0.005)
    assert inliers[:800].mean() > 0.95 and inliers[800:].mean() < 0.1
    assert rms < 0.005
    again = fit_plane(pts, 0.01)
    assert np.array_equal(plane, again[0]) and np.array_equal(inliers, again[1])


def test_bad_points_are_rejected():
    with pytest.raises(InputError, match=r"shape \(2, 3\)"):
        fit_plane(np.zeros((2, 3)))
