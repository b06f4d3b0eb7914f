"""Trained model files: names, label kind, features, version (training.model_file)."""

import json

import numpy as np

from pcseg import synth
from pcseg.crf import models
from pcseg.evaluation import training


def test_model_file_has_names_kind_features_version(synth_frame, labeled_synth, tmp_path):
    model, summary = training.train([labeled_synth], "synth", components=2)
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
