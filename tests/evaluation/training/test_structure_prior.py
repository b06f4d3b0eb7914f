"""A forest as a prior of the structure mode (pcseg.crf.forest.ForestPrior), end to end."""

from dataclasses import replace

import numpy as np
import pytest

from pcseg import synth
from pcseg.crf.forest import ForestPrior, load_forest, save_forest
from pcseg.errors import InputError
from pcseg.evaluation import training
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.modes import mode_model, with_structure_prior

MERGE = training.read_label_map("synth-to-structure")


@pytest.fixture(scope="module")
def other_room():
    """A second synthetic room (another seed) to train on."""
    sf = next(synth.make_sequence(7, 1, 160, 120))
    return training.LabeledFrame(sf.frame, sf.classes.astype(np.int32), "synth")


@pytest.fixture(scope="module")
def prior_forest(other_room):
    model, _ = training.train_forest([other_room], "synth", MERGE, trees=6, max_depth=8,
                                     pixels_per_frame=3000, structure_prior_weight=2.0,
                                     structure_prior_cap=20.0,
                                     structure_prior_keep_pictures=False)
    return model


def structure_classes(result):
    return result.model.class_prediction(result.labels)


def test_unaries_add_the_forest_term_to_every_label_of_its_class(synth_frame, prior_forest):
    config = LabelConfig()
    mode = mode_model(synth_frame.frame, config, "structure")
    feats = mode.inputs.features
    prior = ForestPrior(mode.model, prior_forest, cap=None)
    assert prior.weight == 2.0 and prior.names == mode.model.names
    base, _ = mode.model.unaries_and_argmin(feats)
    u, best = prior.unaries_and_argmin(feats)
    p = prior_forest.probabilities(feats)
    v = feats.valid
    assert 2 not in prior_forest.ids                # no ceiling in the training room
    for k, cid in enumerate(mode.model.ids):    # every wall-N gets the forest's wall
        pk = p[..., prior_forest.ids.index(cid)] if cid in prior_forest.ids else 0.0 * base[..., k]
        want = base[..., k] - 2.0 * np.log(np.maximum(pk, 1e-3))
        assert np.allclose(u[..., k][v], want[v], atol=1e-4)
    assert np.array_equal(best[v], u[v].argmin(axis=1)) and (best[~v] == -1).all()
    u0, _ = prior.with_weight(0.0).unaries_and_argmin(feats)
    assert np.array_equal(u0, base)
    # A cap bounds by how much the structure unaries rule a label out (before the prior).
    assert (base[v].max(axis=1) - base[v].min(axis=1) > 8).any()
    uc, _ = prior.with_weight(0.0, 8.0).unaries_and_argmin(feats)
    assert np.allclose(uc[v], np.minimum(base[v], base[v].min(axis=1, keepdims=True) + 8))
    assert np.array_equal(uc[v].argmin(axis=1), base[v].argmin(axis=1))
    refit = prior.refit(feats, best)
    assert isinstance(refit, ForestPrior) and refit.forest is prior_forest
    assert refit.weight == 2.0 and not refit.supervised
    assert refit.walls is mode.model.walls          # the base model's attributes


def test_weight_zero_is_the_structure_mode_and_the_prior_moves_labels(synth_frame,
                                                                       prior_forest):
    config = LabelConfig()
    mode = mode_model(synth_frame.frame, config, "structure")
    plain = label_frame(synth_frame.frame, config, model=mode.model, inputs=mode.inputs)
    prior = ForestPrior(mode.model, prior_forest, cap=None)
    zero = label_frame(synth_frame.frame, config, model=prior.with_weight(0.0),
                       inputs=mode.inputs)
    assert np.array_equal(zero.labels, plain.labels)
    # At the largest weight the labels follow the forest far more than the structure mode.
    heavy = label_frame(synth_frame.frame, config, model=prior.with_weight(100.0),
                        inputs=mode.inputs)
    fp = prior_forest.probabilities(mode.inputs.features)
    forest_cls = np.asarray(prior_forest.ids)[fp.argmax(axis=2)]
    v = heavy.labels >= 0
    agree_heavy = (structure_classes(heavy)[v] == forest_cls[v]).mean()
    agree_plain = (structure_classes(plain)[v] == forest_cls[v]).mean()
    assert agree_heavy > 0.95 and agree_heavy > agree_plain
    # Trained on another room, the combination labels this one well.
    gt = synth_frame.classes
    scored = gt > 0
    acc = (structure_classes(label_frame(synth_frame.frame, config, model=prior,
                                         inputs=mode.inputs))[scored] == gt[scored]).mean()
    assert acc > 0.9


def test_the_weight_is_kept_in_the_file_and_checked(prior_forest, tmp_path, synth_frame):
    path = tmp_path / "prior.npz"
    save_forest(path, prior_forest)
    back = load_forest(path)
    assert back.structure_prior_weight == 2.0 and back.extra["label_kind"] == "structure"
    assert back.settings["structure_prior_cap"] == 20.0
    mode = mode_model(synth_frame.frame, LabelConfig(), "structure", back)
    assert isinstance(mode.model, ForestPrior) and mode.model.weight == 2.0
    assert mode.model.cap == 20.0
    plain, _ = training.train_forest(
        [training.LabeledFrame(synth_frame.frame, synth_frame.classes.astype(np.int32),
                               "synth")], "synth", MERGE, trees=2, max_depth=4,
        pixels_per_frame=1000)
    assert plain.structure_prior_weight is None
    with pytest.raises(InputError, match="only as a structure prior"):
        with_structure_prior(mode.model.base, plain)
    with pytest.raises(InputError, match="structure_prior_weight is -1"):
        type(back)(**{k: getattr(back, k) for k in ("tree_nodes", "children_left",
                                                    "children_right", "feature",
                                                    "threshold", "value")},
                   settings={"structure_prior_weight": -1})


def test_a_prior_needs_structure_labels(synth_frame):
    lf = training.LabeledFrame(synth_frame.frame, synth_frame.classes.astype(np.int32), "synth")
    with pytest.raises(InputError, match="structure_prior_weight is 200"):
        training.train_forest([lf], "synth", trees=2, structure_prior_weight=200)
    nyu = training.LabeledFrame(synth_frame.frame, np.where(synth_frame.classes > 0, 5, 0)
                                .astype(np.int32), "nyu13")
    with pytest.raises(InputError, match="structure_prior_cap is 5"):
        training.train_forest([lf], "synth", MERGE, trees=2, structure_prior_cap=5)
    with pytest.raises(InputError, match="structure labels"):
        training.train_forest([nyu], "nyu13", trees=2, structure_prior_weight=1.0)


def test_a_sequence_carries_the_prior_from_frame_to_frame(prior_forest):
    from pcseg.pipeline import label_sequence
    from pcseg.pipeline.modes import structure_model_maker

    frames = [sf.frame for sf in synth.make_sequence(4, 3, 160, 120)]
    steps = list(label_sequence(frames, LabelConfig(), model=None, read_ahead=False,
                                make_model=structure_model_maker(LabelConfig(), 4,
                                                                 prior=prior_forest)))
    assert len(steps) == 3
    for step in steps:
        m = step.result.model
        assert isinstance(m, ForestPrior) and m.forest is prior_forest and m.cap == 20.0
        assert hasattr(m.base, "track")             # the tracked structure model inside
        assert {"floor", "wall-1"} <= set(step.result.label_counts())


def test_labels_structure_takes_only_a_forest_file(prior_forest, tmp_path):
    from types import SimpleNamespace

    from pcseg.pipeline.options import check_labels_options
    path = tmp_path / "prior.npz"
    save_forest(path, prior_forest)
    check_labels_options(SimpleNamespace(labels="structure", model=str(path), max_walls=4))
    gauss = tmp_path / "g.json"
    gauss.write_text("{}")
    with pytest.raises(InputError, match="exclude each other unless the model is a structure"):
        check_labels_options(SimpleNamespace(labels="structure", model=str(gauss), max_walls=4))


def test_keep_pictures_leaves_the_prior_off_the_picture_rule_pixels(prior_forest, tmp_path):
    # A room with six pictures: the structure mode's picture rule finds some of them.
    sf = next(synth.make_sequence(107, 1, 160, 120, n_pictures=6))
    config = LabelConfig()
    mode = mode_model(sf.frame, config, "structure")
    feats = mode.inputs.features
    prior = ForestPrior(mode.model, prior_forest, cap=None)
    assert not prior.keep_pictures                  # trained with the prior everywhere
    kept = prior.with_weight(8.0, None, True)
    mask = kept.picture_mask(feats)
    gt = MERGE.apply(sf.classes.astype(np.int32))
    assert mask is not None and mask.sum() > 200
    # The mask the base model's fit kept is the one the rule gives when run again.
    again = ForestPrior(replace(mode.model, _cache={}), prior_forest, 8.0, None, True)
    assert np.array_equal(again.picture_mask(feats), mask)
    assert (gt[mask] == 4).mean() > 0.9             # the rule's pixels are mostly other
    base, _ = mode.model.unaries_and_argmin(feats)
    u_all, _ = prior.with_weight(8.0).unaries_and_argmin(feats)
    u_kept, _ = kept.unaries_and_argmin(feats)
    v = feats.valid
    assert np.array_equal(u_kept[mask], base[mask])         # the base model alone there
    assert np.array_equal(u_kept[v & ~mask], u_all[v & ~mask])
    assert not np.allclose(u_all[mask], base[mask])
    # A forest taught that these pixels are wall (as one from frames with few pictures
    # would say): with the prior everywhere they turn wall, kept they stay other.
    wrong = gt.copy()
    wrong[mask] = 3
    liar, _ = training.train_forest([training.LabeledFrame(sf.frame, wrong, "structure")],
                                    "structure", trees=6, max_depth=8, pixels_per_frame=3000,
                                    structure_prior_weight=8.0,
                                    structure_prior_keep_pictures=False)
    lied = ForestPrior(mode.model, liar, cap=None)
    lab_all = structure_classes(label_frame(sf.frame, config, model=lied, inputs=mode.inputs))
    lab_kept = structure_classes(label_frame(sf.frame, config, model=lied.with_weight(
        8.0, None, True), inputs=mode.inputs))
    assert (lab_all[mask] == 3).mean() > 0.1
    assert (lab_kept[mask] == 4).mean() > 0.99
    # A room where the rule finds nothing: no mask, the same unaries.
    plain = mode_model(next(synth.make_sequence(106, 1, 160, 120, n_pictures=6)).frame,
                       config, "structure")
    assert ForestPrior(plain.model, prior_forest, 8.0, None, True).picture_mask(
        plain.inputs.features) is None
    # Stored in the file and checked.
    m, _ = training.train_forest([training.LabeledFrame(sf.frame, sf.classes.astype(np.int32),
                                                        "synth")], "synth", MERGE, trees=2,
                                 max_depth=4, pixels_per_frame=1000, structure_prior_weight=1.0)
    path = tmp_path / "kept.npz"
    save_forest(path, m)
    back = load_forest(path)
    assert back.settings["structure_prior_keep_pictures"] is True
    assert ForestPrior(mode.model, back).keep_pictures
    arrays = {k: getattr(back, k) for k in ("tree_nodes", "children_left", "children_right",
                                            "feature", "threshold", "value")}
    older = type(back)(**arrays, settings={"structure_prior_weight": 1.0})
    assert not ForestPrior(mode.model, older).keep_pictures  # files without the setting
    with pytest.raises(InputError, match="keep_pictures is 'yes'"):
        type(back)(**{k: getattr(back, k) for k in ("tree_nodes", "children_left",
                                                    "children_right", "feature",
                                                    "threshold", "value")},
                   settings={"structure_prior_weight": 1.0,
                             "structure_prior_keep_pictures": "yes"})
    with pytest.raises(InputError, match="without a structure_prior_weight"):
        training.train_forest([training.LabeledFrame(sf.frame, sf.classes.astype(np.int32),
                                                     "synth")], "synth", MERGE, trees=2,
                              structure_prior_keep_pictures=True)
