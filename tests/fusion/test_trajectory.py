"""Poses of a map: layout poses or chained odometry, and their files."""

import functools

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial.transform import Rotation

from pcseg.fusion import PoseTracker, write_trajectory_json, write_tum_poses
from pcseg.fusion.trajectory import level_rotation, rotation_quaternion
from pcseg.io import Frame, Intrinsics


def _pose(angles_deg, t):
    p = np.eye(4)
    p[:3, :3] = Rotation.from_euler("xyz", angles_deg, degrees=True).as_matrix()
    p[:3, 3] = t
    return p


@pytest.mark.parametrize("angles", [(0, 0, 0), (10, -20, 30), (179, 5, -3), (0, 180, 0),
                                    (90, 0, 180)])
def test_quaternion_matches_scipy(angles):
    r = Rotation.from_euler("xyz", angles, degrees=True)
    q = rotation_quaternion(r.as_matrix())
    ref = r.as_quat()
    ref = -ref if ref[3] < 0 else ref
    assert np.allclose(q, ref, atol=1e-9) or np.allclose(q, -ref, atol=1e-9)


def _frame(pose, name="f"):
    intr = Intrinsics(32, 24, 30.0, 30.0, 16.0, 12.0)
    return Frame(np.zeros((24, 32, 3), np.uint8), np.full((24, 32), 2.0, np.float32), intr,
                 pose=pose, name=name)


def test_layout_poses_are_used_and_a_frame_without_one_is_skipped():
    tracker = PoseTracker()
    p0, p2 = _pose((0, 10, 0), (1, 2, 3)), _pose((0, 20, 0), (1, 2, 4))
    assert np.allclose(tracker.track(0, _frame(p0))[0], p0)
    pose, reason = tracker.track(1, _frame(None))
    assert pose is None and reason == "no pose"
    bad = p2.copy()
    bad[0, 0] = np.nan
    assert tracker.track(2, _frame(bad))[0] is None
    assert np.allclose(tracker.track(3, _frame(p2))[0], p2)
    assert tracker.source == "poses"


def test_without_poses_the_first_camera_is_the_world():
    tracker = PoseTracker(use_poses=False)
    pose, _ = tracker.track(0, _frame(_pose((0, 10, 0), (1, 2, 3))))
    assert np.allclose(pose, np.eye(4)) and tracker.source == "odometry"


def test_files_read_back(tmp_path):
    poses = [_pose((0, 0, 0), (0, 0, 1.5)), _pose((5, -10, 20), (0.5, 0.2, 1.4))]
    intr = Intrinsics(640, 480, 585.0, 585.0, 320.0, 240.0)
    write_trajectory_json(tmp_path / "trajectory.json", intr, poses)
    traj = o3d.io.read_pinhole_camera_trajectory(str(tmp_path / "trajectory.json"))
    for cam, p in zip(traj.parameters, poses):
        assert np.allclose(np.linalg.inv(cam.extrinsic), p, atol=1e-9)
        assert cam.intrinsic.width == 640
    write_tum_poses(tmp_path / "poses.txt", [0.0, 0.033], poses)
    rows = np.loadtxt(tmp_path / "poses.txt")
    assert rows.shape == (2, 8)
    for row, p in zip(rows, poses):
        assert np.allclose(row[1:4], p[:3, 3], atol=1e-6)
        assert np.allclose(Rotation.from_quat(row[4:]).as_matrix(), p[:3, :3], atol=1e-5)


def test_failed_odometry_skips_the_frame_and_the_next_is_tracked_against_the_last_good():
    tracker = PoseTracker(use_poses=False)
    rng = np.random.default_rng(0)
    intr = Intrinsics(64, 48, 60.0, 60.0, 32.0, 24.0)
    color = rng.integers(0, 255, (48, 64, 3)).astype(np.uint8)
    depth = np.full((48, 64), 2.0, np.float32) + rng.uniform(0, 0.2, (48, 64)).astype(
        np.float32)
    good = Frame(color, depth, intr, name="good")
    empty = Frame(color, np.zeros((48, 64), np.float32), intr, name="empty")
    assert tracker.track(0, good)[0] is not None
    pose, reason = tracker.track(1, empty)
    assert pose is None and reason.startswith("odometry failed")
    pose, _ = tracker.track(2, good)
    assert pose is not None and np.allclose(pose, np.eye(4), atol=1e-3)


@pytest.mark.parametrize("fraction", [1.0, 0.5, 0.0])
def test_level_rotation_turns_one_direction_towards_the_other_about_their_normal(fraction):
    a = np.array([0.1, -1.0, 0.2])
    b = np.array([0.0, -1.0, 0.0])
    turn, angle = level_rotation(a, b, fraction)
    full = np.degrees(np.arccos(a @ b / np.linalg.norm(a)))
    assert angle == pytest.approx(full, abs=1e-9)
    assert np.allclose(turn.T @ turn, np.eye(3), atol=1e-12) and np.linalg.det(turn) > 0
    moved = turn @ (a / np.linalg.norm(a))
    assert np.degrees(np.arccos(np.clip(moved @ b, -1, 1))) == pytest.approx(
        (1 - fraction) * full, abs=1e-6)
    axis = np.cross(a, b)
    assert np.allclose(turn @ axis, axis, atol=1e-12)  # no turn about up: yaw is kept


def _tilt_errors(poses, truth, up0):
    """Angle (degrees) between each estimated and true camera's view of frame 0's up."""
    rel0 = np.linalg.inv(truth[0])
    out = []
    for p, q in zip(poses, truth):
        a, b = p[:3, :3].T @ up0, (rel0 @ q)[:3, :3].T @ up0
        out.append(np.degrees(np.arccos(np.clip(a @ b, -1, 1))))
    return np.array(out)


@functools.lru_cache(maxsize=1)
def _drift_capture():
    """24 noisy synthetic frames (160x120, floor in view) and their true poses."""
    from pcseg import synth
    frames = list(synth.make_sequence(3, 24, width=160, height=120, noise=True,
                                      shape="rect"))
    return frames, [f.frame.pose for f in frames]


def test_levelling_stops_the_roll_drift_of_chained_odometry():
    """Odometry that rolls 0.3 degrees too far each frame (simulated on a synthetic
    capture, its true motion composed with the error) drifts about 6 degrees in 24 frames; the
    frames' own up (floor in view) keeps the levelled chain within about two degrees."""
    from pcseg.cloud.organized import organized_cloud
    from pcseg.temporal import Motion

    frames, truth = _drift_capture()
    err = _pose((0, 0, 0.3), (0, 0, 0))
    runs = {}
    for gain in (0.0, 0.5):
        tracker = PoseTracker(use_poses=False, level_gain=gain, keyframe_every=1)
        poses = []
        for i, f in enumerate(frames):
            motion = None if i == 0 else Motion(
                err @ np.linalg.inv(truth[i]) @ truth[i - 1], "odometry", True)
            cloud = organized_cloud(f.frame.depth_m, f.frame.intrinsics)
            pose, reason = tracker.track(i, f.frame, motion, cloud)
            assert pose is not None, reason
            poses.append(pose)
        runs[gain] = (_tilt_errors(poses, truth, frames[0].up_camera), tracker)
    drifted, _ = runs[0.0]
    levelled, tracker = runs[0.5]
    assert drifted[-1] > 5.0
    assert tracker.levelled >= 5 and tracker.world_up is not None
    assert levelled[8:].max() < 2.5, levelled.round(2)
    # Translations of the chain are the odometry's; levelling turns them only by the
    # levelled rotations, so the camera path stays close to the truth.
    assert np.linalg.norm(poses[-1][:3, 3] - (np.linalg.inv(truth[0]) @ truth[-1])[:3, 3]) < 0.1


def test_layout_poses_are_never_levelled():
    from pcseg import synth
    from pcseg.cloud.organized import organized_cloud
    frames = list(synth.make_sequence(5, 3, width=96, height=72, noise=True))
    tracker = PoseTracker(level_gain=1.0, level_every=1)
    for i, f in enumerate(frames):
        pose, _ = tracker.track(i, f.frame, None, organized_cloud(f.frame.depth_m,
                                                                   f.frame.intrinsics))
        assert np.array_equal(pose, f.frame.pose)
    assert tracker.source == "poses" and tracker.levelled == 0


@pytest.mark.parametrize("options", [{"level_gain": 1.5}, {"level_gain": -0.1},
                                     {"level_every": 0}, {"level_max_deg": 0.0}])
def test_bad_levelling_options_are_refused(options):
    from pcseg.errors import InputError
    with pytest.raises(InputError):
        PoseTracker(**options)


def test_keyframe_odometry_stops_the_drift_of_the_chain():
    """The same drifting frame-to-frame motions (0.3 degrees of roll a frame), refined by
    real odometry against a keyframe every 8 frames: the error no longer adds up."""
    from pcseg.temporal import Motion

    frames, truth = _drift_capture()
    err = _pose((0, 0, 0.3), (0, 0, 0))
    tracker = PoseTracker(use_poses=False, level_gain=0.0, keyframe_every=8)
    poses = []
    for i, f in enumerate(frames):
        motion = None if i == 0 else Motion(
            err @ np.linalg.inv(truth[i]) @ truth[i - 1], "odometry", True)
        pose, reason = tracker.track(i, f.frame, motion)
        assert pose is not None, reason
        poses.append(pose)
    tilt = _tilt_errors(poses, truth, frames[0].up_camera)
    assert tracker.keyframe_refined >= 15
    assert tilt.max() < 1.5, tilt.round(2)  # the chain alone ends 5.8 degrees off
    rel0 = np.linalg.inv(truth[0])
    positions = np.array([(rel0 @ q)[:3, 3] for q in truth])
    assert np.abs(np.array([p[:3, 3] for p in poses]) - positions).max() < 0.05


def test_keyframe_odometry_recovers_a_known_motion_from_a_guess():
    from pcseg.fusion.trajectory import keyframe_odometry
    frames, truth = _drift_capture()
    key, frame = frames[0].frame, frames[6].frame
    true = np.linalg.inv(truth[6]) @ truth[0]
    guess = _pose((0, 0, 1.5), (0.02, 0, 0)) @ true
    t = keyframe_odometry(key, frame, guess)
    assert t is not None
    d = np.linalg.inv(t) @ true
    assert np.degrees(np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))) < 0.5
    assert np.linalg.norm(d[:3, 3]) < 0.02
    small = Frame(key.color[:60, :80], key.depth_m[:60, :80], key.intrinsics, name="small")
    assert keyframe_odometry(small, frame, guess) is None
