"""Tests of pcseg.io.layouts.folders: explicit globs, and frame sizes in any sequence."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import Intrinsics, open_sequence


def test_folders_format_and_size_errors(tmp_path, write_color, write_png16):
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
    # A frame of another size: skipped while iterating (counted, named with both sizes),
    # an error when asked for by index.
    write_color(tmp_path / "c" / "img1.png", 12, 16)
    write_png16(tmp_path / "d" / "img1.png", np.full((12, 16), 1500))
    seq = open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                        depth_scale=1000, intrinsics=intr)
    assert [f.name for f in seq] == ["img0", "img2"]
    assert [n for n, _ in seq.skipped] == ["img1"]
    assert "is 16x12 but frame 'img0' is 8x6" in seq.skipped[0][1]
    seq[0]
    with pytest.raises(InputError, match="frame 'img1' of .* is 16x12 but frame 'img0' is 8x6"):
        seq[1]
    # Colour and depth of one frame of different sizes.
    write_png16(tmp_path / "d" / "img1.png", np.full((6, 8), 1500))
    with pytest.raises(InputError, match="is 8x6 but color .* is 16x12"):
        open_sequence(tmp_path, format="folders", color_glob="c/*.png", depth_glob="d/*.png",
                      depth_scale=1000, intrinsics=intr)[1]
