"""Tests of pcseg.datasets on the shipped samples and on small files made here."""

import logging
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import pcseg.io.datasets as ds
from pcseg.io.datasets import (FORMATS, associate_timestamps, detect_format, list_formats,
                            open_sequence, quaternion_pose, read_redwood_log, sunrgbd_depth_mm)
from pcseg.errors import InputError
from pcseg.io.frames import Intrinsics

from tests.helpers import SAMPLES

# folder, format, frames, (fx, fy, cx, cy), poses given
CASES = [
    ("sevenscenes_3", "sevenscenes", 3, (585.0, 585.0, 320.0, 240.0), True),
    ("tum_pair", "tum", 2, (520.9, 521.0, 325.1, 249.7), False),
    ("redwood_3", "redwood", 3, (525.0, 525.0, 319.5, 239.5), True),
    ("icl_nuim_2", "icl_nuim", 2, (481.2, -480.0, 319.5, 239.5), True),
    ("nyu_raw", "nyu_raw", 1, ds.NYU_DEPTH, False),
    ("nyu_sync", "nyu_sync", 3, ds.NYU_RGB, False),
    ("slambook_pgm_2", "slambook_pgm", 2, (518.0, 519.0, 325.5, 253.5), True),
]


def assert_rigid(pose):
    assert pose.shape == (4, 4) and pose.dtype == np.float64
    r = pose[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-3)  # 7-Scenes: ~1e-4
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])


def write_png16(path, array):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.asarray(array, dtype=np.uint16))


def write_color(path, h=6, w=8, value=100):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.full((h, w, 3), value, np.uint8))


@pytest.mark.parametrize("folder,fmt,count,intr,posed", CASES, ids=[c[0] for c in CASES])
def test_sample_reader(folder, fmt, count, intr, posed):
    path = SAMPLES / folder
    assert FORMATS[fmt].detect(path)
    assert detect_format(path) == fmt
    seq = open_sequence(path)
    assert (seq.format, seq.name, len(seq)) == (fmt, folder, count)
    frames = list(seq)
    assert len(frames) == count and seq.skipped == []
    for f in frames:
        assert f.color.dtype == np.uint8 and f.color.shape == (480, 640, 3)
        assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (480, 640)
        valid = f.depth_m[f.depth_m > 0]
        assert valid.size > 0.5 * f.depth_m.size
        assert 0.3 < float(np.median(valid)) < 10.0
        assert float(valid.max()) <= 10.0
        k = f.intrinsics
        assert (k.width, k.height) == (640, 480)
        np.testing.assert_allclose((k.fx, k.fy, k.cx, k.cy), intr, rtol=1e-6)
        assert isinstance(k.fx, float)
        if posed:
            assert_rigid(f.pose)
        else:
            assert f.pose is None
    assert seq.intrinsics == frames[0].intrinsics
    if posed:  # consecutive frames move, but by less than a couple of metres
        step = np.linalg.norm(frames[1].pose[:3, 3] - frames[0].pose[:3, 3])
        assert 0.0 < step < 2.0


def test_sample_specifics():
    seq = open_sequence(SAMPLES / "sevenscenes_3")
    assert not seq.registered and seq.names[0] == "frame-000000"
    pose = seq[0].pose
    assert pose[0, 3] == pytest.approx(-0.34045634)  # frame-000000.pose.txt, row 1 col 4
    nyu = open_sequence(SAMPLES / "nyu_raw")[0]
    # Kinect disparity -> metres; NYU toolbox: 351.3 / (1092.5 - d), 2047 missing.
    raw = ds.swap_bytes(ds.read_depth_raw(SAMPLES / "nyu_raw" / "NYU_depth.pgm"))
    i, j = np.argwhere(raw < 2047)[0]
    assert nyu.depth_m[i, j] == pytest.approx(351.3 / (1092.5 - raw[i, j]), rel=1e-5)
    assert (nyu.depth_m[raw == 2047] == 0).all() and not nyu.meta["registered"]
    slam = open_sequence(SAMPLES / "slambook_pgm_2")[0]
    raw = ds.read_depth_raw(SAMPLES / "slambook_pgm_2" / "depth" / "1.pgm")
    np.testing.assert_allclose(slam.depth_m[raw > 0], raw[raw > 0] / 1000.0, rtol=1e-6)


def test_format_overrides_and_choices():
    # The ICL sample also passes the generic Redwood test; the override reads it as mm.
    seq = open_sequence(SAMPLES / "icl_nuim_2", format="redwood", depth_max_m=100.0)
    icl = open_sequence(SAMPLES / "icl_nuim_2")
    np.testing.assert_allclose(seq[0].depth_m, icl[0].depth_m * 5, rtol=1e-5)
    with pytest.raises(InputError, match="valid choices: auto, tum, sevenscenes"):
        open_sequence(SAMPLES / "tum_pair", format="kinect")
    with pytest.raises(InputError, match="unknown option 'max_dt_ss'.*valid options: max_dt_s, camera"):
        open_sequence(SAMPLES / "tum_pair", max_dt_ss=0.1)
    seq = open_sequence(SAMPLES / "tum_pair", intrinsics=(500.0, 501.0, 320.0, 240.0))
    assert (seq[0].intrinsics.fx, seq[0].intrinsics.fy) == (500.0, 501.0)
    names = [n for n, _ in list_formats()]
    assert names == list(FORMATS) and "sunrgbd" in names and "folders" in names


def test_no_layout_error_lists_every_format(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    write_color(tmp_path / "photo.png")
    with pytest.raises(InputError) as exc:
        open_sequence(tmp_path)
    msg = str(exc.value)
    assert "matches no known RGB-D layout" in msg and "notes.txt" in msg and "photo.png" in msg
    for name, cls in FORMATS.items():
        assert f"{name}: {cls.description}" in msg
    with pytest.raises(InputError, match="does not exist"):
        open_sequence(tmp_path / "missing")
    with pytest.raises(InputError, match="expected a folder"):
        open_sequence(tmp_path / "notes.txt")


def test_corrupt_and_missing_frames_are_skipped(tmp_path, caplog):
    seq_dir = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", seq_dir)
    depth = seq_dir / "frame-000001.depth.png"
    data = depth.read_bytes()
    depth.chmod(0o644)
    depth.write_bytes(data[: len(data) // 2])
    seq = open_sequence(seq_dir)
    with caplog.at_level(logging.WARNING, logger="pcseg.io.datasets"):
        names = [f.name for f in seq]
    assert names == ["frame-000000", "frame-000002"]
    assert len(seq.skipped) == 1 and seq.skipped[0][0] == "frame-000001"
    assert "could not be decoded" in seq.skipped[0][1]
    assert "skipping frame frame-000001" in caplog.text
    with pytest.raises(InputError, match="could not be decoded"):
        seq[1]
    # A frame whose colour file is missing is still listed, then skipped when read.
    (seq_dir / "frame-000002.color.jpg").unlink()
    seq = open_sequence(seq_dir)
    assert len(seq) == 3
    assert [f.name for f in seq] == ["frame-000000"]
    assert [n for n, _ in seq.skipped] == ["frame-000001", "frame-000002"]
    assert "does not exist" in seq.skipped[1][1]


def test_frames_are_read_lazily(monkeypatch):
    calls = []
    real = ds.read_color
    monkeypatch.setattr(ds, "read_color", lambda p: calls.append(p) or real(p))
    seq = open_sequence(SAMPLES / "nyu_sync")
    assert calls == []
    it = iter(seq)
    first = next(it)
    assert len(calls) == 1 and first.name == "rgb_00000"
    del first
    assert len(list(it)) == 2 and len(calls) == 3


def make_tum(root, rgb_times, depth_times, gt=None):
    for t in rgb_times:
        write_color(root / "rgb" / f"{t:.6f}.png")
    for t in depth_times:
        write_png16(root / "depth" / f"{t:.6f}.png", np.full((6, 8), 5000))
    (root / "rgb.txt").write_text("# color images\n# file\n# timestamp filename\n" + "".join(
        f"{t:.6f} rgb/{t:.6f}.png\n" for t in rgb_times))
    (root / "depth.txt").write_text("# depth maps\n" + "".join(
        f"{t:.6f} depth/{t:.6f}.png\n" for t in depth_times))
    if gt is not None:
        (root / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n" + "".join(
            f"{t:.4f} {x} 0 0 0 0 0 1\n" for t, x in gt))


def test_tum_association(tmp_path):
    root = tmp_path / "rgbd_dataset_freiburg1_xyz"
    rgb = [10.000, 10.033, 10.066, 10.100]
    depth = [10.005, 10.040, 10.043, 10.300]   # 10.066 and 10.100 have no partner
    make_tum(root, rgb, depth, gt=[(10.001, 1.0), (10.030, 2.0), (10.500, 3.0)])
    assert detect_format(root) == "tum"
    seq = open_sequence(root)
    assert len(seq) == 2
    frames = list(seq)
    assert [f.timestamp for f in frames] == [10.000, 10.033]
    assert [f.meta["depth_timestamp"] for f in frames] == [10.005, 10.040]
    assert frames[0].depth_m[0, 0] == pytest.approx(1.0)  # 5000 units / 5000
    # Intrinsics from the fr1 table (the folder name says freiburg1), rescaled to 8x6.
    k = frames[0].intrinsics
    assert (k.width, k.height) == (8, 6)
    assert k.fx == pytest.approx(517.3 * 8 / 640)
    assert frames[0].pose[0, 3] == 1.0 and frames[1].pose[0, 3] == 2.0
    # A wider window lets 10.066 take the leftover 10.043.
    seq = open_sequence(root, max_dt_s=0.03)
    assert [r.timestamp for r in seq.refs] == [10.000, 10.033, 10.066]
    assert seq.refs[2].meta["depth_timestamp"] == 10.043


def test_tum_timestamps_that_do_not_associate(tmp_path):
    make_tum(tmp_path, [1.0, 1.033], [5.0, 5.033])
    with pytest.raises(InputError, match=r"no rgb.txt timestamp \(span 1.000-1.033 s\) is within "
                                         r"max_dt_s=0.02 s.*span 5.000-5.033 s"):
        open_sequence(tmp_path)
    (tmp_path / "depth.txt").write_text("5.0\n")
    with pytest.raises(InputError, match="line 1 is '5.0'; expected 'timestamp filename'"):
        open_sequence(tmp_path)


def test_associate_timestamps_is_greedy_and_unique():
    pairs = associate_timestamps([0.0, 0.01, 0.5], [0.008, 0.5, 0.9], max_dt_s=0.02)
    # 0.01 is closer to 0.008 than 0.0 is, so it wins; 0.0 is left unpaired.
    assert pairs == [(1, 0), (2, 1)]
    assert associate_timestamps([0.0], [1.0]) == []


def make_sun_frame(folder, depth_mm, name, k="50 0 4\n0 50 3\n0 0 1\n", bfx=None):
    h, w = depth_mm.shape
    write_color(folder / "image" / f"{name}.jpg", h, w)
    mm = depth_mm.astype(np.uint16)
    stored = ((mm << np.uint16(3)) | (mm >> np.uint16(13))).astype(np.uint16)  # rotate left 3
    write_png16(folder / "depth" / f"{name}.png", stored)
    if bfx is not None:
        write_png16(folder / "depth_bfx" / f"{name}.png",
                    ((bfx << np.uint16(3)) | (bfx >> np.uint16(13))).astype(np.uint16))
    (folder / "intrinsics.txt").write_text(k)


def test_sunrgbd_bit_rotation(tmp_path):
    mm = np.array([[0, 1, 500, 1000, 2500, 8191, 8192, 9999]] * 6, dtype=np.uint16)
    # The stored values overflow 16 bits for >= 8192 mm: their top bits wrap to the bottom.
    stored = ((mm << np.uint16(3)) | (mm >> np.uint16(13))).astype(np.uint16)
    assert stored[0, 6] == 1 and stored[0, 7] == ((9999 << 3) & 0xFFFF) | 1
    np.testing.assert_array_equal(sunrgbd_depth_mm(stored), mm)
    root = tmp_path / "NYUdata"
    make_sun_frame(root / "NYU0001", mm, "NYU0001",
                   bfx=np.full((6, 8), 1234, np.uint16))
    make_sun_frame(root / "NYU0002", np.full((12, 16), 3000, np.uint16), "NYU0002",
                   k="100 0 8\n0 100 6\n0 0 1\n")
    (root / "not_a_frame").mkdir()
    assert detect_format(root) == "sunrgbd" and detect_format(root / "NYU0001") == "sunrgbd"
    seq = open_sequence(root)
    assert seq.names == ["NYU0001", "NYU0002"]
    f1, f2 = list(seq)   # sizes may differ between SUN RGB-D frames
    np.testing.assert_allclose(f1.depth_m, mm / 1000.0, rtol=1e-6)
    assert (f1.intrinsics.fx, f1.intrinsics.cx, f1.intrinsics.width) == (50.0, 4.0, 8)
    assert (f2.intrinsics.fx, f2.intrinsics.width) == (100.0, 16)
    filled = open_sequence(root / "NYU0001", depth_variant="filled")[0]
    assert np.all(filled.depth_m == pytest.approx(1.234))


def test_redwood_image_folder_and_log(tmp_path):
    root = tmp_path / "scene"
    shutil.copytree(SAMPLES / "redwood_3", root)
    (root / "color").rename(root / "image")
    (root / "camera_primesense.json").unlink()
    assert detect_format(root) == "redwood"
    seq = open_sequence(root)
    assert len(seq) == 3 and seq.intrinsics.fx == 525.0
    poses = read_redwood_log(SAMPLES / "redwood_3" / "trajectory.log")
    assert sorted(poses) == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(seq[2].pose, poses[2])
    bad = tmp_path / "bad.log"
    bad.write_text("0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n")
    with pytest.raises(InputError, match="4 non-empty lines; expected 5 per frame"):
        open_sequence(root, trajectory=bad)
    bad.write_text("0 0 1\n2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(InputError, match="not a rigid transform"):
        read_redwood_log(bad)


def test_folders_format_and_size_errors(tmp_path):
    for k in range(3):
        write_color(tmp_path / "c" / f"img{k}.png")
        write_png16(tmp_path / "d" / f"img{k}.png", np.full((6, 8), 1500))
    with pytest.raises(InputError, match="needs depth_scale"):
        open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png")
    with pytest.raises(InputError, match="needs intrinsics"):
        open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                      depth_scale=1000)
    intr = Intrinsics(8, 6, 10.0, 10.0, 3.5, 2.5)
    seq = open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                        depth_scale=1000, intrinsics=intr)
    assert [f.depth_m[0, 0] for f in seq] == [1.5, 1.5, 1.5]
    # Frames of different sizes: an error naming the frame and both sizes.
    write_color(tmp_path / "c" / "img1.png", 12, 16)
    write_png16(tmp_path / "d" / "img1.png", np.full((12, 16), 1500))
    seq = open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                        depth_scale=1000, intrinsics=intr)
    with pytest.raises(InputError, match="frame 'img1' of .* is 16x12 but frame 'img0' is 8x6"):
        list(seq)
    # Colour and depth of one frame of different sizes.
    write_png16(tmp_path / "d" / "img1.png", np.full((6, 8), 1500))
    with pytest.raises(InputError, match="is 8x6 but color .* is 16x12"):
        open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                      depth_scale=1000, intrinsics=intr)[1]


def test_quaternion_pose():
    np.testing.assert_allclose(quaternion_pose(1, 2, 3, 0, 0, 0, 1)[:3, 3], [1, 2, 3])
    s = np.sqrt(0.5)
    pose = quaternion_pose(0, 0, 0, 0, 0, s, s)   # 90 degrees about z
    np.testing.assert_allclose(pose[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    with pytest.raises(InputError, match="non-zero quaternion"):
        quaternion_pose(0, 0, 0, 0, 0, 0, 0)
