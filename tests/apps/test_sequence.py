"""``pcseg sequence`` end to end on the shipped 7-Scenes frames."""

import json
import shutil

import cv2
import numpy as np

from tests.helpers import SAMPLES, pcseg, sequence_args, small_sequence


def test_sequence_end_to_end(tmp_path):
    out = tmp_path / "out"
    proc = pcseg("sequence", SAMPLES / "sevenscenes_3", "--every", 2, "--segments", 4,
                 "--out", out, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["format"] == "sevenscenes" and s["frames_labeled"] == 3 and not s["skipped"]
    assert s["clique_mode"] == "warped"
    assert 0 <= s["flicker"]["mean"] < 0.2 and s["flicker"]["frames"] == 2
    assert [f["motion"] for f in s["frames"]][0] is None
    assert all(f["motion"]["method"] == "poses" for f in s["frames"][1:])
    assert sorted(p.name for p in (out / "labels").iterdir()) == \
        ["000000.png", "000001.png", "000002.png"]
    assert (out / "frames" / "000000" / "cloud.ply").exists()
    assert (out / "frames" / "000002" / "overlay.png").exists()
    assert not (out / "frames" / "000001").exists()
    assert (out / "last" / "render.png").stat().st_size > 0
    tl = cv2.imread(str(out / "timeline.png"))
    assert tl is not None and tl.std() > 10
    lab = cv2.imread(str(out / "labels" / "000002.png"), cv2.IMREAD_UNCHANGED)
    assert lab.dtype == np.uint16 and lab.max() <= 4


def test_corrupt_frame_in_the_middle_is_skipped(tmp_path):
    src = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", src)
    (src / "frame-000001.color.jpg").write_bytes(b"\xff\xd8 truncated")
    out = tmp_path / "out"
    proc = pcseg("sequence", src, "--segments", 3, "--no-render", "--no-progress",
                 "--out", out)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["frames_labeled"] == 2
    assert [k["name"] for k in s["skipped"]] and "000001" in s["skipped"][0]["name"]


def test_folder_with_no_layout(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("hello")
    proc = pcseg("sequence", tmp_path / "empty", "--out", tmp_path / "o")
    assert proc.returncode == 2
    for name in ("tum", "redwood", "sevenscenes", "icl_nuim"):
        assert name in proc.stderr
    assert not (tmp_path / "o").exists()


def test_unknown_clique_mode(tmp_path):
    proc = pcseg("sequence", SAMPLES / "sevenscenes_3", "--clique", "flow",
                 "--out", tmp_path / "o")
    assert proc.returncode == 2 and "warped, same-pixel, none" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_synth_then_sequence(tmp_path):
    proc = pcseg("synth", "--seed", 2, "--frames", 3, "--width", 160, "--height", 120,
                 "--out", tmp_path / "syn")
    assert proc.returncode == 0, proc.stderr
    assert len(list((tmp_path / "syn" / "labels").iterdir())) == 3
    proc = pcseg("sequence", tmp_path / "syn", "--labels", "structure", "--no-progress",
                 "--no-render", "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["format"] == "redwood" and s["frames_labeled"] == 3
    assert s["labels"][:3] == ["floor", "ceiling", "other"]
    assert "wall_floor_check" in s["structure_last_frame"]
    proc = pcseg("synth", "--frames", 0, "--out", tmp_path / "bad")
    assert proc.returncode == 2 and not (tmp_path / "bad").exists()


def test_a_smaller_frame_in_the_middle_is_skipped_not_an_error(tmp_path):
    seq = small_sequence(tmp_path / "seq", frames=4, width=96, odd=(1,))
    out = tmp_path / "out"
    proc = pcseg("sequence", *sequence_args(seq), "--levels", 1, "--rounds", 1, "--no-render",
                 "--no-progress", "--out", out)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "complete" and s["frames_labeled"] == 3
    assert [(k["index"], k["name"]) for k in s["skipped"]] == [(1, "001")]
    assert sorted(p.name for p in (out / "labels").iterdir()) == \
        ["000000.png", "000002.png", "000003.png"]  # a gap, not a shift
    assert "skipping frame 1 (001)" in proc.stderr
