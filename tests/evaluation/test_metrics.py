"""Known-answer tests of pcseg.metrics; every expected value is worked out by hand."""

import json
import math
import time

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.evaluation.metrics import (
    BoundaryF,
    apply_mapping,
    boundary_f_score,
    boundary_map,
    confusion_matrix,
    evaluate,
    hausdorff,
    match_segments,
    mean_iou,
    per_class_iou,
    pixel_accuracy,
)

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


def shifted_pair(shift=3, h=6, w=12, split=4):
    """gt: class 1 in columns < split, class 2 after; pred: the same split + shift."""
    gt = np.where(np.arange(w) < split, 1, 2)[None, :].repeat(h, axis=0)
    pred = np.where(np.arange(w) < split + shift, 1, 2)[None, :].repeat(h, axis=0)
    return pred, gt


def plane_points(h, w, z_m=2.0, f_px=500.0):
    """Back-projected points of a fronto-parallel plane at z_m: pixel pitch z_m / f_px."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    cx, cy = (w - 1) / 2, (h - 1) / 2
    z = np.full((h, w), z_m)
    return np.dstack([(u - cx) * z / f_px, (v - cy) * z / f_px, z])


# --------------------------------------------------------------------------- region metrics

def test_confusion_matrix_counts():
    cm = confusion_matrix(PRED4, GT4)
    expected = np.zeros((3, 3), int)
    expected[1, 1] = 5  # class 1 called 1
    expected[1, 2] = 1  # the class-2 pixel at (0, 2) called 1
    expected[2, 2] = 5
    np.testing.assert_array_equal(cm, expected)
    assert cm.sum() == 11  # 12 labelled pixels, one without prediction
    assert confusion_matrix(PRED4, GT4, n_pred=5, n_gt=4).shape == (5, 4)


def test_accuracy_and_iou_known_fractions():
    # 12 labelled pixels, 10 correct.
    assert pixel_accuracy(PRED4, GT4) == pytest.approx(10 / 12)
    # class 1: TP 5, |gt| 6, |pred| 6 -> 5 / 7; class 2: TP 5, |gt| 6, |pred| 5 -> 5 / 6.
    ious = per_class_iou(PRED4, GT4)
    assert set(ious) == {1, 2}
    assert ious[1] == pytest.approx(5 / 7)
    assert ious[2] == pytest.approx(5 / 6)
    assert mean_iou(PRED4, GT4) == pytest.approx((5 / 7 + 5 / 6) / 2)


def test_ignored_pixels_do_not_count():
    other = PRED4.copy()
    other[3] = [-1, 7, 1, 0]  # anything on the unlabeled row
    assert pixel_accuracy(other, GT4) == pytest.approx(10 / 12)
    assert per_class_iou(other, GT4) == per_class_iou(PRED4, GT4)  # no class 7 entry
    # The same with another ignore value.
    gt255 = np.where(GT4 == 0, 255, GT4)
    assert pixel_accuracy(other, gt255, ignore=255) == pytest.approx(10 / 12)
    assert mean_iou(other, gt255, ignore=255) == pytest.approx((5 / 7 + 5 / 6) / 2)
    # Ignored pixels are not boundaries either: the wrong row changes nothing.
    assert boundary_f_score(other, GT4) == boundary_f_score(PRED4, GT4)


def test_predicted_class_absent_from_gt_has_zero_iou():
    pred = PRED4.copy()
    pred[0, 0] = 5
    ious = per_class_iou(pred, GT4)
    assert ious[5] == 0.0
    assert ious[1] == pytest.approx(4 / 7)  # TP 4, |gt| 6, |pred| 5
    assert not any(math.isnan(v) for v in ious.values())


def test_nothing_labelled_gives_nan_not_an_error():
    gt = np.zeros((3, 3), int)
    pred = np.ones((3, 3), int)
    assert math.isnan(pixel_accuracy(pred, gt))
    assert per_class_iou(pred, gt) == {}
    assert math.isnan(mean_iou(pred, gt))
    res = evaluate(pred, gt)
    json.dumps(res.to_dict(), allow_nan=False)


# --------------------------------------------------------------------------- matching

def blocks_gt():
    """6x6 with four 3x3 class blocks 1, 2, 3, 4."""
    gt = np.zeros((6, 6), int)
    gt[:3, :3], gt[:3, 3:], gt[3:, :3], gt[3:, 3:] = 1, 2, 3, 4
    return gt


def test_hungarian_recovers_a_permutation_exactly():
    gt = blocks_gt()
    perm = {1: 7, 2: 5, 3: 0, 4: 9}
    pred = np.vectorize(perm.get)(gt)
    m = match_segments(pred, gt)
    assert m.mapping == {7: 1, 5: 2, 0: 3, 9: 4}
    assert sorted(m.hungarian) == [0, 5, 7, 9] and m.majority == [] and m.unmapped == []
    np.testing.assert_array_equal(m.segments, [0, 5, 7, 9])
    np.testing.assert_array_equal(m.classes, [1, 2, 3, 4])
    assert m.overlap.sum() == 36 and (m.overlap == 9).sum() == 4
    mapped = apply_mapping(pred, m)
    np.testing.assert_array_equal(mapped, gt)
    res = evaluate(pred, gt)
    assert res.pixel_accuracy == 1.0 and res.mean_iou == 1.0
    assert res.boundary == BoundaryF(1.0, 1.0, 1.0)
    assert res.hausdorff.max_px == 0.0 and res.hausdorff.class_mean_px == 0.0
    # Without matching the labels are read as classes and almost nothing is right.
    assert evaluate(pred, gt, match=False).pixel_accuracy == 0.0


def test_hungarian_is_not_greedy():
    # Segment 10 overlaps class 1 by 5 and class 2 by 4; segment 20 overlaps only
    # class 1, by 4. Greedy would give 10 -> 1 (total 5); the optimum is 10 -> 2,
    # 20 -> 1 (total 8).
    gt = np.array([[1] * 9 + [2] * 4])
    pred = np.array([[10] * 5 + [20] * 4 + [10] * 4])
    m = match_segments(pred, gt)
    assert m.mapping == {10: 2, 20: 1}
    assert m.hungarian == [10, 20] and m.majority == []


def test_extra_segments_go_to_their_majority_class():
    gt = blocks_gt()
    pred = gt.copy()
    pred[:3, :3] = 11  # class 1 split into segments 11 and 12 (3 and 6 pixels)
    pred[:3, :2] = 12
    pred[0, 0] = -1  # a hole: not counted in the overlap
    m = match_segments(pred, gt)
    assert m.mapping == {11: 1, 12: 1, 2: 2, 3: 3, 4: 4}
    assert m.hungarian == [2, 3, 4, 12]  # 12 overlaps class 1 by 5 pixels, 11 by 3
    assert m.majority == [11]
    np.testing.assert_array_equal(apply_mapping(pred, m)[0], [-1, 1, 1, 2, 2, 2])


def test_segment_only_on_ignored_pixels_is_unmapped():
    gt = GT4
    pred = np.where(gt == 1, 4, 6)
    pred[3, 0] = 8  # only on the unlabeled row
    m = match_segments(pred, gt)
    assert m.mapping == {4: 1, 6: 2} and m.unmapped == [8]
    assert apply_mapping(pred, m)[3, 0] == -1
    assert apply_mapping(pred, {})[0, 0] == -1


# --------------------------------------------------------------------------- boundaries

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


def test_boundary_f_score_of_a_shift():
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


# --------------------------------------------------------------------------- Hausdorff

def test_hausdorff_vertical_boundary_shifted_by_3():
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


def test_hausdorff_in_metres_on_a_plane():
    pred, gt = shifted_pair(shift=3)
    pts = plane_points(*gt.shape, z_m=2.0, f_px=500.0)  # 4 mm per pixel
    h = hausdorff(pred, gt, points=pts)
    assert h.max_px == 3.0
    assert h.max_m == pytest.approx(0.012)
    assert h.percentile_m == pytest.approx(0.012)
    assert h.per_class_m == pytest.approx({1: 0.012, 2: 0.012})
    assert h.class_mean_m == pytest.approx(0.012)


def test_hausdorff_in_metres_skips_invalid_points():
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


# --------------------------------------------------------------------------- evaluate

def test_evaluate_collects_everything_and_serialises():
    pred, gt = shifted_pair(shift=3)
    seg = np.where(pred == 1, 40, 41)
    seg[0, 0] = -1
    gt = gt.copy()
    gt[5] = 0  # an unlabeled row
    pts = plane_points(*gt.shape)
    res = evaluate(seg, gt, points=pts)
    assert res.matching.mapping == {40: 1, 41: 2}
    assert res.n_labelled_px == 60 and res.n_predicted_px == 59
    assert res.coverage == pytest.approx(59 / 60)
    # Wrong: 3 shifted columns x 5 labelled rows, plus the hole.
    assert res.pixel_accuracy == pytest.approx((60 - 15 - 1) / 60)
    assert res.hausdorff.max_px == 3.0
    d = res.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["pixel_accuracy"] == pytest.approx(res.pixel_accuracy)
    assert back["matching"]["mapping"] == {"40": 1, "41": 2}
    assert back["boundary"] == {"precision": 0.5, "recall": 0.5, "f": 0.5}
    assert "overlap" not in res.to_dict(include_overlap=False)["matching"]


def test_evaluate_640x480_is_fast():
    rng = np.random.default_rng(0)
    h, w = 480, 640
    yy, xx = np.mgrid[0:h, 0:w]
    gt = 1 + (yy // 120) * 4 + xx // 160  # 16 classes in blocks
    gt[rng.random((h, w)) < 0.05] = 0
    pred = (yy // 60) * 8 + xx // 80  # 64 segments, 4 per class block...
    pred = np.roll(pred, (3, 5), axis=(0, 1))  # ...with boundaries 3 and 5 px off
    pred[rng.random((h, w)) < 0.02] = -1
    pts = plane_points(h, w)
    evaluate(pred, gt, points=pts)  # warm-up (imports, caches)
    t0 = time.perf_counter()
    res = evaluate(pred, gt, points=pts)
    assert time.perf_counter() - t0 < 2.0  # typically ~0.1 s; slack for slow CI
    assert 0.9 < res.pixel_accuracy < 1.0
    assert len(res.matching.hungarian) == 16 and len(res.matching.majority) == 48


# --------------------------------------------------------------------------- bad input

def test_shape_mismatch_names_both_shapes():
    with pytest.raises(InputError, match=r"\(4, 4\).*\(4, 5\)"):
        pixel_accuracy(np.zeros((4, 4), int), np.zeros((4, 5), int))
    with pytest.raises(InputError, match=r"\(4, 4\).*\(4, 5\)"):
        evaluate(np.zeros((4, 4), int), np.zeros((4, 5), int))
    with pytest.raises(InputError, match=r"points has shape \(4, 4\)"):
        hausdorff(GT4, GT4, points=np.zeros((4, 4)))


@pytest.mark.parametrize("call, message", [
    (lambda: pixel_accuracy(GT4.astype(float), GT4), "dtype float64"),
    (lambda: pixel_accuracy(GT4 - 3, GT4), "label -3"),
    (lambda: pixel_accuracy(GT4, GT4 - 3, ignore=-3), "class -2"),
    (lambda: pixel_accuracy(GT4[0], GT4[0]), r"shape \(4,\)"),
    (lambda: confusion_matrix(PRED4, GT4, n_pred=2), "n_pred = 2"),
    (lambda: hausdorff(PRED4, GT4, percentile=120), "percentile is 120"),
    (lambda: boundary_f_score(PRED4, GT4, tolerance_px=-1), "tolerance_px is -1"),
    (lambda: apply_mapping(PRED4, [1, 2]), "expected a dict"),
    (lambda: pixel_accuracy(PRED4, GT4, ignore="0"), "ignore is '0'"),
])
def test_bad_input_raises_input_error(call, message):
    with pytest.raises(InputError, match=message):
        call()
