"""The baseline pairwise models, the Table I configurations and the ablation runner."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import ROOT
from tests.helpers import pcseg
from pcseg.evaluation import ablation
from pcseg.crf import baselines
from pcseg.evaluation import report
from pcseg.errors import InputError
from pcseg.crf.features import compute_features
from pcseg.cloud.organized import organized_cloud
from pcseg.io.frames import Intrinsics
from pcseg.pipeline.frame import PAIRWISE, LabelConfig

W, H = 80, 40
K = Intrinsics(W, H, 60.0, 60.0, (W - 1) / 2, (H - 1) / 2)


def crease(convex, step=False):
    """Features of two planes meeting in a vertical crease at the image centre.

    ``convex``: the crease is nearest the camera (a box edge); otherwise farthest (a room
    corner). ``step``: the right half is darker (an intensity edge on a flat surface).
    """
    u = np.arange(W, dtype=np.float32)[None, :].repeat(H, axis=0)
    slope = 0.6 if convex else -0.6
    if step:
        slope = 0.0
    depth = 2.0 / (1.0 - slope * np.abs(u - K.cx) / K.fx)
    color = np.full((H, W, 3), 128, np.uint8)
    if step:
        color[:, W // 2:] = 60
    return compute_features(color, organized_cloud(depth.astype(np.float32), K))


def crease_weights(fn, features):
    """Right-edge weight at the crease (lowest column mean near it) and on the flat parts."""
    w_right, _ = fn(features, LabelConfig(beta=0.5))
    c = W // 2
    rows = slice(10, H - 10)
    return float(w_right[rows, c - 3:c + 2].mean(axis=0).min()), float(w_right[rows, 5:15].mean())


def test_registered_in_the_pipeline():
    assert {"convexity", "plane"} <= set(PAIRWISE)
    LabelConfig(pairwise="convexity")
    LabelConfig(pairwise="plane")


def test_convexity_smooths_convex_creases_more_than_concave():
    convex = crease(convex=True)
    concave = crease(convex=False)
    cr, cr_flat = crease_weights(baselines.convexity_weights, convex)
    cc, cc_flat = crease_weights(baselines.convexity_weights, concave)
    assert cr_flat == pytest.approx(0.5, abs=0.01) and cc_flat == pytest.approx(0.5, abs=0.01)
    assert cc < 0.5 * cr                    # concave: weak smoothing
    assert cr > 0.35                        # convex: nearly full smoothing
    cvx, _ = baselines.convex_pairs(convex.points, convex.normals)
    ccv, _ = baselines.convex_pairs(concave.points, concave.normals)
    c = W // 2
    assert cvx[10:30, c - 2:c + 2].all() and not ccv[10:30, c - 2:c + 2].any()


def test_plane_weights_drop_at_creases_and_intensity_edges():
    for f in (crease(convex=True), crease(convex=False)):
        at, flat = crease_weights(baselines.plane_weights, f)
        assert flat == pytest.approx(0.5, abs=0.01) and at < 0.3
    at, flat = crease_weights(baselines.plane_weights, crease(convex=True, step=True))
    assert at < 0.1 and flat == pytest.approx(0.5, abs=0.01)
    # the convexity model ignores intensity
    at, _ = crease_weights(baselines.convexity_weights, crease(convex=True, step=True))
    assert at == pytest.approx(0.5, abs=0.01)


def test_invalid_pixels_get_no_edges():
    f = crease(convex=True)
    f.valid[:, :10] = False
    for fn in (baselines.convexity_weights, baselines.plane_weights):
        w_right, w_down = fn(f, LabelConfig())
        assert (w_right[:, :10] == 0).all() and (w_down[:, :10] == 0).all()
        assert w_right.shape == (H, W - 1) and w_down.shape == (H - 1, W)
        assert w_right.dtype == np.float32


def test_the_seven_rows_of_table_one():
    rows = ablation.ROWS
    assert [r.name for r in rows] == ["CRF", "Multi-scale CRF [3]", "Lai [27]", "Guan [28]",
                                      "Only frame cliques", "Only region potential",
                                      "Proposed (full)"]
    assert [r.paper_hausdorff for r in rows] == [5.31, 4.12, 3.74, 5.12, 2.40, 2.55, 2.35]
    cfg = {r.key: r.config() for r in rows}
    assert (cfg["crf"].pairwise, cfg["crf"].levels, cfg["crf"].beta3) == ("potts", 1, 0.0)
    assert (cfg["multiscale"].pairwise, cfg["multiscale"].levels) == ("potts", 3)
    assert cfg["lai"].pairwise == "convexity" and cfg["guan"].pairwise == "plane"
    assert (cfg["frame_only"].pairwise, cfg["frame_only"].beta3) == ("potts", 3.0)
    assert (cfg["region_only"].pairwise, cfg["region_only"].beta3) == ("region", 0.0)
    full = cfg["full"]
    assert (full.pairwise, full.levels, full.beta, full.beta2, full.beta3) == \
        ("region", 3, 0.5, 1.0, 3.0)
    scaled = ablation.ROWS[-1].config(scale=4)
    assert (scaled.beta, scaled.beta2, scaled.beta3) == (2.0, 4.0, 12.0)
    with pytest.raises(InputError, match="valid choices: crf, multiscale"):
        ablation.select_rows(["crf", "grabcut"])


@pytest.fixture(scope="module")
def tiny():
    return ablation.synth_sequences(n_sequences=1, n_frames=2, size=(64, 48))


def test_runs_on_a_tiny_synthetic_set(tiny, tmp_path):
    res = ablation.run_ablation(tiny, data="tiny")
    assert [s["key"] for s in res.rows] == list(ablation.ROW_KEYS)
    assert len(res.frames) == 7 * 2
    for s in res.rows:
        assert s["frames"] == 2
        assert 0 <= s["mean_iou"] <= 1 and np.isfinite(s["h95_px"]) and s["ms"] > 0
    assert sorted(s["rank"] for s in res.rows) == list(range(1, 8))
    paths = ablation.write_outputs(tmp_path, [res], "tiny")
    for p in paths.values():
        assert p.stat().st_size > 0
    lines = list(csv.DictReader(paths["csv"].open()))
    assert [r["key"] for r in lines] == list(ablation.ROW_KEYS)
    md = paths["md"].read_text()
    assert "| Proposed (full) |" in md and "pairs of rows ordered as in the paper" in md


def test_frame_term_uses_the_previous_frame(tiny, monkeypatch):
    calls = []
    real = ablation.label_frame

    def spy(frame, config, model=None, prev_labels=None, init=None):
        calls.append((frame.name, config.beta3, prev_labels is not None))
        return real(frame, config, model=model, prev_labels=prev_labels, init=init)

    monkeypatch.setattr(ablation, "label_frame", spy)
    rows = ablation.select_rows(["region_only", "full"])
    ablation.run_ablation(tiny, rows)
    assert calls[1:] == [(tiny[0].items[0].frame.name, 0.0, False),
                     (tiny[0].items[1].frame.name, 0.0, False),
                     (tiny[0].items[0].frame.name, 3.0, False),
                     (tiny[0].items[1].frame.name, 3.0, True)]


def test_tune_scales_picks_from_the_grid(tiny):
    best, table = ablation.tune_scales(tiny, ablation.select_rows(["crf"]), grid=(1, 8))
    assert best["crf"] in (1.0, 8.0) and table[0]["chosen"] == best["crf"]
    assert {"scale_1", "scale_8"} <= set(table[0])


def test_pseudo_previous_frame_is_shifted():
    from pcseg.io.frames import Frame
    color = np.arange(12 * 16 * 3, dtype=np.uint8).reshape(12, 16, 3)
    depth = np.ones((12, 16), np.float32)
    f = Frame(color, depth, Intrinsics(16, 12, 10, 10, 8, 6), name="x")
    s = ablation.shifted_frame(f, 3, 2)
    assert np.array_equal(s.color[2:, 3:], color[:-2, :-3])
    assert (s.depth_m[:2] == 0).all() and (s.depth_m[:, :3] == 0).all()
    assert (s.depth_m[2:, 3:] == 1).all()


def test_split_walls_truth():
    classes = np.array([[1, 3, 3], [4, 3, 2]])
    instances = np.array([[1, 5, 6], [9, 6, 2]])
    gt, names = ablation.split_wall_truth(classes, instances)
    assert gt.tolist() == [[1, 105, 106], [4, 106, 2]]
    assert names[105] == "wall#5" and names[1] == "floor" and 3 not in names


def test_capped_hausdorff_counts_missed_classes():
    gt = np.zeros((20, 20), int)
    gt[:, :7], gt[:, 7:14], gt[:, 14:] = 1, 3, 4
    pred = np.zeros((20, 20), int)
    pred[:, 7:] = 1                          # two segments for three classes
    row = report.score_frame(pred, gt)
    assert row["missed_classes"] == 1        # class 4 is never predicted
    assert row["h95_4"] == pytest.approx(np.hypot(20, 20))
    assert row["h95_1"] == pytest.approx(0.0)
    assert row["h95_px"] == pytest.approx((row["h95_1"] + row["h95_3"] + np.hypot(20, 20)) / 3)




def test_cli_quick_run(tmp_path):
    out = tmp_path / "abl"
    proc = pcseg("ablation", "--data", "synth", "--sequences", "1", "--frames", "2",
                 "--width", "64", "--height", "48", "--rows", "crf,full", "--no-tune",
                 "--out", out)
    assert proc.returncode == 0, proc.stderr
    for name in ("ablation.md", "ablation_synth.md", "ablation_synth.csv",
                 "ablation_synth_frames.csv", "ablation_synth.png"):
        assert (out / name).stat().st_size > 0, name
    assert "![synth](ablation_synth.png)" in (out / "ablation.md").read_text()


@pytest.mark.parametrize("args, message", [
    (["--data", "kitti"], "unknown data set 'kitti'; valid choices: nyu, synth, both"),
    (["--data", "synth", "--rows", "crf,snake"], "unknown ablation row 'snake'"),
    (["--data", "nyu", "--nyu-dir", "/nonexistent/nyu"],
     "NYU folder '/nonexistent/nyu' does not exist"),
])
def test_cli_bad_input(args, message, tmp_path):
    proc = pcseg("ablation", *args, "--out", tmp_path / "abl")
    assert proc.returncode == 2
    assert message in proc.stderr
    assert not (tmp_path / "abl").exists()
