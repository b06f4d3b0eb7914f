"""Tests of pcseg.io.layouts.sunrgbd: the rotated depth bits and frame folders."""

import numpy as np
import pytest

from pcseg.io import detect_format, open_sequence, sunrgbd_depth_mm


@pytest.fixture
def make_sun_frame(write_color, write_png16):
    def make(folder, depth_mm, name, k="50 0 4\n0 50 3\n0 0 1\n", bfx=None):
        h, w = depth_mm.shape
        write_color(folder / "image" / f"{name}.jpg", h, w)
        mm = depth_mm.astype(np.uint16)
        stored = ((mm << np.uint16(3)) | (mm >> np.uint16(13))).astype(np.uint16)  # rotl 3
        write_png16(folder / "depth" / f"{name}.png", stored)
        if bfx is not None:
            write_png16(folder / "depth_bfx" / f"{name}.png",
                        ((bfx << np.uint16(3)) | (bfx >> np.uint16(13))).astype(np.uint16))
        (folder / "intrinsics.txt").write_text(k)
    return make


def test_sunrgbd_bit_rotation(tmp_path, make_sun_frame):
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
