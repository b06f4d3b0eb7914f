"""Tests of pcseg.io.layouts.tum: TUM lists associated by timestamp, ground-truth poses."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import detect_format, open_sequence


@pytest.fixture
def make_tum(write_color, write_png16):
    def make(root, rgb_times, depth_times, gt=None):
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
    return make


def test_tum_association(tmp_path, make_tum):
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


def test_tum_timestamps_that_do_not_associate(tmp_path, make_tum):
    make_tum(tmp_path, [1.0, 1.033], [5.0, 5.033])
    with pytest.raises(InputError, match=r"no rgb.txt timestamp \(span 1.000-1.033 s\) is within "
                                         r"max_dt_s=0.02 s.*span 5.000-5.033 s"):
        open_sequence(tmp_path)
    (tmp_path / "depth.txt").write_text("5.0\n")
    with pytest.raises(InputError, match="line 1 is '5.0'; expected 'timestamp filename'"):
        open_sequence(tmp_path)


def test_tum_out_of_order_list_is_labeled_in_time_order(tmp_path, make_tum, caplog):
    root = tmp_path / "tum"
    rgb = [10.0, 10.1, 10.2, 10.3]
    make_tum(root, rgb, rgb, gt=[(t, x) for x, t in enumerate(rgb)])
    lines = (root / "rgb.txt").read_text().splitlines()
    # the list out of order: 10.2 before 10.1
    (root / "rgb.txt").write_text("\n".join(lines[:4] + [lines[5], lines[4], lines[6]]) + "\n")
    with caplog.at_level("WARNING"):
        seq = open_sequence(root)
    assert seq.reordered and "out of timestamp order" in caplog.text
    assert "'10.100000'" in caplog.text and "10.200000" in caplog.text
    frames = list(seq)
    assert [f.timestamp for f in frames] == rgb
    # each frame keeps its own pose (x = its index in time)
    assert [f.pose[0, 3] for f in frames] == [0.0, 1.0, 2.0, 3.0]
    caplog.clear()
    make_tum(tmp_path / "ordered", rgb, rgb)
    with caplog.at_level("WARNING"):
        assert not open_sequence(tmp_path / "ordered").reordered
    assert "out of timestamp order" not in caplog.text


def test_tum_pairs_named_by_timestamp_sort_by_value(tmp_path, write_color, write_png16):
    # "1.2" comes after "1.175304" in time, though 2 < 175304 as digit runs
    for name in ("1.2", "1.175304", "1.05"):
        write_color(tmp_path / f"{name}.png")
        write_png16(tmp_path / f"{name}_depth.png", np.full((6, 8), 5000))
    assert open_sequence(tmp_path).names == ["1.05", "1.175304", "1.2"]


def test_tum_files_include_lists_and_entries_outside_the_folder(tmp_path, make_tum,
                                                                 write_color):
    root = tmp_path / "seq"
    make_tum(root, [1.0, 2.0], [1.0, 2.0], gt=[(1.0, 0.0)])
    write_color(tmp_path / "other" / "x.png")
    (root / "rgb.txt").write_text("1.000000 rgb/1.000000.png\n2.000000 ../other/x.png\n")
    seq = open_sequence(root)
    files = {str(p.relative_to(tmp_path)) if p.is_absolute() else str(p)
             for p in map(lambda q: q.resolve(), seq.files())}
    assert {"seq/rgb.txt", "seq/depth.txt", "seq/groundtruth.txt", "other/x.png",
            "seq/rgb/1.000000.png", "seq/depth/2.000000.png"} <= files
    assert "seq/rgb/2.000000.png" not in files  # no longer listed
    frames = list(seq)
    assert (tmp_path / "other" / "x.png").resolve() in {p.resolve() for p in frames[1].sources}
    assert root / "rgb.txt" in frames[1].sources
