"""``pcseg eval`` end to end: scores of given labelings, or of frames it labels itself."""

import csv
import json

import cv2
import numpy as np
import pytest

from pcseg import synth
from pcseg.crf import models
from tests.helpers import pcseg


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_seq")
    synth.write_sequence(out, synth.make_sequence(4, 2, 160, 120))
    return out


def write_png(path, arr):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), arr)
    return path


@pytest.fixture
def made_labels(tmp_path):
    """A structure ground truth and a pcseg-style prediction with known scores."""
    gt = np.zeros((40, 60), np.uint8)
    gt[:20] = 3                      # wall: top half
    gt[20:] = 1                      # floor: bottom half
    gt[:, :5] = 0                    # unlabeled strip
    pred = np.zeros((40, 60), np.uint16)
    pred[:20] = 1 + 2                # label 2 (wall segment), pcseg stores label + 1
    pred[20:] = 1 + 0                # label 0 (floor segment)
    pred[20:25, 30:] = 1 + 2         # 5 x 30 floor pixels predicted as the wall segment
    pred[35:, 50:] = 0               # 5 x 10 pixels without prediction (no depth)
    return (write_png(tmp_path / "gt" / "f1.png", gt),
            write_png(tmp_path / "pred" / "f1.png", pred), gt, pred)


def test_eval_cli_end_to_end(made_labels, tmp_path):
    gt_path, pred_path, gt, pred = made_labels
    out = tmp_path / "ev"
    proc = pcseg("eval", "--gt", gt_path, "--pred", pred_path, "--labels-kind", "structure",
                 "--out", out)
    assert proc.returncode == 0, proc.stderr
    for name in ("eval.csv", "eval.md", "eval.png"):
        assert (out / name).stat().st_size > 0
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert [r["frame"] for r in rows] == ["pred/f1.png", "mean"]
    labelled = 40 * 55
    wrong = 5 * 30 + 5 * 10          # floor as wall, and no prediction
    assert float(rows[0]["pixel_accuracy"]) == pytest.approx((labelled - wrong) / labelled)
    wall_gt, wall_pred_extra = 20 * 55, 5 * 30
    assert float(rows[0]["iou_wall"]) == pytest.approx(wall_gt / (wall_gt + wall_pred_extra))
    floor_gt = 20 * 55
    floor_tp = floor_gt - 5 * 30 - 5 * 10
    assert float(rows[0]["iou_floor"]) == pytest.approx(floor_tp / floor_gt)
    md = (out / "eval.md").read_text()
    assert "| pred/f1.png |" in md and "| floor |" in md
    img = cv2.imread(str(out / "eval.png"))
    assert img is not None and img.shape[1] > 200


def test_eval_cli_size_mismatch(made_labels, tmp_path):
    gt_path, _, _, _ = made_labels
    small = write_png(tmp_path / "small.png", np.ones((20, 30), np.uint16))
    proc = pcseg("eval", "--gt", gt_path, "--pred", small, "--labels-kind", "structure",
                 "--out", tmp_path / "ev")
    assert proc.returncode == 2
    assert "is 30x20 but ground truth" in proc.stderr and "is 60x40" in proc.stderr
    assert not (tmp_path / "ev").exists()


def test_eval_cli_unknown_label_kind(made_labels, tmp_path):
    gt_path, pred_path, _, _ = made_labels
    proc = pcseg("eval", "--gt", gt_path, "--pred", pred_path, "--labels-kind", "ade20k",
                 "--out", tmp_path / "ev")
    assert proc.returncode == 2
    assert "unknown label kind 'ade20k'; valid choices:" in proc.stderr


def test_eval_cli_model_of_another_version(made_labels, tmp_path):
    gt_path, pred_path, _, _ = made_labels
    model = tmp_path / "old.json"
    model.write_text(json.dumps({"format": models.MODEL_FORMAT, "version": 99,
                                 "features": models.FEATURES, "classes": []}))
    proc = pcseg("eval", "--gt", gt_path, "--pred", pred_path, "--labels-kind", "structure",
                 "--model", model, "--out", tmp_path / "ev")
    assert proc.returncode == 2
    assert "has version 99; this pcseg reads version 1" in proc.stderr


def test_eval_cli_labels_and_scores_frames(synth_dir, tmp_path):
    out = tmp_path / "ev"
    proc = pcseg("eval", synth_dir, "--labels-kind", "synth", "--levels", "2", "--out", out)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert len(rows) == 3 and rows[-1]["frame"] == "mean"
    assert all(0.5 < float(r["pixel_accuracy"]) <= 1.0 for r in rows)
    assert len(list((out / "pred").glob("*.png"))) == 2
