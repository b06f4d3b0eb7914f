import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data_samples"
NYU = SAMPLES / "nyu_0001"
SHARED = ROOT.parent / "shared" / "data"


@functools.lru_cache(maxsize=None)
def _nyu_frame():
    from pcseg.io.frames import load_frame
    return load_frame(NYU / "rgb.png", NYU / "depth_filled.png", NYU / "intrinsics.json",
                      depth_scale=10000)


@pytest.fixture
def nyu_frame():
    """NYU labeled frame 0001 at 640x480 (read once per test session)."""
    return _nyu_frame()


@pytest.fixture
def nyu_small():
    """NYU frame 0001 at 160x120, for tests that solve many times."""
    import cv2
    from pcseg.io.frames import Frame
    f = _nyu_frame()
    color = cv2.resize(f.color, (160, 120), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(f.depth_m, (160, 120), interpolation=cv2.INTER_NEAREST)
    return Frame(color, depth, f.intrinsics.scaled(160, 120), name="nyu_small")
