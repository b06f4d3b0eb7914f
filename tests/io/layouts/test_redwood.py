"""Tests of pcseg.io.layouts.redwood: image/ folder and the .log trajectory."""

import shutil

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import detect_format, open_sequence, read_redwood_log
from tests.helpers import SAMPLES


def test_redwood_image_folder_and_log(tmp_path):
    root = tmp_path / "scene"
    shutil.copytree(SAMPLES / "redwood_3", root)
    (root / "color").rename(root / "image")
    (root / "camera_primesense.json").unlink()
    assert detect_format(root) == "redwood"
    seq = open_sequence(root)
    assert len(seq) == 3 and seq.intrinsics.fx == 525.0
    poses = read_redwood_log(SAMPLES / "redwood_3" / "trajectory.log")
    assert sorted(poses) == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(seq[2].pose, poses[2])
    bad = tmp_path / "bad.log"
    bad.write_text("0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n")
    with pytest.raises(InputError, match="4 non-empty lines; expected 5 per frame"):
        open_sequence(root, trajectory=bad)
    bad.write_text("0 0 1\n2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(InputError, match="not a rigid transform"):
        read_redwood_log(bad)
