"""``pcseg train`` end to end: a model from labeled frames that ``pcseg label`` reads."""

import json

import pytest

from pcseg import synth
from tests.helpers import pcseg


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_seq")
    synth.write_sequence(out, synth.make_sequence(4, 2, 160, 120))
    return out


def test_train_cli_writes_a_model_label_reads(synth_dir, tmp_path):
    model = tmp_path / "synth.json"
    proc = pcseg("train", synth_dir, "--labels-kind", "synth", "--out", model)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(model.read_text())
    assert data["label_kind"] == "synth" and len(data["training"]["frames"]) == 2
    out = tmp_path / "label"
    proc = pcseg("label", "--color", synth_dir / "color" / "000000.png", "--depth",
                 synth_dir / "depth" / "000000.png", "--intrinsics", synth_dir / "intrinsics.json",
                 "--model", model, "--no-render", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "labels.png").is_file()


def test_train_cli_unknown_label_kind(synth_dir, tmp_path):
    proc = pcseg("train", synth_dir, "--labels-kind", "coco", "--out", tmp_path / "m.json")
    assert proc.returncode == 2
    assert "unknown label kind 'coco'; valid choices: nyu13, nyu40, structure, synth" in proc.stderr
    assert not (tmp_path / "m.json").exists()
