"""Known-answer tests of pixel accuracy and IoU (pcseg.evaluation.metrics.overlap)."""

import json
import math

import numpy as np
import pytest

from pcseg.evaluation.metrics import (
    boundary_f_score,
    evaluate,
    mean_iou,
    per_class_iou,
    pixel_accuracy,
)


def test_accuracy_and_iou_known_fractions(pred4, gt4):
    # 12 labelled pixels, 10 correct.
    assert pixel_accuracy(pred4, gt4) == pytest.approx(10 / 12)
    # class 1: TP 5, |gt| 6, |pred| 6 -> 5 / 7; class 2: TP 5, |gt| 6, |pred| 5 -> 5 / 6.
    ious = per_class_iou(pred4, gt4)
    assert set(ious) == {1, 2}
    assert ious[1] == pytest.approx(5 / 7)
    assert ious[2] == pytest.approx(5 / 6)
    assert mean_iou(pred4, gt4) == pytest.approx((5 / 7 + 5 / 6) / 2)


def test_ignored_pixels_do_not_count(pred4, gt4):
    other = pred4.copy()
    other[3] = [-1, 7, 1, 0]  # anything on the unlabeled row
    assert pixel_accuracy(other, gt4) == pytest.approx(10 / 12)
    assert per_class_iou(other, gt4) == per_class_iou(pred4, gt4)  # no class 7 entry
    # The same with another ignore value.
    gt255 = np.where(gt4 == 0, 255, gt4)
    assert pixel_accuracy(other, gt255, ignore=255) == pytest.approx(10 / 12)
    assert mean_iou(other, gt255, ignore=255) == pytest.approx((5 / 7 + 5 / 6) / 2)
    # Ignored pixels are not boundaries either: the wrong row changes nothing.
    assert boundary_f_score(other, gt4) == boundary_f_score(pred4, gt4)


def test_predicted_class_absent_from_gt_has_zero_iou(pred4, gt4):
    pred = pred4.copy()
    pred[0, 0] = 5
    ious = per_class_iou(pred, gt4)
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
