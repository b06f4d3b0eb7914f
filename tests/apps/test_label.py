"""``pcseg label`` end to end, run as a user would: a subprocess per call."""

import json

import cv2
import numpy as np
import pytest

from tests.helpers import NYU, pcseg

BASE = ["--color", str(NYU / "rgb.png"), "--depth", str(NYU / "depth_filled.png"),
        "--depth-scale", "10000", "--intrinsics", str(NYU / "intrinsics.json")]




@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    proc = pcseg("label", *BASE, "--solver", "expansion", "--per-region", "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.fixture(scope="module")
def demo(demo_run):
    return demo_run[0]


def test_rendering_prints_nothing_of_its_own(demo_run):
    # Filament and Open3D print their start-up notes on stdout when a renderer is made;
    # they go to the DEBUG log instead (the run above renders).
    out, proc = demo_run
    assert (out / "render.png").stat().st_size > 0
    assert proc.stdout == ""
    assert "FEngine" not in proc.stderr and "[Open3D" not in proc.stderr, proc.stderr


def test_all_outputs_written(demo):
    for name in ("labels.png", "overlay.png", "cloud.ply", "render.png", "summary.json"):
        assert (demo / name).stat().st_size > 0, name
    assert list((demo / "regions").glob("region_*.ply"))
    assert not list(demo.rglob(".*"))  # no temporary files left behind


def test_ply_matches_labels_png(demo):
    plyfile = pytest.importorskip("plyfile")
    labels_png = cv2.imread(str(demo / "labels.png"), cv2.IMREAD_UNCHANGED)
    assert labels_png.dtype == np.uint16 and labels_png.shape == (480, 640)
    v = plyfile.PlyData.read(str(demo / "cloud.ply"))["vertex"].data
    assert len(v) == int((labels_png > 0).sum())   # one vertex per valid pixel
    idx = v["pixel_index"]
    assert (labels_png.ravel()[idx] == v["label"] + 1).all()
    assert np.isfinite(v["x"]).all() and (v["z"] > 0).all()
    n = np.stack([v["nx"], v["ny"], v["nz"]], axis=1)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-4)


def test_walls_and_floor_get_different_labels(demo):
    labels = cv2.imread(str(demo / "labels.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    gt = cv2.imread(str(NYU / "label13.png"), cv2.IMREAD_UNCHANGED)
    floor, wall = (gt == 5) & (labels >= 0), (gt == 12) & (labels >= 0)
    floor_label = np.bincount(labels[floor]).argmax()
    wall_label = np.bincount(labels[wall]).argmax()
    assert floor_label != wall_label
    assert (labels[floor] == floor_label).mean() > 0.5
    assert (labels[wall] == floor_label).mean() < 0.2


def test_render_shows_label_colours(demo):
    summary = json.loads((demo / "summary.json").read_text())
    img = cv2.cvtColor(cv2.imread(str(demo / "render.png")), cv2.COLOR_BGR2RGB)
    assert img.std() > 20
    big = [lab for lab in summary["labels"] if lab["pixels"] > 0.05 * 640 * 480]
    assert big
    for lab in big:
        close = (np.abs(img.astype(int) - lab["color_rgb"]).max(axis=2) <= 12).mean()
        assert close > 0.01, lab


def test_summary_contents(demo):
    s = json.loads((demo / "summary.json").read_text())
    assert s["parameters"]["beta"] == 0.5 and s["parameters"]["levels"] == 3
    assert sum(lab["pixels"] for lab in s["labels"]) == s["image"]["valid_pixels"]
    for stage in ("read", "organize+normals", "features+regions", "solve", "export", "render"):
        assert s["timings_ms"][stage] >= 0
    assert s["energy"] == pytest.approx(s["energy_parts"]["total"])
    assert s["energy_trace"][-1]["level"] == 0


def test_intrinsics_on_command_line_and_icm(tmp_path):
    proc = pcseg("label", "--color", NYU / "rgb.png", "--depth", NYU / "depth_raw.png",
                 "--depth-scale", 10000, "--fx", 518.86, "--fy", 519.47, "--cx", 325.58,
                 "--cy", 253.74, "--solver", "icm", "--segments", 3, "--levels", 2,
                 "--no-render", "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert len(s["labels"]) == 3
    assert s["image"]["valid_pixels"] < 0.9 * 640 * 480   # raw depth has holes


def _bad_model(tmp_path):
    p = tmp_path / "m.json"
    p.write_text(json.dumps({"format": "pcseg-class-model", "version": 7}))
    return ["--model", p]


def _small_depth(tmp_path):
    p = tmp_path / "small.png"
    cv2.imwrite(str(p), np.full((424, 512), 2000, np.uint16))
    return ["--depth", p]


def _nan_depth(tmp_path):
    p = tmp_path / "nan.npy"
    np.save(p, np.full((480, 640), np.nan, np.float32))
    return ["--depth", p, "--depth-scale", 1]


def _neg_depth(tmp_path):
    p = tmp_path / "neg.npy"
    np.save(p, -np.ones((480, 640), np.float32))
    return ["--depth", p, "--depth-scale", 1]


def _zero_depth(tmp_path):
    p = tmp_path / "zero.png"
    cv2.imwrite(str(p), np.zeros((480, 640), np.uint16))
    return ["--depth", p]


def _float_depth_png(tmp_path):
    p = tmp_path / "d8.png"
    cv2.imwrite(str(p), np.full((480, 640), 7, np.uint8))
    return ["--depth", p]


@pytest.mark.parametrize("extra,message", [
    (lambda t: ["--color", t / "nope.png"], "does not exist"),
    (_small_depth, "512x424 but color"),
    (_nan_depth, "NaN"),
    (_neg_depth, "negative"),
    (_zero_depth, "no valid pixel"),
    (_float_depth_png, "8-bit"),
    (lambda t: ["--solver", "gibbs"], "icm, expansion"),
    (lambda t: ["--edges", "sobel"], "both, color, normal, none"),
    (_bad_model, "version 7"),
    (lambda t: ["--segments", 0], "segments is 0"),
])
def test_bad_input_exit_2_and_no_output(tmp_path, extra, message):
    args = list(BASE)
    for opt_value in zip(*[iter(extra(tmp_path))] * 2):
        opt, value = opt_value
        if opt in args:
            args[args.index(opt) + 1] = str(value)
        else:
            args += [opt, str(value)]
    out = tmp_path / "out"
    proc = pcseg("label", *args, "--out", out)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_bad_focal_length_and_missing_intrinsics(tmp_path):
    common = ["--color", NYU / "rgb.png", "--depth", NYU / "depth_filled.png",
              "--out", tmp_path / "o"]
    proc = pcseg("label", *common, "--fx", 0, "--fy", 500, "--cx", 320, "--cy", 240)
    assert proc.returncode == 2 and "fx is 0" in proc.stderr
    proc = pcseg("label", *common, "--fx", 500)
    assert proc.returncode == 2 and "missing: --fy, --cx, --cy" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_help_has_examples():
    proc = pcseg("label", "--help")
    assert proc.returncode == 0 and "examples:" in proc.stdout and "--depth-scale" in proc.stdout
    proc = pcseg("nonsense")
    assert proc.returncode == 2 and "label" in proc.stderr


def test_trained_model_components_merge_into_classes(tmp_path):
    """pcseg train (several Gaussians per class) -> pcseg label --model: one label per class."""
    model = tmp_path / "m.json"
    proc = pcseg("train", NYU, "--labels-kind", "nyu13", "--merge", "nyu13-to-structure",
                 "--depth-scale", 10000, "--intrinsics", NYU / "intrinsics.json", "--out", model)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "o"
    proc = pcseg("label", *BASE, "--model", model, "--no-render", "--out", out)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    names = [lab["name"] for lab in s["labels"]]
    assert sorted(names) == ["ceiling", "floor", "other", "wall"]
    labels = cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    gt = cv2.imread(str(NYU / "label13.png"), cv2.IMREAD_UNCHANGED)
    floor = names.index("floor")
    # Trained on this very frame: most floor pixels come back as floor.
    assert (labels[(gt == 5) & (labels >= 0)] == floor).mean() > 0.6


def test_out_that_cannot_take_the_run_is_one_line_before_work(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    (tmp_path / "file").write_text("x")
    for out, message in ((tmp_path / "mine", "not a pcseg output"),
                         (tmp_path / "file", "file"), (tmp_path / "file" / "o", "file")):
        proc = pcseg("label", *BASE, "--no-render", "--out", out)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "mine"]
