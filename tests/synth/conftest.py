"""Fixtures of the pcseg.synth tests: one furnished room and 320x240 Kinect intrinsics."""

import pytest

from pcseg import synth


@pytest.fixture(scope="module")
def room():
    return synth.make_room(5)


@pytest.fixture(scope="module")
def k320():
    return synth.kinect_intrinsics(320, 240)
