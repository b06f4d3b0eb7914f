"""Poses of a map: layout poses or chained odometry, and their files."""

import numpy as np
import open3d as o3d
import pytest
from scipy.spatial.transform import Rotation

from pcseg.fusion import PoseTracker, write_trajectory_json, write_tum_poses
from pcseg.fusion.trajectory import rotation_quaternion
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
