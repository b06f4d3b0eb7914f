"""Known-answer tests of boundary maps, boundary F and Hausdorff distances
(pcseg.evaluation.metrics.boundary)."""

import json
import math

import numpy as np
import pytest

from pcseg.evaluation.metrics import (
    boundary_f_score,
    boundary_map,
    evaluate,
    hausdorff,
)


def test_boundary_map_marks_both_sides_and_skips_invalid():
    labels = np.array([[1, 1, 2],
                       [1, 1, 2],
                       [-1, 3, 3]])
    expected = np.array([[0, 1, 1],
                         [0, 1, 1],
                         [0, 1, 1]], bool)
    # (1,0)-(2,0) touch the -1 hole: no boundary; (1,1)/(2,1) and (1,2)/(2,2) differ.
    np.testing.assert_array_equal(boundary_map(labels), expected)
    gt = np.array([[1, 0, 2],
                   [1, 0, 2]])
    # An unlabeled strip between two classes carries no boundary.
    assert not boundary_map(gt, ignore=0).any()
    assert boundary_map(np.array([[1, 2]]), mask=np.array([[True, False]])).sum() == 0


def test_boundary_f_score_of_a_shift(shifted_pair):
    pred, gt = shifted_pair(shift=3)
    # gt boundary: columns 3 and 4; pred boundary: columns 6 and 7.
    # Column 6 is 2 px from column 4, column 7 is 3 px away: half the pixels each way
    # are within 2 px.
    p, r, f = boundary_f_score(pred, gt, tolerance_px=2)
    assert (p, r, f) == (0.5, 0.5, 0.5)
    assert boundary_f_score(pred, gt, tolerance_px=3) == (1.0, 1.0, 1.0)
    assert boundary_f_score(pred, gt, tolerance_px=1) == (0.0, 0.0, 0.0)


def test_boundary_f_score_empty_sets():
    gt = np.ones((4, 4), int)
    assert all(math.isnan(v) for v in boundary_f_score(gt, gt))
    pred = gt.copy()
    pred[:, 2:] = 2
    p, r, f = boundary_f_score(pred, gt)
    assert p == 0.0 and math.isnan(r) and f == 0.0
    p, r, f = boundary_f_score(gt, pred)
    assert math.isnan(p) and r == 0.0 and f == 0.0


def test_hausdorff_vertical_boundary_shifted_by_3(shifted_pair):
    pred, gt = shifted_pair(shift=3)
    h = hausdorff(pred, gt)
    # pred column 7 is 3 px from the nearest gt boundary column (4), gt column 3 is 3 px
    # from pred column 6; nothing is farther.
    assert h.max_px == 3.0
    # Half of each directed distance set is 2, half is 3: the 95th percentile is 3.
    assert h.percentile_px == 3.0
    # Per class: class 1 boundary column 3 vs predicted column 6; class 2 column 4 vs 7.
    assert h.per_class_px == {1: 3.0, 2: 3.0}
    assert h.class_mean_px == 3.0
    assert h.max_m is None and h.per_class_m is None
    # Median of six 2s and six 3s is 2.5 both ways.
    assert hausdorff(pred, gt, percentile=50).percentile_px == pytest.approx(2.5)


def test_hausdorff_is_euclidean_and_symmetric():
    gt = np.ones((5, 5), int)
    gt[2, 2] = 2  # a one-pixel island: boundary is the plus shape around (2, 2)
    pred = np.ones((5, 5), int)
    pred[0, 0], pred[0, 1] = 2, 3  # boundary: (0,0), (0,1), (0,2), (1,0), (1,1)
    h = hausdorff(pred, gt)
    # Farthest: pred (0,0) to the nearest gt boundary pixel (1,2) or (2,1): sqrt(5).
    assert h.max_px == pytest.approx(math.sqrt(5))
    assert hausdorff(gt, pred).max_px == pytest.approx(h.max_px)


def test_hausdorff_empty_sets_are_nan_or_inf():
    gt = np.ones((4, 6), int)
    h = hausdorff(gt, gt)
    assert math.isnan(h.max_px) and math.isnan(h.per_class_px[1])
    assert math.isnan(h.class_mean_px)  # the only class is nan -> nothing to average
    # Class 2 never predicted: its predicted boundary is empty -> inf, and so is the mean.
    gt2 = gt.copy()
    gt2[:, 3:] = 2
    h = hausdorff(gt, gt2)
    assert h.max_px == math.inf and h.per_class_px == {1: math.inf, 2: math.inf}
    assert h.class_mean_px == math.inf
    d = evaluate(gt, gt2, match=False).to_dict()
    assert d["hausdorff"]["class_mean_px"] == "inf"
    json.dumps(d, allow_nan=False)


def test_hausdorff_in_metres_on_a_plane(shifted_pair, plane_points):
    pred, gt = shifted_pair(shift=3)
    pts = plane_points(*gt.shape, z_m=2.0, f_px=500.0)  # 4 mm per pixel
    h = hausdorff(pred, gt, points=pts)
    assert h.max_px == 3.0
    assert h.max_m == pytest.approx(0.012)
    assert h.percentile_m == pytest.approx(0.012)
    assert h.per_class_m == pytest.approx({1: 0.012, 2: 0.012})
    assert h.class_mean_m == pytest.approx(0.012)


def test_hausdorff_in_metres_skips_invalid_points(shifted_pair, plane_points):
    pred, gt = shifted_pair(shift=3)
    pts = plane_points(*gt.shape, z_m=2.0, f_px=500.0)
    pts[:, 3] = np.nan  # gt boundary column 3: non-finite
    pts[:, 7, 2] = 0.0  # pred boundary column 7: no depth
    h = hausdorff(pred, gt, points=pts)
    assert h.max_px == 3.0  # pixels are unaffected
    # Left: pred column 6 vs gt column 4, 2 px = 8 mm.
    assert h.max_m == pytest.approx(0.008)
    # Per class each side lost one of its two sets -> inf.
    assert h.per_class_m == {1: math.inf, 2: math.inf}
