"""The baseline pairwise models of other authors (pcseg.crf.baselines): Lai's convexity
and Guan's plane weights."""


import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.crf import baselines
from pcseg.crf.features import compute_features
from pcseg.crf.pairwise import PAIRWISE
from pcseg.io import Intrinsics
from pcseg.pipeline import LabelConfig

W, H = 80, 40
K = Intrinsics(W, H, 60.0, 60.0, (W - 1) / 2, (H - 1) / 2)


def crease(convex, step=False):
    """Features of two planes meeting in a vertical crease at the image centre.

    ``convex``: the crease is nearest the camera (a box edge); otherwise farthest (a room
    corner). ``step``: the right half is darker (an intensity edge on a flat surface).
    """
    u = np.arange(W, dtype=np.float32)[None, :].repeat(H, axis=0)
    slope = 0.6 if convex else -0.6
    if step:
        slope = 0.0
    depth = 2.0 / (1.0 - slope * np.abs(u - K.cx) / K.fx)
    color = np.full((H, W, 3), 128, np.uint8)
    if step:
        color[:, W // 2:] = 60
    return compute_features(color, organized_cloud(depth.astype(np.float32), K))


def crease_weights(fn, features):
    """Right-edge weight at the crease (lowest column mean near it) and on the flat parts."""
    w_right, _ = fn(features, LabelConfig(beta=0.5))
    c = W // 2
    rows = slice(10, H - 10)
    return float(w_right[rows, c - 3:c + 2].mean(axis=0).min()), float(w_right[rows, 5:15].mean())


def test_registered_in_the_pipeline():
    assert {"convexity", "plane"} <= set(PAIRWISE)
    LabelConfig(pairwise="convexity")
    LabelConfig(pairwise="plane")


def test_convexity_smooths_convex_creases_more_than_concave():
    convex = crease(convex=True)
    concave = crease(convex=False)
    cr, cr_flat = crease_weights(baselines.convexity_weights, convex)
    cc, cc_flat = crease_weights(baselines.convexity_weights, concave)
    assert cr_flat == pytest.approx(0.5, abs=0.01) and cc_flat == pytest.approx(0.5, abs=0.01)
    assert cc < 0.5 * cr                    # concave: weak smoothing
    assert cr > 0.35                        # convex: nearly full smoothing
    cvx, _ = baselines.convex_pairs(convex.points, convex.normals)
    ccv, _ = baselines.convex_pairs(concave.points, concave.normals)
    c = W // 2
    assert cvx[10:30, c - 2:c + 2].all() and not ccv[10:30, c - 2:c + 2].any()


def test_plane_weights_drop_at_creases_and_intensity_edges():
    for f in (crease(convex=True), crease(convex=False)):
        at, flat = crease_weights(baselines.plane_weights, f)
        assert flat == pytest.approx(0.5, abs=0.01) and at < 0.3
    at, flat = crease_weights(baselines.plane_weights, crease(convex=True, step=True))
    assert at < 0.1 and flat == pytest.approx(0.5, abs=0.01)
    # the convexity model ignores intensity
    at, _ = crease_weights(baselines.convexity_weights, crease(convex=True, step=True))
    assert at == pytest.approx(0.5, abs=0.01)


def test_invalid_pixels_get_no_edges():
    f = crease(convex=True)
    f.valid[:, :10] = False
    for fn in (baselines.convexity_weights, baselines.plane_weights):
        w_right, w_down = fn(f, LabelConfig())
        assert (w_right[:, :10] == 0).all() and (w_down[:, :10] == 0).all()
        assert w_right.shape == (H, W - 1) and w_down.shape == (H - 1, W)
        assert w_right.dtype == np.float32
