"""Label kinds and class merges (training.kinds, training.label_maps)."""

import json

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.evaluation import training


def test_label_kinds_and_maps():
    assert training.label_kind("nyu13")[12] == "wall"
    assert training.label_kind("nyu40")[22] == "ceiling"
    with pytest.raises(InputError, match="valid choices: nyu13, nyu40, structure, synth"):
        training.label_kind("nyu14")
    m = training.read_label_map("nyu13-to-structure")
    nyu = np.array([[0, 3, 5, 12, 1, 13]])
    assert m.apply(nyu).tolist() == [[0, 2, 1, 3, 4, 4]]
    m40 = training.read_label_map("nyu40-to-nyu13")
    assert m40.apply(np.array([[1, 2, 22, 8, 40]])).tolist() == [[12, 5, 3, 12, 7]]
    with pytest.raises(InputError, match="outside nyu13's 0..13"):
        m.apply(np.array([[14]]))
    with pytest.raises(InputError, match="built-in maps: nyu13-to-structure"):
        training.read_label_map("nyu13-to-nowhere")


def test_label_map_file(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps({"format": "pcseg-label-map", "version": 1, "from": "nyu13",
                                "to": "structure", "map": {"ceiling": "ceiling", "5": 1,
                                                           "wall": "wall"},
                                "default": "other"}))
    m = training.read_label_map(path)
    assert np.array_equal(m.table, training.read_label_map("nyu13-to-structure").table)
    path.write_text(json.dumps({"format": "pcseg-label-map", "version": 1, "from": "nyu13",
                                "to": "structure", "map": {"sofa": "couch"}}))
    with pytest.raises(InputError, match="unknown structure class 'couch'"):
        training.read_label_map(path)
