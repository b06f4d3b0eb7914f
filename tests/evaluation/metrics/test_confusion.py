"""Known-answer tests of confusion counts and segment matching (metrics.confusion);
every expected value is worked out by hand."""

import numpy as np

from pcseg.evaluation.metrics import (
    BoundaryF,
    apply_mapping,
    confusion_matrix,
    evaluate,
    match_segments,
)


def test_confusion_matrix_counts(pred4, gt4):
    cm = confusion_matrix(pred4, gt4)
    expected = np.zeros((3, 3), int)
    expected[1, 1] = 5  # class 1 called 1
    expected[1, 2] = 1  # the class-2 pixel at (0, 2) called 1
    expected[2, 2] = 5
    np.testing.assert_array_equal(cm, expected)
    assert cm.sum() == 11  # 12 labelled pixels, one without prediction
    assert confusion_matrix(pred4, gt4, n_pred=5, n_gt=4).shape == (5, 4)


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


def test_segment_only_on_ignored_pixels_is_unmapped(gt4):
    gt = gt4
    pred = np.where(gt == 1, 4, 6)
    pred[3, 0] = 8  # only on the unlabeled row
    m = match_segments(pred, gt)
    assert m.mapping == {4: 1, 6: 2} and m.unmapped == [8]
    assert apply_mapping(pred, m)[3, 0] == -1
    assert apply_mapping(pred, {})[0, 0] == -1
