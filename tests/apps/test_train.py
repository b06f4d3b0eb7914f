"""``pcseg train`` end to end: a model from labeled frames that ``pcseg label`` reads."""

import csv
import json

import numpy as np
import pytest

from pcseg import synth
from tests.helpers import pcseg


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_seq")
    synth.write_sequence(out, synth.make_sequence(4, 2, 160, 120))
    return out


def test_train_cli_writes_a_model_label_reads(synth_dir, tmp_path):
    """The default forest (.npz): pcseg label --model reads it, and pcseg eval --pred --model
    reads the labels.png it wrote as the model's classes."""
    forest = tmp_path / "synth.npz"
    proc = pcseg("train", synth_dir, "--labels-kind", "synth", "--trees", "6", "--max-depth",
                 "8", "--out", forest)
    assert proc.returncode == 0, proc.stderr
    assert "a forest of 6 trees" in proc.stderr
    with np.load(forest, allow_pickle=False) as npz:
        meta = json.loads(str(npz["meta"]))
    assert meta["label_kind"] == "synth" and len(meta["training"]["frames"]) == 2
    out = tmp_path / "label"
    proc = pcseg("label", "--color", synth_dir / "color" / "000000.png", "--depth",
                 synth_dir / "depth" / "000000.png", "--intrinsics",
                 synth_dir / "intrinsics.json", "--model", forest, "--no-render",
                 "--levels", "2", "--out", out)
    assert proc.returncode == 0, proc.stderr
    ev = tmp_path / "ev"
    proc = pcseg("eval", "--gt", synth_dir / "labels" / "000000.png", "--pred",
                 out / "labels.png", "--labels-kind", "synth", "--model", forest, "--out", ev)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((ev / "eval.csv").open()))
    assert float(rows[0]["pixel_accuracy"]) > 0.85, rows[0]


def test_train_gaussians_write_json_that_loads(synth_dir, tmp_path):
    from pcseg.apps import train
    from pcseg.crf.forest import load_label_model
    from pcseg.crf.models import ClassModel
    gauss = tmp_path / "synth.json"
    assert train.main([str(synth_dir), "--labels-kind", "synth", "--model-type", "gaussian",
                       "--out", str(gauss)]) == 0
    data = json.loads(gauss.read_text())
    assert data["label_kind"] == "synth" and len(data["training"]["frames"]) == 2
    model = load_label_model(gauss)             # components of a class share its id
    assert isinstance(model, ClassModel) and len(set(model.ids)) < model.n_labels


def test_train_cli_bad_model_type(synth_dir, tmp_path, capsys):
    from pcseg.apps import train
    assert train.main([str(synth_dir), "--labels-kind", "synth", "--model-type", "svm",
                       "--out", str(tmp_path / "m.npz")]) == 2
    assert "unknown model type 'svm'; valid choices: forest, gaussian" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


def test_train_cli_unknown_label_kind(synth_dir, tmp_path):
    proc = pcseg("train", synth_dir, "--labels-kind", "coco", "--out", tmp_path / "m.json")
    assert proc.returncode == 2
    assert "unknown label kind 'coco'; valid choices: nyu13, nyu40, structure, synth" in proc.stderr
    assert not (tmp_path / "m.json").exists()


def test_train_cli_structure_prior_keeps_pictures(synth_dir, tmp_path):
    from pcseg.apps import train
    from pcseg.crf.forest import load_forest
    out = tmp_path / "prior.npz"
    assert train.main([str(synth_dir), "--labels-kind", "synth", "--merge",
                       "synth-to-structure", "--trees", "2", "--max-depth", "4",
                       "--structure-prior", "1", "--out", str(out)]) == 0
    back = load_forest(out)
    assert back.structure_prior_weight == 1.0
    assert back.settings["structure_prior_keep_pictures"] is True  # the default
    off = tmp_path / "everywhere.npz"
    assert train.main([str(synth_dir), "--labels-kind", "synth", "--merge",
                       "synth-to-structure", "--trees", "2", "--max-depth", "4",
                       "--structure-prior", "1", "--no-structure-prior-keep-pictures",
                       "--out", str(off)]) == 0
    assert load_forest(off).settings["structure_prior_keep_pictures"] is False
