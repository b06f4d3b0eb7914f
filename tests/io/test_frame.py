import json

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io.frames import Intrinsics, load_frame, read_color, read_depth, read_intrinsics

from tests.helpers import NYU


def test_nyu_frame_reads_in_metres(nyu_frame):
    f = nyu_frame
    assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
    assert f.depth_m.dtype == np.float32
    d = f.depth_m[f.depth_m > 0]
    assert 1.0 < np.median(d) < 5.0          # a room, 0.1 mm units / 10000
    assert f.intrinsics.fx == pytest.approx(518.8579)


def test_depth_formats_agree(tmp_path):
    raw = cv2.imread(str(NYU / "depth_filled.png"), cv2.IMREAD_UNCHANGED)
    d_png = read_depth(NYU / "depth_filled.png", depth_scale=10000)
    np.save(tmp_path / "d.npy", raw.astype(np.float32) / 10000)
    d_npy = read_depth(tmp_path / "d.npy", depth_scale=1.0)
    cv2.imwrite(str(tmp_path / "d.pgm"), raw)
    d_pgm = read_depth(tmp_path / "d.pgm", depth_scale=10000)
    np.testing.assert_allclose(d_png, d_npy, atol=1e-6)
    np.testing.assert_array_equal(d_png, d_pgm)
    swapped = raw.byteswap()
    cv2.imwrite(str(tmp_path / "le.pgm"), swapped)
    np.testing.assert_array_equal(read_depth(tmp_path / "le.pgm", 10000, byteswap=True), d_png)


def test_color_formats(tmp_path):
    c = read_color(NYU / "rgb.png")
    cv2.imwrite(str(tmp_path / "c.ppm"), cv2.cvtColor(c, cv2.COLOR_RGB2BGR))
    np.testing.assert_array_equal(read_color(tmp_path / "c.ppm"), c)
    cv2.imwrite(str(tmp_path / "g.png"), c[:, :, 0])
    assert read_color(tmp_path / "g.png").shape == (480, 640, 3)


def test_intrinsics_json_round_trip(tmp_path):
    intr = Intrinsics(640, 480, 500.0, 501.0, 320.0, 240.0)
    (tmp_path / "i.json").write_text(json.dumps(intr.to_json()))
    assert read_intrinsics(tmp_path / "i.json") == intr
    half = intr.scaled(320, 240)
    assert half.fx == pytest.approx(250.0) and half.cx == pytest.approx(159.75)


def _write(tmp_path, name, array):
    path = tmp_path / name
    if name.endswith(".npy"):
        np.save(path, array)
    else:
        cv2.imwrite(str(path), array)
    return path


def _write_bytes(tmp_path, name, data):
    (tmp_path / name).write_bytes(data)
    return tmp_path / name


@pytest.mark.parametrize("make,message", [
    (lambda p: p / "missing.png", "does not exist"),
    (lambda p: _write(p, "d8.png", np.full((480, 640), 9, np.uint8)), "8-bit"),
    (lambda p: _write(p, "zero.png", np.zeros((480, 640), np.uint16)), "no valid pixel"),
    (lambda p: _write(p, "nan.npy", np.full((480, 640), np.nan, np.float32)), "NaN"),
    (lambda p: _write(p, "neg.npy", -np.ones((480, 640), np.float32)), "negative"),
    (lambda p: _write(p, "small.png", np.full((424, 512), 2000, np.uint16)), "512x424 but color"),
    (lambda p: _write_bytes(p, "junk.png", b"not a png at all"), "decoded"),
    (lambda p: _write_bytes(p, "d.txt", b"1"), "suffix"),
    (lambda p: _write_bytes(p, "trunc.png", (NYU / "depth_filled.png").read_bytes()[:5000]),
     "decoded"),
])
def test_bad_depth_rejected(tmp_path, make, message):
    depth = make(tmp_path)
    with pytest.raises(InputError, match=message):
        load_frame(NYU / "rgb.png", depth, NYU / "intrinsics.json", depth_scale=1000)


@pytest.mark.parametrize("fx,fy,message", [(0, 500, "fx is 0"), (-3, 500, "positive"),
                                           (500, 0, "fy is 0"), (float("nan"), 500, "finite")])
def test_bad_focal_lengths(fx, fy, message):
    with pytest.raises(InputError, match=message):
        Intrinsics(640, 480, fx, fy, 320, 240)


def test_bad_intrinsics_files(tmp_path):
    (tmp_path / "a.json").write_text("{nope")
    with pytest.raises(InputError, match="PinholeCameraIntrinsic"):
        read_intrinsics(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"width": 320, "height": 200,
                                                 "intrinsic_matrix": [1] * 9}))
    with pytest.raises(InputError, match="aspect ratio"):
        load_frame(NYU / "rgb.png", NYU / "depth_filled.png", tmp_path / "b.json", 10000)


@pytest.mark.parametrize("bad", [2 ** 64 * 1.0, "1", None, True, float("inf")])
def test_intrinsics_reject_non_numbers(bad):
    if isinstance(bad, float) and np.isfinite(bad):
        assert Intrinsics(640, 480, 525.0, 525.0, 319.5, bad).cy == bad  # big but finite
        return
    with pytest.raises(InputError, match="cy is"):
        Intrinsics(640, 480, 525.0, 525.0, 319.5, bad)


@pytest.mark.parametrize("data", [{"width": 640, "height": 480, "intrinsic_matrix": "123456789"},
                                  {"width": True, "height": 480, "intrinsic_matrix": [1] * 9},
                                  {"width": 640.5, "height": 480, "intrinsic_matrix": [1] * 9}])
def test_intrinsics_json_must_hold_numbers(tmp_path, data):
    (tmp_path / "i.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="PinholeCameraIntrinsic"):
        read_intrinsics(tmp_path / "i.json")
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="not a regular file"):
        read_intrinsics(tmp_path / "d")
