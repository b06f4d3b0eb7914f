"""Fixtures shared by every test folder; plain helpers live in :mod:`tests.helpers`."""

import pytest

from tests import helpers


@pytest.fixture
def nyu_frame():
    """NYU labeled frame 0001 at 640x480 (read once per test session)."""
    return helpers.nyu_frame()


@pytest.fixture
def nyu_small():
    """NYU frame 0001 at 160x120, for tests that solve many times."""
    import cv2

    from pcseg.io.frames import Frame
    f = helpers.nyu_frame()
    color = cv2.resize(f.color, (160, 120), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(f.depth_m, (160, 120), interpolation=cv2.INTER_NEAREST)
    return Frame(color, depth, f.intrinsics.scaled(160, 120), name="nyu_small")
