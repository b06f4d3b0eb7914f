"""The whole study and its ablation.md (ablation.study), on a tiny synthetic set."""

import pytest

from pcseg.errors import InputError
from pcseg.evaluation.ablation import select_rows
from pcseg.evaluation.ablation.study import run_study
from pcseg.pipeline import LabelConfig


def test_tiny_study_writes_ablation_md(tmp_path):
    out = tmp_path / "abl"
    path = run_study(out, select_rows(["crf"]), LabelConfig(), (64, 48), data="synth",
                     sequences=1, frames=2, scales=None, argv=["--data", "synth"])
    assert path == out / "ablation.md"
    text = path.read_text()
    assert text.startswith("# Table I of Hamedani & Harati (2014), reproduced with pcseg")
    assert "Produced by `pcseg ablation --data synth`" in text
    assert "![synth](ablation_synth.png)" in text
    assert (out / "ablation_synth.csv").stat().st_size > 0
    # Both presets by default: the paper's parameters beside the new defaults.
    assert "under the presets paper, default" in " ".join(text.split())
    assert "### the paper's parameters (preset paper" in text
    assert "### the new defaults (preset default" in text
    csv_text = (out / "ablation_synth.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in csv_text[1:]] == ["paper", "default"]


def test_overlapping_seeds_fail_before_any_file(tmp_path):
    with pytest.raises(InputError, match="overlap the test seeds"):
        run_study(tmp_path / "abl", select_rows(["crf"]), LabelConfig(), (64, 48),
                  data="synth", sequences=1, frames=1, val_seed=1)
    with pytest.raises(InputError, match="unknown preset 'fast'; valid choices: default, paper"):
        run_study(tmp_path / "abl", select_rows(["crf"]), LabelConfig(), (64, 48),
                  data="synth", presets=["paper", "fast"])
    with pytest.raises(InputError, match="unknown data set 'kitti'"):
        run_study(tmp_path / "abl", select_rows(["crf"]), LabelConfig(), (64, 48),
                  data="kitti")
    assert not (tmp_path / "abl").exists()
