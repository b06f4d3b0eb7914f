"""Tests of pcseg.io.intrinsics: the Intrinsics record and its Open3D JSON file."""

import json

import numpy as np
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
