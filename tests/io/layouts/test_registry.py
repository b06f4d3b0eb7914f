"""Tests of pcseg.io.layouts.registry: every shipped sample read by its detected layout."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import FORMATS, detect_format, list_formats, open_sequence
from pcseg.io.layouts import NYU_DEPTH, NYU_RGB
from tests.helpers import SAMPLES

# folder, format, frames, (fx, fy, cx, cy), poses given
CASES = [
    ("sevenscenes_3", "sevenscenes", 3, (585.0, 585.0, 320.0, 240.0), True),
    ("tum_pair", "tum", 2, (520.9, 521.0, 325.1, 249.7), False),
    ("redwood_3", "redwood", 3, (525.0, 525.0, 319.5, 239.5), True),
    ("icl_nuim_2", "icl_nuim", 2, (481.2, -480.0, 319.5, 239.5), True),
    ("nyu_raw", "nyu_raw", 1, NYU_DEPTH, False),
    ("nyu_sync", "nyu_sync", 3, NYU_RGB, False),
    ("slambook_pgm_2", "slambook_pgm", 2, (518.0, 519.0, 325.5, 253.5), True),
]


def assert_rigid(pose):
    assert pose.shape == (4, 4) and pose.dtype == np.float64
    r = pose[:3, :3]
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-3)  # 7-Scenes: ~1e-4
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-3)
    np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])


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


def test_format_overrides_and_choices():
    # The ICL sample also passes the generic Redwood test; the override reads it as mm.
    seq = open_sequence(SAMPLES / "icl_nuim_2", format="redwood", depth_max_m=100.0)
    icl = open_sequence(SAMPLES / "icl_nuim_2")
    np.testing.assert_allclose(seq[0].depth_m, icl[0].depth_m * 5, rtol=1e-5)
    with pytest.raises(InputError, match="valid choices: auto, tum, sevenscenes"):
        open_sequence(SAMPLES / "tum_pair", format="kinect")
    with pytest.raises(InputError,
                       match="unknown option 'max_dt_ss'.*valid options: max_dt_s, camera"):
        open_sequence(SAMPLES / "tum_pair", max_dt_ss=0.1)
    seq = open_sequence(SAMPLES / "tum_pair", intrinsics=(500.0, 501.0, 320.0, 240.0))
    assert (seq[0].intrinsics.fx, seq[0].intrinsics.fy) == (500.0, 501.0)
    names = [n for n, _ in list_formats()]
    assert names == list(FORMATS) and "sunrgbd" in names and "folders" in names


def test_detection_order():
    assert list(FORMATS) == ["tum", "sevenscenes", "nyu_sync", "nyu_raw", "sunrgbd",
                             "slambook_pgm", "icl_nuim", "redwood", "folders"]
    assert all(FORMATS[name].name == name for name in FORMATS)


def test_no_layout_error_lists_every_format(tmp_path, write_color):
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
