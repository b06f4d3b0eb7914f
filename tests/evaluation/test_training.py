"""Training class models, label kinds and maps, and the train / eval applications."""

import csv
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from tests.helpers import ROOT
from tests.helpers import pcseg
from pcseg import synth
from pcseg.crf import models
from pcseg.evaluation import training
from pcseg.errors import InputError
from pcseg.pipeline.frame import LabelConfig, label_frame




@pytest.fixture(scope="module")
def synth_frame():
    """One noisy synthetic frame, 160x120, with exact classes."""
    return next(synth.make_sequence(4, 1, 160, 120))


def labeled(sf):
    return training.LabeledFrame(sf.frame, sf.classes.astype(np.int32), "synth")


# --------------------------------------------------------------------------- training

def test_train_and_label_back_is_accurate(synth_frame, tmp_path):
    model, summary = training.train([labeled(synth_frame)], "synth")
    path = tmp_path / "m.json"
    training.save_trained_model(path, model, "synth", summary)
    loaded = models.load_model(path)          # what pcseg label --model does
    assert loaded.supervised and loaded.n_labels == model.n_labels
    result = label_frame(synth_frame.frame, LabelConfig(), model=loaded)
    ids = training.class_ids(result.labels, loaded)
    gt = synth_frame.classes
    scored = (gt > 0) & (ids >= 0)            # labeled pixels with depth
    assert scored.mean() > 0.8
    assert (ids[scored] == gt[scored]).mean() >= 0.95


def test_model_file_has_names_kind_features_version(synth_frame, tmp_path):
    model, summary = training.train([labeled(synth_frame)], "synth", components=2)
    path = tmp_path / "m.json"
    training.save_trained_model(path, model, "synth", summary)
    data = json.loads(path.read_text())
    assert data["format"] == models.MODEL_FORMAT and data["version"] == models.MODEL_VERSION
    assert data["features"] == models.FEATURES and data["label_kind"] == "synth"
    present = {synth.CLASS_NAMES[c] for c in np.unique(synth_frame.classes) if c}
    assert set(data["training"]["pixels"]) <= present
    assert {c["name"].split("#")[0] for c in data["classes"]} == set(data["training"]["pixels"])
    assert all(c["id"] in (1, 2, 3, 4) for c in data["classes"])
    assert training.model_label_kind(path) == "synth"


def test_one_component_is_the_class_gaussian():
    """With one component, the model is the per-class maximum-likelihood Gaussian."""
    h, w = 40, 60
    color = np.zeros((h, w, 3), np.uint8)
    color[:, :30] = (200, 40, 40)
    color[:, 30:] = (40, 40, 200)
    rng = np.random.default_rng(0)
    color = np.clip(color + rng.normal(0, 6, color.shape), 0, 255).astype(np.uint8)
    depth = np.full((h, w), 2.0, np.float32)
    labels = np.zeros((h, w), np.int32)
    labels[:, :30], labels[:, 30:] = 1, 3
    labels[0] = 0                                       # unlabeled row, left out
    from pcseg.io.frames import Frame, Intrinsics
    frame = Frame(color, depth, Intrinsics(w, h, 50.0, 50.0, w / 2, h / 2))
    lf = training.LabeledFrame(frame, labels, "structure")
    model, summary = training.train([lf], "structure", components=1)
    assert model.names == ["floor", "wall"] and model.ids == [1, 3]
    lab, normals, valid, _ = training.frame_features(frame)
    m = valid & (labels == 1)
    assert np.allclose(model.color_mean[0], lab[m].mean(axis=0), atol=1e-3)
    assert np.allclose(model.color_std[0], np.maximum(lab[m].std(axis=0), models.MIN_COLOR_STD),
                       atol=1e-3)
    assert summary.pixels == {"floor": int(m.sum()), "wall": int((valid & (labels == 3)).sum())}


def test_label_kinds_and_maps():
    assert training.label_kind("nyu13")[12] == "wall"
    assert training.label_kind("nyu40")[22] == "ceiling"
    with pytest.raises(InputError, match="valid choices: nyu13, nyu40, structure, synth"):
        training.label_kind("nyu14")
    m = training.read_label_map("nyu13-to-structure")
    nyu = np.array([[0, 3, 5, 12, 1, 13]])
    assert m.apply(nyu).tolist() == [[0, 2, 1, 3, 4, 4]]
    m40 = training.read_label_map("nyu40-to-nyu13")
    assert m40.apply(np.array([[1, 2, 22, 8, 40]])).tolist() == [[12, 5, 3, 12, 7]]
    with pytest.raises(InputError, match="outside nyu13's 0..13"):
        m.apply(np.array([[14]]))
    with pytest.raises(InputError, match="built-in maps: nyu13-to-structure"):
        training.read_label_map("nyu13-to-nowhere")


def test_label_map_file(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"format": "pcseg-label-map", "version": 1, "from": "nyu13",
                                "to": "structure", "map": {"ceiling": "ceiling", "5": 1,
                                                           "wall": "wall"},
                                "default": "other"}))
    m = training.read_label_map(path)
    assert np.array_equal(m.table, training.read_label_map("nyu13-to-structure").table)
    path.write_text(json.dumps({"format": "pcseg-label-map", "version": 1, "from": "nyu13",
                                "to": "structure", "map": {"sofa": "couch"}}))
    with pytest.raises(InputError, match="unknown structure class 'couch'"):
        training.read_label_map(path)


def test_frame_folder_picks_files(tmp_path):
    for name in ("rgb.png", "depth_raw.png", "depth_filled.png", "label13.png", "label40.png"):
        (tmp_path / name).write_bytes(b"")
    c, d, lab = training.frame_folder_files(tmp_path, "nyu13")
    assert (c.name, d.name, lab.name) == ("rgb.png", "depth_filled.png", "label13.png")
    assert training.frame_folder_files(tmp_path, "nyu40")[2].name == "label40.png"
    with pytest.raises(InputError, match="several label files"):
        training.frame_folder_files(tmp_path, "structure")


# --------------------------------------------------------------------------- CLI

@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_seq")
    synth.write_sequence(out, synth.make_sequence(4, 2, 160, 120))
    return out


def test_train_cli_writes_a_model_label_reads(synth_dir, tmp_path):
    model = tmp_path / "synth.json"
    proc = pcseg("train", synth_dir, "--labels-kind", "synth", "--out", model)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(model.read_text())
    assert data["label_kind"] == "synth" and len(data["training"]["frames"]) == 2
    out = tmp_path / "label"
    proc = pcseg("label", "--color", synth_dir / "color" / "000000.png", "--depth",
                 synth_dir / "depth" / "000000.png", "--intrinsics", synth_dir / "intrinsics.json",
                 "--model", model, "--no-render", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "labels.png").is_file()


def test_train_cli_unknown_label_kind(synth_dir, tmp_path):
    proc = pcseg("train", synth_dir, "--labels-kind", "coco", "--out", tmp_path / "m.json")
    assert proc.returncode == 2
    assert "unknown label kind 'coco'; valid choices: nyu13, nyu40, structure, synth" in proc.stderr
    assert not (tmp_path / "m.json").exists()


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
