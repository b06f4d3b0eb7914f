"""The jobs of ``pcseg label`` and ``pcseg sequence``, called with an options mapping."""

import json

import pytest

from pcseg.errors import InputError
from pcseg.pipeline import jobs
from tests.helpers import NYU, SAMPLES

FRAME = {"color": str(NYU / "rgb.png"), "depth": str(NYU / "depth_filled.png"),
         "depth_scale": 10000.0, "intrinsics": str(NYU / "intrinsics.json"),
         "segments": 3, "levels": 1, "rounds": 1, "no_render": True}


def test_frame_job_writes_the_files_of_pcseg_label(tmp_path):
    result = jobs.run_job("label", FRAME, tmp_path / "o")
    assert result.ok and result.exit_status == jobs.EXIT_OK and result.out == tmp_path / "o"
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["inputs"]["depth_max_m"] == 10.0 and s["inputs"]["labels"] == "segments"
    assert s["parameters"]["segments"] == 3 and len(s["labels"]) == 3
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == \
        ["cloud.ply", "labels.png", "overlay.png", "summary.json"]


def test_sequence_job(tmp_path):
    result = jobs.label_sequence_job({"input": str(SAMPLES / "sevenscenes_3"), "levels": 1,
                                      "rounds": 1, "no_render": True, "no_progress": True,
                                      "max_frames": 2}, tmp_path)
    assert result.exit_status == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["frames_labeled"] == 2 and (tmp_path / "last" / "cloud.ply").exists()


@pytest.mark.parametrize("options, message", [
    ({**FRAME, "min_region_points": 0}, "--min-region-points is 0"),
    ({**FRAME, "labels": "rooms"}, "valid choices: segments, structure"),
    ({**FRAME, "intrinsics": None}, "intrinsics are needed"),
    ({**FRAME, "clique": "warped"}, "unknown option 'clique' of pcseg label"),
])
def test_bad_options_raise_before_anything_is_written(tmp_path, options, message):
    with pytest.raises(InputError, match=message):
        jobs.run_job("label", options, tmp_path / "o")
    assert not (tmp_path / "o").exists()
