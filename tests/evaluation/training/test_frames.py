"""Labeled frames from frame folders (pcseg.evaluation.training.frames)."""


import pytest

from pcseg.errors import InputError
from pcseg.evaluation import training


def test_frame_folder_picks_files(tmp_path):
    for name in ("rgb.png", "depth_raw.png", "depth_filled.png", "label13.png", "label40.png"):
        (tmp_path / name).write_bytes(b"")
    c, d, lab = training.frame_folder_files(tmp_path, "nyu13")
    assert (c.name, d.name, lab.name) == ("rgb.png", "depth_filled.png", "label13.png")
    assert training.frame_folder_files(tmp_path, "nyu40")[2].name == "label40.png"
    with pytest.raises(InputError, match="several label files"):
        training.frame_folder_files(tmp_path, "structure")
