"""pcseg.synth.sequence: sequences along a trajectory, and their files on disk."""

import math

import cv2
import numpy as np
import pytest

from pcseg import synth
from pcseg.errors import InputError
from pcseg.io import read_color, read_depth, read_depth_raw, read_intrinsics


def test_same_seed_same_sequence_different_seed_different_sequence():
    s1 = list(synth.make_sequence(2, 2, 160, 120))
    s2 = list(synth.make_sequence(2, 2, 160, 120))
    s3 = list(synth.make_sequence(3, 2, 160, 120))
    for x, y in zip(s1, s2):
        assert np.array_equal(x.frame.pose, y.frame.pose)
        assert np.array_equal(x.frame.depth_m, y.frame.depth_m)
        assert np.array_equal(x.instances, y.instances)
    assert not np.allclose(s1[0].frame.pose, s3[0].frame.pose)


def test_sequence_classes_and_smooth_motion():
    frames = list(synth.make_sequence(4, 5, width=160, height=120))
    assert [f.index for f in frames] == list(range(5))
    assert [f.frame.name for f in frames] == [f"{i:06d}" for i in range(5)]
    assert np.allclose(np.diff([f.frame.timestamp for f in frames]), 1 / 30)
    present = set()
    for f in frames:
        assert f.frame.color.shape == (120, 160, 3) and f.frame.color.dtype == np.uint8
        assert f.classes.dtype == np.uint8 and f.instances.dtype == np.int32
        assert f.normals.shape == (120, 160, 3)
        assert f.frame.intrinsics == synth.kinect_intrinsics(160, 120)
        present |= set(np.unique(f.classes).tolist())
    assert {synth.FLOOR, synth.WALL, synth.OTHER} <= present
    for a, b in zip(frames, frames[1:]):
        pa, pb = a.frame.pose, b.frame.pose
        step = np.linalg.norm(pb[:3, 3] - pa[:3, 3])
        rel = pa[:3, :3].T @ pb[:3, :3]
        angle = math.degrees(math.acos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
        assert 1e-4 < step < 0.03, step
        assert 0.01 < angle < 3.0, angle
        assert (a.classes == b.classes).mean() > 0.85
    for f in frames:
        h = f.frame.pose[2, 3]
        assert 1.1 < h < 1.7
        forward = f.frame.pose[:3, 2]
        assert forward[2] < 0  # pitched down


def test_write_sequence_layout_and_round_trip(tmp_path):
    o3d = pytest.importorskip("open3d")
    frames = list(synth.make_sequence(1, 3, width=160, height=120))
    out = tmp_path / "seq"
    assert synth.write_sequence(out, iter(frames)) == 3
    for sub in ("color", "depth", "labels", "instances"):
        assert sorted(p.name for p in (out / sub).iterdir()) == [f"{i:06d}.png" for i in range(3)]
    assert not [p for p in out.rglob(".*")], "temporary files left behind"
    k = read_intrinsics(out / "intrinsics.json")
    assert k == frames[0].frame.intrinsics
    k_o3d = o3d.io.read_pinhole_camera_intrinsic(str(out / "intrinsics.json"))
    assert np.allclose(k_o3d.intrinsic_matrix, k.matrix)
    for i, f in enumerate(frames):
        name = f"{i:06d}.png"
        assert np.array_equal(read_color(out / "color" / name), f.frame.color)
        raw = read_depth_raw(out / "depth" / name)
        assert raw.dtype == np.uint16
        expected = np.round(f.frame.depth_m.astype(np.float64) * 1000).astype(np.uint16)
        assert np.array_equal(raw, expected)
        assert np.allclose(read_depth(out / "depth" / name), f.frame.depth_m, atol=1e-6)
        labels = cv2.imread(str(out / "labels" / name), cv2.IMREAD_UNCHANGED)
        assert labels.dtype == np.uint8 and np.array_equal(labels, f.classes)
        inst = read_depth_raw(out / "instances" / name)
        assert np.array_equal(inst, f.instances)
    traj = o3d.io.read_pinhole_camera_trajectory(str(out / "trajectory.log"))
    assert len(traj.parameters) == 3
    for p, f in zip(traj.parameters, frames):
        assert np.allclose(np.linalg.inv(p.extrinsic), f.frame.pose, atol=1e-8)
    first = (out / "trajectory.log").read_text().splitlines()[0]
    assert first.split() == ["0", "0", "1"]


def test_bad_sequence_input_raises_input_error():
    with pytest.raises(InputError, match="n_frames"):
        synth.make_sequence(0, 0)
    with pytest.raises(InputError, match="no frames"):
        synth.write_sequence("/nonexistent-never-created", [])
