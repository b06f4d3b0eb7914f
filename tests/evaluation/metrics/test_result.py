"""evaluate() and its result (pcseg.evaluation.metrics.result); bad input to every metric."""

import json
import time

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.evaluation.metrics import (
    apply_mapping,
    boundary_f_score,
    confusion_matrix,
    evaluate,
    hausdorff,
    pixel_accuracy,
)


def test_evaluate_collects_everything_and_serialises(shifted_pair, plane_points):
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


def test_evaluate_640x480_is_fast(plane_points):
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


def test_shape_mismatch_names_both_shapes(gt4):
    with pytest.raises(InputError, match=r"\(4, 4\).*\(4, 5\)"):
        pixel_accuracy(np.zeros((4, 4), int), np.zeros((4, 5), int))
    with pytest.raises(InputError, match=r"\(4, 4\).*\(4, 5\)"):
        evaluate(np.zeros((4, 4), int), np.zeros((4, 5), int))
    with pytest.raises(InputError, match=r"points has shape \(4, 4\)"):
        hausdorff(gt4, gt4, points=np.zeros((4, 4)))


@pytest.mark.parametrize("call, message", [
    (lambda pred4, gt4: pixel_accuracy(gt4.astype(float), gt4), "dtype float64"),
    (lambda pred4, gt4: pixel_accuracy(gt4 - 3, gt4), "label -3"),
    (lambda pred4, gt4: pixel_accuracy(gt4, gt4 - 3, ignore=-3), "class -2"),
    (lambda pred4, gt4: pixel_accuracy(gt4[0], gt4[0]), r"shape \(4,\)"),
    (lambda pred4, gt4: confusion_matrix(pred4, gt4, n_pred=2), "n_pred = 2"),
    (lambda pred4, gt4: hausdorff(pred4, gt4, percentile=120), "percentile is 120"),
    (lambda pred4, gt4: boundary_f_score(pred4, gt4, tolerance_px=-1), "tolerance_px is -1"),
    (lambda pred4, gt4: apply_mapping(pred4, [1, 2]), "expected a dict"),
    (lambda pred4, gt4: pixel_accuracy(pred4, gt4, ignore="0"), "ignore is '0'"),
])
def test_bad_input_raises_input_error(call, message, pred4, gt4):
    with pytest.raises(InputError, match=message):
        call(pred4, gt4)
