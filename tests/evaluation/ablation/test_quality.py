"""Segment quality and the temperature choice (pcseg.evaluation.ablation.quality)."""

import math

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.evaluation.ablation import quality
from pcseg.pipeline import LabelConfig
from pcseg.pipeline.config import DEFAULT_TEMPERATURE


def test_segment_quality_counts_specks_components_and_purity():
    labels = np.zeros((20, 20), np.int32)
    labels[:, 10:] = 1
    labels[2:5, 2:5] = 2          # a 9-pixel speck of label 2
    labels[15:17, 15:17] = 0      # a 4-pixel speck of label 0 inside label 1
    labels[0, 0] = -1             # unlabeled
    gt = np.full((20, 20), 7, np.int32)
    gt[:, 10:] = 9
    gt[:, 0] = 0                  # no class
    q = quality.segment_quality(labels, gt)
    assert q.components == 4
    assert q.specks_pct == pytest.approx(100 * 13 / 399)
    # label 0 (left half plus the 4-px speck): majority 7, the speck's 4 pixels are wrong;
    # label 1: all 9; label 2: all 7.
    both = (labels >= 0) & (gt > 0)
    assert q.purity == pytest.approx((both.sum() - 4) / both.sum())
    assert 0 <= q.boundary_f <= 1
    clean = quality.segment_quality(np.where(gt == 9, 1, 0), gt)
    assert clean.specks_pct == 0 and clean.purity == 1.0 and clean.components == 2
    assert math.isnan(quality.segment_quality(labels, np.zeros_like(gt)).purity)
    with pytest.raises(InputError, match="expected two"):
        quality.segment_quality(labels, gt[:10])


def _line(frame, setting, specks, purity, real=True):
    return {"frame": frame, "setting": setting, "real": real, "specks_pct": specks,
            "purity": purity, "components": 1, "boundary_f": 0.5}


def test_choose_temperature_takes_the_smallest_that_meets_the_targets():
    lines = [_line("a", "beta0", 3.0, 0.50), _line("b", "beta0", 2.0, 0.70),
             _line("s", "beta0", 0.5, 0.9, real=False),
             _line("a", "T1", 3.0, 0.50), _line("b", "T1", 2.0, 0.70),
             _line("s", "T1", 0.5, 0.9, real=False),
             _line("a", "T4", 0.9, 0.51), _line("b", "T4", 1.5, 0.72),
             _line("s", "T4", 0.5, 0.9, real=False),
             _line("a", "T8", 0.5, 0.52), _line("b", "T8", 0.4, 0.71),
             _line("s", "T8", 0.2, 0.1, real=False),    # synthetic purity does not count
             _line("a", "T16", 0.1, 0.53), _line("b", "T16", 0.1, 0.69),
             _line("s", "T16", 0.1, 0.9, real=False)]
    t, table = quality.choose_temperature(lines, ["a", "b", "s"], grid=(1, 4, 8, 16))
    assert t == 8.0
    assert [e["met"] for e in table] == [3, 4, 5, 4] and table[0]["conditions"] == 5
    # Held out "b": T4 already meets everything on a and s.
    assert quality.choose_temperature(lines, ["a", "s"], grid=(1, 4, 8, 16))[0] == 4.0
    # Nothing meets all: the most conditions met (T4: purity only, T16: specks only ->
    # a tie, the smaller temperature; T8 meets both).
    assert quality.choose_temperature(lines, ["b"], grid=(4, 16))[0] == 4.0
    assert quality.choose_temperature(lines, ["b"], grid=(4, 8, 16))[0] == 8.0
    with pytest.raises(InputError, match="no quality lines"):
        quality.choose_temperature(lines, ["zzz"], grid=(1,))


def test_leave_one_out_on_tiny_synthetic_frames():
    frames = quality.synth_frames([201, 202], size=(64, 48))
    real = [quality.QualityFrame(f.frame, f.gt, real=True) for f in frames]
    val = quality.synth_frames([203], size=(64, 48))
    t, folds, lines = quality.leave_one_out(real, val, LabelConfig(rounds=1), grid=(1, 16))
    assert t in (1.0, 16.0)
    assert [f["held_out"] for f in folds] == ["synth201", "synth202"]
    assert all(f["unary_temperature"] in (1.0, 16.0) for f in folds)
    assert len(lines) == 3 * 3 and {ln["setting"] for ln in lines} == {"beta0", "T1", "T16"}
    assert all(0 <= ln["purity"] <= 1 and ln["components"] >= 1 for ln in lines)


def test_settings_are_beta0_paper_and_default():
    s = quality.settings(LabelConfig(solver="expansion"))
    assert list(s) == ["beta0", "paper", "default"]
    assert (s["beta0"].beta, s["beta0"].unary_temperature) == (0.0, 1.0)
    assert s["paper"].unary_temperature == 1.0 and s["paper"].beta == 0.5
    assert s["default"].unary_temperature == DEFAULT_TEMPERATURE
    assert all(c.solver == "expansion" for c in s.values())
