"""``pcseg ablation`` end to end: a quick synthetic run, and bad input."""


import pytest

from tests.helpers import pcseg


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
    (["--data", "synth", "--presets", "paper,fast"],
     "unknown preset 'fast'; valid choices: default, paper"),
    (["--data", "nyu", "--nyu-dir", "/nonexistent/nyu"],
     "NYU folder '/nonexistent/nyu' does not exist"),
])
def test_cli_bad_input(args, message, tmp_path):
    proc = pcseg("ablation", *args, "--out", tmp_path / "abl")
    assert proc.returncode == 2
    assert message in proc.stderr
    assert not (tmp_path / "abl").exists()
