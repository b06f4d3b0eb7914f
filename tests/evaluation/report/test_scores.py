"""One frame's scores as a row (pcseg.evaluation.report.scores)."""


import numpy as np
import pytest

from pcseg.evaluation import report


def test_capped_hausdorff_counts_missed_classes():
    gt = np.zeros((20, 20), int)
    gt[:, :7], gt[:, 7:14], gt[:, 14:] = 1, 3, 4
    pred = np.zeros((20, 20), int)
    pred[:, 7:] = 1                          # two segments for three classes
    row = report.score_frame(pred, gt)
    assert row["missed_classes"] == 1        # class 4 is never predicted
    assert row["h95_4"] == pytest.approx(np.hypot(20, 20))
    assert row["h95_1"] == pytest.approx(0.0)
    assert row["h95_px"] == pytest.approx((row["h95_1"] + row["h95_3"] + np.hypot(20, 20)) / 3)
