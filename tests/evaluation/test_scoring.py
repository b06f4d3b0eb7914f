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


def gaussian_model(tmp_path, ids, kind="structure"):
    """A trained-model file with several Gaussians per class (ids repeat), as train writes."""
    from pcseg.crf import models
    from pcseg.evaluation import training
    k = len(ids)
    m = models.ClassModel(np.zeros((k, 3)), np.ones((k, 3)), np.zeros((k, 3)), np.ones((k, 3)),
                          [f"c{c}#{ids[:i + 1].count(c)}" for i, c in enumerate(ids)], ids,
                          supervised=True)
    path = tmp_path / "m.json"
    training.save_trained_model(path, m, kind)
    return str(path)


def test_labels_png_of_a_model_are_its_output_classes(tmp_path):
    """labels.png holds one label per class (components merged), in the order of first
    appearance of the class ids: wall (3) is output label 0, floor (1) label 1."""
    path = gaussian_model(tmp_path, [3, 3, 1, 3, 1])
    model = scoring.load_scoring_model(path, "structure", None)
    assert model.class_order == [3, 1]
    out = np.array([[0, 1, -1]])
    assert model.output_classes(out).tolist() == [[3, 1, -1]]
    comp = np.array([[0, 1, 2, 3, 4, -1]])             # solver label indices
    assert model.classes(comp).tolist() == [[3, 3, 1, 3, 1, -1]]

    gt = np.zeros((20, 30), np.uint8)
    gt[:10], gt[10:] = 3, 1
    pred = np.zeros((20, 30), np.uint16)
    pred[:10], pred[10:] = 1 + 0, 1 + 1
    gt_path = write_png(tmp_path / "gt" / "a.png", gt)
    pred_path = write_png(tmp_path / "p" / "labels.png", pred)
    rows = scoring.score_label_images([gt_path], [pred_path], "structure", None, model,
                                      "pcseg", match=False)
    assert rows[0]["pixel_accuracy"] == pytest.approx(1.0)
    too_big = write_png(tmp_path / "p2" / "labels.png", np.full((20, 30), 3, np.uint16))
    with pytest.raises(InputError, match="has 2 classes"):
        scoring.score_label_images([gt_path], [too_big], "structure", None, model, "pcseg",
                                   match=False)


def test_a_summary_of_another_model_is_refused(tmp_path):
    import json
    model = scoring.load_scoring_model(gaussian_model(tmp_path, [3, 1]), "structure", None)
    gt_path = write_png(tmp_path / "gt" / "a.png", np.full((4, 4), 3, np.uint8))
    pred_path = write_png(tmp_path / "p" / "labels.png", np.ones((4, 4), np.uint16))
    (tmp_path / "p" / "summary.json").write_text(json.dumps(
        {"labels": [{"label": 0, "id": 0}, {"label": 1, "id": 1}, {"label": 2, "id": 2}]}))
    with pytest.raises(InputError, match=r"lists label ids \[0, 1, 2\] but model"):
        scoring.score_label_images([gt_path], [pred_path], "structure", None, model, "pcseg",
                                   match=False)
    (tmp_path / "p" / "summary.json").write_text(json.dumps(
        {"labels": [{"label": 0, "id": 3}, {"label": 1, "id": 1}]}))
    rows = scoring.score_label_images([gt_path], [pred_path], "structure", None, model,
                                      "pcseg", match=False)
    assert rows[0]["pixel_accuracy"] == pytest.approx(1.0)
