"""Tests of pcseg.io.frame: the Frame boundary (float metres only) and load_frame."""

import json

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import MAX_DEPTH_M, Frame, Intrinsics, load_frame
from tests.helpers import NYU


def test_nyu_frame_reads_in_metres(nyu_frame):
    f = nyu_frame
    assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
    assert f.depth_m.dtype == np.float32
    d = f.depth_m[f.depth_m > 0]
    assert 1.0 < np.median(d) < 5.0          # a room, 0.1 mm units / 10000
    assert f.intrinsics.fx == pytest.approx(518.8579)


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


def test_intrinsics_for_another_aspect_ratio(tmp_path):
    (tmp_path / "b.json").write_text(json.dumps({"width": 320, "height": 200,
                                                 "intrinsic_matrix": [300, 0, 0, 0, 300, 0,
                                                                      160, 100, 1]}))
    with pytest.raises(InputError, match="aspect ratio"):
        load_frame(NYU / "rgb.png", NYU / "depth_filled.png", tmp_path / "b.json", 10000)


# --------------------------------------------------------------------------- metres only

def _arrays(depth):
    color = np.zeros(depth.shape + (3,), np.uint8)
    h, w = depth.shape
    return color, depth, Intrinsics(w, h, float(w), float(w), w / 2, h / 2)


@pytest.mark.parametrize("dtype", [np.uint16, np.int32, np.uint8, bool])
def test_frame_rejects_integer_depth(dtype):
    depth = np.full((6, 8), 2000).astype(dtype)
    with pytest.raises(InputError, match=f"depth is {np.dtype(dtype)}; expected float32 metres: "
                                         r"divide by the depth scale \(e.g. depth / 1000 for "
                                         "millimetres\\) or read the file with "
                                         "pcseg.io.read_depth"):
        Frame(*_arrays(depth))


def test_frame_rejects_millimetres_as_float():
    depth = np.full((6, 8), 2.5, np.float32)
    depth[2, 3] = 36000.0                     # raw uint16 millimetres cast to float
    with pytest.raises(InputError, match="depth values reach 36000 m; expected metres "
                                         r"\(no room is deeper than 100 m\): this looks like "
                                         "millimetres.*depth / 1000"):
        Frame(*_arrays(depth))
    raw = cv2.imread(str(NYU / "depth_filled.png"), cv2.IMREAD_UNCHANGED)
    color, _, intr = _arrays(raw)
    with pytest.raises(InputError, match="looks like millimetres"):
        Frame(color, raw.astype(np.float32), intr)


def test_frame_accepts_metres():
    depth = np.full((6, 8), MAX_DEPTH_M, np.float64)   # float64 and the bound itself pass
    depth[0, 0] = 0.0
    depth[0, 1] = np.nan                                # NaN and inf are not the Frame's to judge
    depth[0, 2] = np.inf
    f = Frame(*_arrays(depth), name="far")
    assert f.depth_m is depth and f.shape == (6, 8)
    with pytest.raises(InputError, match="reach 100.5 m"):
        Frame(*_arrays(np.full((6, 8), MAX_DEPTH_M + 0.5, np.float32)))
