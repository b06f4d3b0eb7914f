"""Fitting per-class Gaussians from labeled frames (pcseg.evaluation.training.fit)."""


import numpy as np

from pcseg.crf import models
from pcseg.evaluation import training
from pcseg.io import Frame, Intrinsics
from pcseg.pipeline import LabelConfig, label_frame


def test_train_and_label_back_is_accurate(synth_frame, labeled_synth, tmp_path):
    model, summary = training.train([labeled_synth], "synth")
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
    frame = Frame(color, depth, Intrinsics(w, h, 50.0, 50.0, w / 2, h / 2))
    lf = training.LabeledFrame(frame, labels, "structure")
    model, summary = training.train([lf], "structure", components=1)
    assert model.names == ["floor", "wall"] and model.ids == [1, 3]
    lab, normals, valid, _ = training.lab_and_normals(frame)
    m = valid & (labels == 1)
    assert np.allclose(model.color_mean[0], lab[m].mean(axis=0), atol=1e-3)
    assert np.allclose(model.color_std[0], np.maximum(lab[m].std(axis=0), models.MIN_COLOR_STD),
                       atol=1e-3)
    assert summary.pixels == {"floor": int(m.sum()), "wall": int((valid & (labels == 3)).sum())}
