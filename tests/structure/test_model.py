"""pcseg.structure.model: the label-model protocol, colour refits, and the model carried
along a sequence."""

import numpy as np

from pcseg.pipeline import LabelConfig, frame_inputs, label_frame
from pcseg.structure import StructureModel, prepare_structure
from pcseg.synth import FLOOR, box_room


def test_model_protocol_and_refit_keeps_geometry():
    room = box_room(width=160, height=120)
    model, gravity = prepare_structure(room.frame)
    assert isinstance(model, StructureModel) and model.supervised is False
    assert model.n_labels == len(model.names) == len(model.ids) == 3 + len(model.walls)
    _, features, _ = frame_inputs(room.frame)
    u = model.unaries(features)
    assert u.shape == (120, 160, model.n_labels) and u.dtype == np.float32
    assert np.isfinite(u).all()
    labels = np.where(features.valid, u.argmin(axis=2), -1)
    refit = model.refit(features, labels)
    assert isinstance(refit, StructureModel) and refit.walls is model.walls
    assert refit.gravity is gravity
    assert np.array_equal(refit.geometric_unaries(features), model.geometric_unaries(features))
    floor = room.classes == FLOOR
    # The floor's colour Gaussian follows the floor's (brown) pixels.
    assert np.abs(refit.color_mean[0] - features.lab[floor & features.valid].mean(0)).max() < 3
    # Class ids for the scorers: the model's ids on labeled pixels, -1 on the others.
    pred = model.class_prediction(labels)
    assert pred.dtype == np.int32
    assert np.array_equal(pred[labels < 0], np.full(int((labels < 0).sum()), -1))
    assert np.array_equal(pred[labels >= 0], np.asarray(model.ids)[labels[labels >= 0]])


def test_sequence_keeps_wall_names_and_label_indices(wall_purity):
    config = LabelConfig(rounds=1)
    first = box_room(yaw_deg=70, width=160, height=120)
    model, _ = prepare_structure(first.frame, config)
    result = label_frame(first.frame, config, model=model)
    before = wall_purity(first, result)
    names = list(result.model.names)
    for yaw in (76, 82, 88, 94):            # panning right, 6 degrees a frame
        room = box_room(yaw_deg=yaw, roll_deg=2, width=160, height=120)
        _, features, _ = frame_inputs(room.frame, config)
        model = result.model.for_frame(features)
        assert model.names[:len(names)] == names         # no label renumbered
        result = label_frame(room.frame, config, model=model)
        assert "prior" in model.gravity.method
        names = list(result.model.names)
    after = wall_purity(room, result)
    assert after[2][0] == before[2][0]     # the back wall kept its name all along
    assert after[1][0] not in {n for n, _ in before.values()}  # newly seen wall: new name
    assert after[1][0] != after[2][0]


def test_carried_model_keeps_the_wall_limit_it_started_with():
    """--max-walls holds for a whole sequence: a carried model adds no wall beyond it."""
    config = LabelConfig(rounds=1)
    first = box_room(yaw_deg=70, width=160, height=120)
    model, _ = prepare_structure(first.frame, config, max_walls=1)
    assert len(model.walls) == 1 and model.max_walls == 1
    for yaw in (82, 94, 106):          # new wall directions come into view
        room = box_room(yaw_deg=yaw, width=160, height=120)
        _, features, _ = frame_inputs(room.frame, config)
        model = model.for_frame(features)
        assert len(model.walls) == 1 and model.max_walls == 1
    assert len(model.for_frame(features, max_walls=3).walls) > 1  # unless told otherwise


def test_the_foot_of_a_wall_stays_wall_whatever_its_colour():
    # Synthetic room 4 has a skirting board (white below beige paint): the wall plane fits
    # it, and colour alone must not make it "other" (it is wall in the ground truth).
    from dataclasses import replace

    from pcseg import synth
    from pcseg.structure import FIRST_WALL

    sf = next(iter(synth.make_sequence(4, 1, 320, 240, noise=True)))
    _, features, _ = frame_inputs(sf.frame)
    model, gravity = prepare_structure(sf.frame)
    height = gravity.height_m(features.points)
    foot = (sf.classes == 3) & features.valid & (height > 0.02) & (height < 0.1)
    floor = (sf.classes == FLOOR) & features.valid
    assert foot.sum() > 300
    _, best = model.unaries_and_argmin(features)
    assert (best[foot] >= FIRST_WALL).mean() > 0.9
    assert (best[floor] == 0).mean() > 0.99  # the floor below is not taken by the walls
    old = replace(model, params=replace(model.params, skirting_m=0.0), _cache={})
    _, best = old.unaries_and_argmin(features)
    assert (best[foot] >= FIRST_WALL).mean() < 0.5
