"""Tests of pcseg.io.layouts.poses: TUM-order quaternions."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.io import quaternion_pose


def test_quaternion_pose():
    np.testing.assert_allclose(quaternion_pose(1, 2, 3, 0, 0, 0, 1)[:3, 3], [1, 2, 3])
    s = np.sqrt(0.5)
    pose = quaternion_pose(0, 0, 0, 0, 0, s, s)   # 90 degrees about z
    np.testing.assert_allclose(pose[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    with pytest.raises(InputError, match="non-zero quaternion"):
        quaternion_pose(0, 0, 0, 0, 0, 0, 0)
