"""Fixtures shared by every test folder; plain helpers live in :mod:`tests.helpers`."""

import signal

import pytest

from pcseg import compiled
from tests import helpers


def pytest_configure(config):
    # A shell without job control starts background commands with Ctrl-C ignored
    # (`make test &`), and the commands they start inherit that: the tests that interrupt
    # a run, or deliver a held Ctrl-C, then saw none. Tests run as from a terminal.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def nyu_frame():
    """NYU labeled frame 0001 at 640x480 (read once per test session)."""
    return helpers.nyu_frame()


@pytest.fixture
def nyu_small():
    """NYU frame 0001 at 160x120, for tests that solve many times."""
    import cv2

    from pcseg.io import Frame
    f = helpers.nyu_frame()
    color = cv2.resize(f.color, (160, 120), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(f.depth_m, (160, 120), interpolation=cv2.INTER_NEAREST)
    return Frame(color, depth, f.intrinsics.scaled(160, 120), name="nyu_small")


@pytest.fixture(params=compiled.BACKENDS)
def backend(request):
    """Each backend of :mod:`pcseg.compiled` in turn, entered for the test (numba skips
    when it is not installed or ``PCSEG_NO_NUMBA`` is set)."""
    if request.param not in compiled.available_backends():
        pytest.skip("numba not installed or disabled by PCSEG_NO_NUMBA")
    with compiled.use_backend(request.param):
        yield request.param


@pytest.fixture
def numba_backend():
    """The compiled backend entered for the test, for tests that compare it with
    ``use_backend("numpy")``; skips without numba."""
    if not compiled.AVAILABLE:
        pytest.skip("numba not installed or disabled by PCSEG_NO_NUMBA")
    with compiled.use_backend("numba"):
        yield "numba"


@pytest.fixture(scope="session")
def synth_capture(tmp_path_factory):
    """A small synthetic capture on disk and its room: (folder, room); see
    :func:`tests.helpers.synth_capture`."""
    return helpers.synth_capture(tmp_path_factory.mktemp("synth_capture") / "capture")
