"""The pcseg map command, run as a user would."""

import json

import pytest

from tests.helpers import pcseg


def test_help_lists_the_map_options():
    r = pcseg("map", "--help", timeout=120)
    assert r.returncode == 0
    for flag in ("--voxel-size", "--fuse-every", "--ply-colors", "--no-poses", "--labels"):
        assert flag in r.stdout
    assert "default: structure" in r.stdout


def test_fewer_than_two_frames_is_one_line_and_exit_2(synth_capture, tmp_path):
    folder, _ = synth_capture
    r = pcseg("map", folder, "--max-frames", "1", "--out", tmp_path / "o", timeout=300)
    assert r.returncode == 2, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and errors[0].startswith("pcseg map: error: ")
    assert "expected at least 2" in errors[0]
    assert not (tmp_path / "o").exists()


def test_a_map_with_its_pictures(synth_capture, tmp_path):
    """The whole command with views.png, in a subprocess (the offscreen renderer)."""
    folder, _ = synth_capture
    out = tmp_path / "map"
    r = pcseg("map", folder, "--max-frames", "4", "--voxel-size", "0.05", "--ply-colors",
              "labels", "--no-progress", "-q", "--out", out, timeout=600)
    summary = json.loads((out / "summary.json").read_text())
    if r.returncode == 1 and "render_error" in summary:
        pytest.skip(f"offscreen rendering unavailable: {summary['render_error']}")
    assert r.returncode == 0, r.stderr
    assert (out / "views.png").stat().st_size > 1000
    assert (out / "floorplan.png").stat().st_size > 1000
    # Keyframes 0, 2 and the last, 3 (--fuse-every 2, the default).
    assert summary["frames_used"] == 3 and "views.png" in summary["files"]
    assert summary["parameters"]["warm_levels"] == 1  # structure mode's default
