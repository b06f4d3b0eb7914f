"""Camera motion between frames: poses and RGB-D odometry agree."""

import numpy as np

from pcseg.io import open_sequence
from pcseg.temporal import estimate_motion
from tests.helpers import SAMPLES


def test_odometry_agrees_with_poses_on_7scenes():
    frames = list(open_sequence(SAMPLES / "sevenscenes_3"))
    from_poses = estimate_motion(frames[0], frames[2], use_poses=True)
    assert from_poses.method == "poses"
    odo = estimate_motion(frames[0], frames[2], use_poses=False)
    assert odo.ok and odo.method == "odometry"
    # Colour and depth of 7-Scenes are not registered: allow a centimetre.
    assert np.linalg.norm(odo.transform[:3, 3] - from_poses.transform[:3, 3]) < 0.01
    r = odo.transform[:3, :3].T @ from_poses.transform[:3, :3]
    assert np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))) < 1.0
