"""Tests of what the 7-Scenes, NYU raw and slambook readers decode from the samples."""

import numpy as np
import pytest

from pcseg.io import open_sequence, read_depth_raw, swap_bytes
from tests.helpers import SAMPLES


def test_sample_specifics():
    seq = open_sequence(SAMPLES / "sevenscenes_3")
    assert not seq.registered and seq.names[0] == "frame-000000"
    pose = seq[0].pose
    assert pose[0, 3] == pytest.approx(-0.34045634)  # frame-000000.pose.txt, row 1 col 4
    nyu = open_sequence(SAMPLES / "nyu_raw")[0]
    # Kinect disparity -> metres; NYU toolbox: 351.3 / (1092.5 - d), 2047 missing.
    raw = swap_bytes(read_depth_raw(SAMPLES / "nyu_raw" / "NYU_depth.pgm"))
    i, j = np.argwhere(raw < 2047)[0]
    assert nyu.depth_m[i, j] == pytest.approx(351.3 / (1092.5 - raw[i, j]), rel=1e-5)
    assert (nyu.depth_m[raw == 2047] == 0).all() and not nyu.meta["registered"]
    slam = open_sequence(SAMPLES / "slambook_pgm_2")[0]
    raw = read_depth_raw(SAMPLES / "slambook_pgm_2" / "depth" / "1.pgm")
    np.testing.assert_allclose(slam.depth_m[raw > 0], raw[raw > 0] / 1000.0, rtol=1e-6)
