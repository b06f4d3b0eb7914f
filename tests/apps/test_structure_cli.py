"""``pcseg label --labels structure`` end to end on NYU, and its option errors."""

import json

import cv2
import numpy as np
import pytest

from tests.helpers import NYU, pcseg


@pytest.fixture(scope="module")
def nyu_320(tmp_path_factory):
    """NYU frame 0001 at 320x240, written as a user's input files."""
    from pcseg.io import load_frame
    folder = tmp_path_factory.mktemp("nyu320")
    f = load_frame(NYU / "rgb.png", NYU / "depth_filled.png", NYU / "intrinsics.json", 10000)
    cv2.imwrite(str(folder / "rgb.png"), cv2.resize(f.color[:, :, ::-1], (320, 240),
                                                    interpolation=cv2.INTER_AREA))
    depth = cv2.resize(f.depth_m, (320, 240), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(folder / "depth.png"), np.round(depth * 1000).astype(np.uint16))
    return folder


def test_cli_structure_labels_on_nyu(nyu_320, tmp_path):
    out = tmp_path / "s"
    proc = pcseg("label", "--color", nyu_320 / "rgb.png", "--depth", nyu_320 / "depth.png",
                 "--depth-scale", 1000, "--intrinsics", NYU / "intrinsics.json",
                 "--labels", "structure", "--out", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("labels.png", "overlay.png", "cloud.ply", "render.png", "views.png",
                 "structure.glb", "structure.ply", "legend.json", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.rglob(".*"))
    s = json.loads((out / "summary.json").read_text())
    names = [lab["name"] for lab in s["labels"]]
    assert {"floor", "ceiling", "other", "wall-1"} <= set(names)
    pixels = {lab["name"]: lab["pixels"] for lab in s["labels"]}
    assert pixels["floor"] > 0 and pixels["ceiling"] > 0 and pixels["wall-1"] > 0
    st = s["structure"]
    assert st["wall_floor_check"]["pass"], st["wall_floor_check"]["failures"]
    assert st["gravity"]["ok"] and len(st["planes"]) >= 2
    assert s["inputs"]["labels"] == "structure"
    assert s["outputs"]["structure_glb"] == "structure.glb"
    legend = json.loads((out / "legend.json").read_text())
    assert [e["name"] for e in legend["labels"]] == names
    # Floor and wall pixels of the NYU ground truth end up on different labels.
    labels = cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    gt = cv2.resize(cv2.imread(str(NYU / "label13.png"), cv2.IMREAD_UNCHANGED), (320, 240),
                    interpolation=cv2.INTER_NEAREST)
    floor = (gt == 5) & (labels >= 0)
    wall = (gt == 12) & (labels >= 0)
    assert (labels[floor] == names.index("floor")).mean() > 0.5
    assert (labels[wall] == names.index("floor")).mean() < 0.01


def test_cli_rejects_bad_structure_options(tmp_path):
    base = ["label", "--color", NYU / "rgb.png", "--depth", NYU / "depth_filled.png",
            "--depth-scale", 10000, "--intrinsics", NYU / "intrinsics.json",
            "--out", tmp_path / "x"]
    proc = pcseg(*base, "--labels", "walls")
    assert proc.returncode == 2
    assert "unknown --labels mode 'walls'; valid choices: segments, structure" in proc.stderr
    model = tmp_path / "m.json"
    model.write_text("{}")
    proc = pcseg(*base, "--labels", "structure", "--model", model)
    assert proc.returncode == 2 and "exclude each other" in proc.stderr
    assert not (tmp_path / "x").exists()
