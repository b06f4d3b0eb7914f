"""Scoring prediction files against ground truth, and eval's files (evaluation.scoring)."""

import csv

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.evaluation import scoring


def write_png(path, arr):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), arr)
    return str(path)


@pytest.fixture
def pair(tmp_path):
    """A structure ground truth (wall above floor) and a pcseg prediction of it."""
    gt = np.zeros((20, 30), np.uint8)
    gt[:10], gt[10:] = 3, 1
    pred = np.zeros((20, 30), np.uint16)
    pred[:10], pred[10:] = 1 + 2, 1 + 0          # label + 1, as labels.png holds it
    pred[15:, 25:] = 0                           # no prediction
    return write_png(tmp_path / "gt" / "a.png", gt), write_png(tmp_path / "p" / "a.png", pred)


def test_read_prediction_formats_and_size(pair):
    gt_path, pred_path = pair
    labels = scoring.read_prediction(pred_path, "pcseg", (20, 30), gt_path)
    assert labels[0, 0] == 2 and labels[19, 0] == 0 and labels[19, 29] == -1
    classes = scoring.read_prediction(pred_path, "classes", (20, 30), gt_path)
    assert classes[0, 0] == 3 and classes[19, 29] == -1
    with pytest.raises(InputError, match="is 30x20 but ground truth"):
        scoring.read_prediction(pred_path, "pcseg", (10, 30), gt_path)


def test_uses_matching():
    assert scoring.uses_matching("auto", None, "pcseg")
    assert not scoring.uses_matching("auto", None, "classes")
    assert scoring.uses_matching("hungarian", None, "classes")
    assert not scoring.uses_matching("none", None, "pcseg")


def test_scores_and_writes_the_files(pair, tmp_path):
    gt_path, pred_path = pair
    rows = scoring.score_label_images([gt_path], [pred_path], "structure", None, None,
                                      "pcseg", match=True)
    assert [r["frame"] for r in rows] == ["p/a.png"]
    assert rows[0]["pixel_accuracy"] == pytest.approx((600 - 25) / 600)
    out = tmp_path / "ev"
    mean = scoring.write_eval(out, rows, "structure", True)
    assert mean["frame"] == "mean" and mean["mean_iou"] == pytest.approx(rows[0]["mean_iou"])
    table = list(csv.DictReader((out / "eval.csv").open()))
    assert [r["frame"] for r in table] == ["p/a.png", "mean"]
    md = (out / "eval.md").read_text()
    assert md.startswith("# pcseg eval (1 frame, structure classes, Hungarian-matched")
    assert (out / "eval.png").stat().st_size > 0


def test_bad_pairs_fail_before_any_file(pair, tmp_path):
    gt_path, pred_path = pair
    with pytest.raises(InputError, match="1 --gt files but 2 --pred files"):
        scoring.score_label_images([gt_path], [pred_path, pred_path], "structure", None, None,
                                   "pcseg", match=True)
    with pytest.raises(InputError, match="not a structure class"):
        big = write_png(tmp_path / "p" / "big.png", np.full((20, 30), 9, np.uint16))
        scoring.score_label_images([gt_path], [big], "structure", None, None, "classes",
                                   match=False)
    empty = write_png(tmp_path / "gt" / "empty.png", np.zeros((20, 30), np.uint8))
    rows = scoring.score_label_images([empty], [pred_path], "structure", None, None, "pcseg",
                                      match=True)
    with pytest.raises(InputError, match="no labeled pixel"):
        scoring.write_eval(tmp_path / "none", rows, "structure", True)
    assert not (tmp_path / "none").exists()


def test_no_model_path_is_no_model():
    assert scoring.load_scoring_model(None, "structure", None) is None
