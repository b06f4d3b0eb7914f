"""Fitting forests from labeled frames (pcseg.evaluation.training.forest_fit)."""

import numpy as np
import pytest

from pcseg.crf.forest import ForestModel, load_label_model
from pcseg.errors import InputError
from pcseg.evaluation import training
from pcseg.pipeline import LabelConfig, label_frame


def test_train_forest_labels_its_frame_back(synth_frame, labeled_synth, tmp_path):
    model, summary = training.train_forest([labeled_synth], "synth", trees=8, max_depth=10,
                                           pixels_per_frame=4000)
    assert isinstance(model, ForestModel) and model.supervised
    assert model.names == [training.SYNTH_NAMES[i] for i in model.ids]
    assert summary.frames == [labeled_synth.name]
    assert summary.settings["used_features"] == list(training.DEFAULT_FEATURES)
    used = {model.feature_names[i] for i in model.feature[model.children_left >= 0]}
    assert used <= set(training.DEFAULT_FEATURES) and "height_m" in used
    path = tmp_path / "m.npz"
    training.save_trained_model(path, model, "synth", summary)
    loaded = load_label_model(path)                # what pcseg label --model does
    assert training.model_label_kind(path) == "synth"
    assert loaded.extra["training"]["frames"] == [labeled_synth.name]
    result = label_frame(synth_frame.frame, LabelConfig(), model=loaded)
    ids = training.class_ids(result.labels, loaded)
    gt = synth_frame.classes
    scored = (gt > 0) & (ids >= 0)
    assert scored.mean() > 0.8
    assert (ids[scored] == gt[scored]).mean() >= 0.9


def test_merge_and_bad_settings(labeled_synth):
    merge = training.read_label_map("synth-to-structure")
    model, _ = training.train_forest([labeled_synth], "synth", merge, trees=2, max_depth=4,
                                     pixels_per_frame=1000, forest_kind="random")
    assert model.extra["label_kind"] == "structure"
    with pytest.raises(InputError, match="unknown forest kind"):
        training.train_forest([labeled_synth], "synth", forest_kind="boosted")
    with pytest.raises(InputError, match="features"):
        training.train_forest([labeled_synth], "synth", features=("L", "colourfulness"))
    with pytest.raises(InputError, match="trees is 0"):
        training.train_forest([labeled_synth], "synth", trees=0)
    with pytest.raises(InputError, match="no training frames"):
        training.train_forest([], "synth")


def test_rare_classes_are_left_out(labeled_synth):
    lf = training.LabeledFrame(labeled_synth.frame, labeled_synth.labels.copy(), "synth")
    lf.labels[lf.labels == 2] = 4                   # no ceiling
    lf.labels[np.nonzero(lf.labels == 4)[0][:3], np.nonzero(lf.labels == 4)[1][:3]] = 2
    model, summary = training.train_forest([lf], "synth", trees=2, max_depth=4,
                                           pixels_per_frame=20000, min_pixels=50)
    assert 2 not in model.ids and summary.skipped == ["ceiling"]


def test_layout_features_are_the_same_at_training_and_at_labeling(synth_frame, labeled_synth,
                                                                  tmp_path):
    from pcseg.crf.features.geometry import GEOMETRY_FEATURES, STRUCTURE_FEATURES
    from pcseg.pipeline.frame import frame_inputs

    model, summary = training.train_forest([labeled_synth], "synth", trees=8, max_depth=10,
                                           pixels_per_frame=4000,
                                           features=training.LAYOUT_FEATURES)
    used = {model.feature_names[i] for i in model.feature[model.children_left >= 0]}
    assert used & set(STRUCTURE_FEATURES) and model.uses_structure and model.version == 2
    # The samples the trees were fitted on are the channels the labeling computes.
    x_train, y, _ = training.frame_samples(labeled_synth, 10 ** 6, np.random.default_rng(0),
                                           structure=True)
    inputs = frame_inputs(synth_frame.frame, LabelConfig())
    x_label = model.pixel_features(inputs.features)
    m = inputs.features.valid & (labeled_synth.labels > 0)
    assert np.array_equal(x_label[m], x_train)
    s = [GEOMETRY_FEATURES.index(f) for f in STRUCTURE_FEATURES]
    floor = x_train[y == 1][:, s[0]]
    assert np.median(floor) < 0 < np.median(x_train[y == 4][:, s[0]])   # floor evidence
    path = tmp_path / "layout.npz"
    training.save_trained_model(path, model, "synth", summary)
    result = label_frame(synth_frame.frame, LabelConfig(), model=load_label_model(path))
    ids = training.class_ids(result.labels, model)
    gt = synth_frame.classes
    scored = (gt > 0) & (ids >= 0)
    assert (ids[scored] == gt[scored]).mean() >= 0.9
