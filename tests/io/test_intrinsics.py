"""Tests of pcseg.io.intrinsics: the Intrinsics record and its Open3D JSON file."""

import json

import pytest

from pcseg.errors import InputError
from pcseg.io import Intrinsics, read_intrinsics


def test_intrinsics_json_round_trip(tmp_path):
    intr = Intrinsics(640, 480, 500.0, 501.0, 320.0, 240.0)
    (tmp_path / "i.json").write_text(json.dumps(intr.to_json()))
    assert read_intrinsics(tmp_path / "i.json") == intr
    half = intr.scaled(320, 240)
    assert half.fx == pytest.approx(250.0) and half.cx == pytest.approx(159.75)


@pytest.mark.parametrize("fx,fy,message", [(0, 500, "fx is 0"), (-3, 500, "positive"),
                                           (500, 0, "fy is 0"), (float("nan"), 500, "finite")])
def test_bad_focal_lengths(fx, fy, message):
    with pytest.raises(InputError, match=message):
        Intrinsics(640, 480, fx, fy, 320, 240)


def test_bad_intrinsics_file(tmp_path):
    (tmp_path / "a.json").write_text("{nope")
    with pytest.raises(InputError, match="PinholeCameraIntrinsic"):
        read_intrinsics(tmp_path / "a.json")


@pytest.mark.parametrize("bad", [2 ** 64 * 1.0, "1", None, True, float("inf")])
def test_intrinsics_reject_non_numbers(bad):
    with pytest.raises(InputError, match="cy is"):
        Intrinsics(640, 480, 525.0, 525.0, 319.5, bad)


@pytest.mark.parametrize("fx,fy,cx,cy,message", [
    (1e-9, 525, 319.5, 239.5, "field of view of 180 degrees"),
    (10, 10, 319.5, 239.5, "fx is 10 pixels for an image of 640 pixels"),
    (1e9, 1e9, 319.5, 239.5, "field of view"),
    (525, 1e5, 319.5, 239.5, "fy is 100000 pixels for an image of 480"),
    (525, 2500, 319.5, 239.5, r"\|fy\| / fx is 4.76"),
    (525, 525, 1e6, 239.5, "cx is 1e\\+06; expected a principal point in the image"),
    (525, 525, -200, 239.5, "cx is -200"),
    (525, 525, 319.5, 601, "cy is 601"),
])
def test_implausible_intrinsics(fx, fy, cx, cy, message):
    with pytest.raises(InputError, match=message):
        Intrinsics(640, 480, fx, fy, cx, cy)


@pytest.mark.parametrize("fx,fy,cx,cy", [
    (525, 525, 319.5, 239.5),  # Kinect
    (481.2, -480.0, 319.5, 239.5),  # ICL-NUIM's flipped y
    (2000, 2000, 319.5, 239.5),  # a telephoto
    (60, 60, 319.5, 239.5),  # a wide lens, 158 degrees
    (525, 525, -100, 550),  # the principal point a little outside (a crop)
])
def test_plausible_intrinsics_pass(fx, fy, cx, cy):
    intr = Intrinsics(640, 480, fx, fy, cx, cy)
    assert (intr.fx, intr.fy, intr.cx, intr.cy) == (fx, fy, cx, cy)
    small = intr.scaled(80, 60)  # the pyramid's sizes stay plausible
    assert small.fx == pytest.approx(fx / 8)


@pytest.mark.parametrize("matrix,message", [
    ([525, 0, 0, 0, 525, 0, 319.5, 239.5, 0], "bottom row is 0 0 0"),
    ([525, 0, 1, 0, 525, 0, 319.5, 239.5, 1], "bottom row is 1 0 1"),
    ([525, 3, 0, 0, 525, 0, 319.5, 239.5, 1], "K\\[1\\]\\[0\\] is 3"),
    ([1e-9, 0, 0, 0, 525, 0, 319.5, 239.5, 1], "cam.json': intrinsics fx is 1e-09"),
    ([525, 0, 0, 0, 525, 0, 1e6, 239.5, 1], "cx is 1e\\+06"),
])
def test_intrinsics_file_must_be_a_pinhole_matrix(tmp_path, matrix, message):
    (tmp_path / "cam.json").write_text(json.dumps({"width": 640, "height": 480,
                                                   "intrinsic_matrix": matrix}))
    with pytest.raises(InputError, match=message):
        read_intrinsics(tmp_path / "cam.json")


def test_deeply_nested_intrinsics_file_is_one_error(tmp_path):
    (tmp_path / "cam.json").write_text("[" * 100000)
    with pytest.raises(InputError, match="PinholeCameraIntrinsic"):
        read_intrinsics(tmp_path / "cam.json")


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
