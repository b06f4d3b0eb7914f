"""pcseg.structure.tracking: gravity and planes carried by the camera motion, refitted only
when they stop explaining the frame."""

from dataclasses import replace

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.pipeline import LabelConfig, frame_inputs, label_frame
from pcseg.structure import prepare_structure
from pcseg.structure.tracking import (
    TrackedStructureModel,
    explained_cost,
    moved_gravity,
    moved_plane,
    rotation_deg,
    sampled_cost,
    tracked,
)
from pcseg.synth import box_room
from pcseg.temporal import Motion


def _rotation(a, b):
    """The rotation taking the rows of a onto the rows of b (Kabsch)."""
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def _motion(first, second):
    """Camera motion between two views of the box room from the same spot."""
    a = np.vstack([first.up_camera, first.wall_normals_camera])
    b = np.vstack([second.up_camera, second.wall_normals_camera])
    transform = np.eye(4)
    transform[:3, :3] = _rotation(a, b)
    return Motion(transform, "poses", True)


def test_moved_plane_keeps_its_points_on_it():
    rng = np.random.default_rng(0)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    plane = np.concatenate([n, [0.7]])
    # Points of the plane: any point minus its distance along n.
    p = rng.normal(size=(20, 3))
    p -= (p @ n + 0.7)[:, None] * n
    transform = np.eye(4)
    transform[:3, :3] = _rotation(rng.normal(size=(3, 3)), rng.normal(size=(3, 3)))
    transform[:3, 3] = [0.3, -1.0, 2.0]
    moved = moved_plane(plane, transform)
    q = p @ transform[:3, :3].T + transform[:3, 3]
    assert np.abs(q @ moved[:3] + moved[3]).max() < 1e-9
    assert abs(np.linalg.norm(moved[:3]) - 1) < 1e-12


def test_moved_gravity_turns_up_and_says_it_was_tracked():
    g = GravityEstimate(np.array([0.0, -1.0, 0.0]), floor_plane=np.array([0, -1.0, 0, 1.4]),
                        method="floor", ok=True)
    transform = np.eye(4)
    c, s = np.cos(0.2), np.sin(0.2)
    transform[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    moved = moved_gravity(g, transform)
    assert np.allclose(moved.up, transform[:3, :3] @ g.up)
    assert np.allclose(moved.floor_plane[:3], moved.up) and moved.camera_height_m == 1.4
    assert moved.method == "floor (tracked)" and g.method == "floor"
    assert moved_gravity(moved, transform).method == "floor (tracked)"


def test_explained_cost_is_the_mean_least_cost_of_valid_pixels():
    geom = np.array([[[1.0, 3.0], [5.0, 2.0]]], np.float32)
    assert explained_cost(geom, np.array([[True, True]]), step_px=1) == 1.5
    assert explained_cost(geom, np.array([[False, True]]), step_px=1) == 2.0
    assert explained_cost(geom, np.zeros((1, 2), bool), step_px=1) == 0.0
    # The default samples every 4th pixel of every 4th row.
    big = np.ones((8, 8, 2), np.float32)
    big[::4, ::4] = 7.0
    assert explained_cost(big, np.ones((8, 8), bool)) == 7.0


def test_sampled_cost_is_the_explained_cost_of_the_whole_frame():
    from pcseg.structure import geometric_unaries
    room = box_room(width=160, height=120, depth_noise=0.01, seed=2)
    model, _ = prepare_structure(room.frame)
    _, features, _ = frame_inputs(room.frame)
    geom = geometric_unaries(features, model.gravity, model.walls, model.params)
    for step in (1, 3, 4):
        whole = explained_cost(geom, features.valid, step_px=step)
        assert whole > 0
        assert abs(sampled_cost(features, model.gravity, model.walls, model.params, step)
                   - whole) <= 1e-6 * whole


def _first(config):
    first = box_room(yaw_deg=70, width=160, height=120)
    model, _ = prepare_structure(first.frame, config)
    _, features, _ = frame_inputs(first.frame, config)
    result = label_frame(first.frame, config, model=tracked(model, features))
    return first, result


def test_tracked_model_follows_the_camera_without_refitting():
    config = LabelConfig(rounds=1)
    first, result = _first(config)
    model = result.model
    assert isinstance(model, TrackedStructureModel) and model.reference_cost > 0
    second = box_room(yaw_deg=76, width=160, height=120)
    _, features, _ = frame_inputs(second.frame, config)
    moved = model.track(features, _motion(first, second))
    assert moved.refits == 0 and moved.age == 1 and moved.names == model.names
    assert np.degrees(np.arccos(np.clip(moved.gravity.up @ second.up_camera, -1, 1))) < 2
    # The same structure classes as finding gravity and the walls again.
    again = model.for_frame(features)
    ours = label_frame(second.frame, config, model=moved, inputs=None)
    theirs = label_frame(second.frame, config, model=again)
    agree = (moved.structure_class(ours.labels) == again.structure_class(theirs.labels)).mean()
    assert agree > 0.98


def test_tracked_model_refits_once_the_camera_has_turned_far_enough():
    """Two turns of 6 degrees: the first is tracked, the second (12 in all, over the
    default 10) refits, so a wall coming into view gets its plane."""
    config = LabelConfig(rounds=1)
    first, result = _first(config)
    assert result.model.max_turn_deg == 10.0
    views = [box_room(yaw_deg=yaw, width=160, height=120) for yaw in (76, 82)]
    model, previous = result.model, first
    for view, refits in zip(views, (0, 1)):
        _, features, _ = frame_inputs(view.frame, config)
        motion = _motion(previous, view)
        assert abs(rotation_deg(motion.transform) - 6.0) < 0.5
        model, previous = model.track(features, motion), view
        assert model.refits == refits
    assert model.turned_deg == 0.0 and model.age == 0
    # A dense capture's small turns do not count.
    small = box_room(yaw_deg=71, width=160, height=120)
    _, features1, _ = frame_inputs(small.frame, config)
    assert result.model.track(features1, _motion(first, small)).turned_deg == 0.0
    # Without the turn test the same second frame is tracked.
    _, features, _ = frame_inputs(views[1].frame, config)
    loose = replace(result.model, max_turn_deg=1e9).track(
        frame_inputs(views[0].frame, config)[1], _motion(first, views[0]))
    assert loose.track(features, _motion(views[0], views[1])).refits == 0


def test_tracked_model_refits_without_motion_or_when_the_motion_is_wrong():
    config = LabelConfig(rounds=1)
    first, result = _first(config)
    second = box_room(yaw_deg=76, width=160, height=120)
    _, features, _ = frame_inputs(second.frame, config)
    assert result.model.track(features, None).refits == 1
    assert result.model.track(features, Motion(np.eye(4), "identity", False)).refits == 1
    wrong = _motion(first, second).transform.copy()
    wrong[:3, 3] = [0.0, 0.8, 0.0]          # the floor 80 cm off
    refit = result.model.track(features, Motion(wrong, "poses", True))
    assert refit.refits == 1 and refit.age == 0
    assert isinstance(refit, TrackedStructureModel)
