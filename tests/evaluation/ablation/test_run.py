"""Running, scoring and writing the ablation on a tiny synthetic set (ablation.run, .outputs)."""

import csv

import numpy as np
import pytest

from pcseg.evaluation import ablation
from pcseg.evaluation.ablation import run as ablation_run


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
    real = ablation_run.label_frame

    def spy(frame, config, model=None, prev_labels=None, init=None):
        calls.append((frame.name, config.beta3, prev_labels is not None))
        return real(frame, config, model=model, prev_labels=prev_labels, init=init)

    monkeypatch.setattr(ablation_run, "label_frame", spy)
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
