"""The label modes' sequence defaults: structure mode's later frames at one pyramid level."""

import json

import pytest

import pcseg
from pcseg.pipeline import LabelConfig, jobs
from pcseg.pipeline.modes import STRUCTURE_WARM_LEVELS, sequence_config
from tests.helpers import SAMPLES


def test_structure_mode_without_warm_levels_takes_its_own_default():
    config = LabelConfig(segments=3)
    structure = sequence_config(config, "structure")
    assert structure.warm_levels == STRUCTURE_WARM_LEVELS == 1
    assert {**structure.to_dict(), "warm_levels": None} == config.to_dict()
    assert config.warm_levels is None  # the given config is not changed
    assert sequence_config(config, "segments") is config
    explicit = LabelConfig(warm_levels=2)
    assert sequence_config(explicit, "structure").warm_levels == 2


@pytest.mark.parametrize("options, later_levels", [
    ({"labels": "structure"}, {0}),
    ({"labels": "structure", "warm_levels": 3}, {0, 1, 2}),
    ({"labels": "segments"}, {0, 1, 2}),
])
def test_the_levels_solved_on_later_frames_follow_the_mode(options, later_levels):
    steps = list(pcseg.label_sequence(SAMPLES / "sevenscenes_3", max_frames=2, rounds=1,
                                      **options))
    assert set(steps[0].result.level_ms) == {0, 1, 2}
    assert set(steps[1].result.level_ms) == later_levels


@pytest.mark.parametrize("options, recorded", [
    ({"labels": "structure"}, 1),
    ({"labels": "structure", "warm_levels": 3}, 3),
    ({"labels": "segments"}, None),
])
def test_the_sequence_summary_records_the_warm_levels_used(tmp_path, options, recorded):
    result = jobs.label_sequence_job({"input": str(SAMPLES / "sevenscenes_3"), "rounds": 1,
                                      "no_render": True, "no_progress": True,
                                      "max_frames": 2, **options}, tmp_path)
    assert result.exit_status == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["parameters"]["warm_levels"] == recorded
