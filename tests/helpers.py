"""Paths and helpers shared by the tests (imported as ``tests.helpers``)."""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data_samples"
NYU = SAMPLES / "nyu_0001"
SHARED = ROOT.parent / "shared" / "data"

# The NYU sample frame as ``pcseg label`` input options.
NYU_ARGS = ["--color", str(NYU / "rgb.png"), "--depth", str(NYU / "depth_filled.png"),
            "--depth-scale", "10000", "--intrinsics", str(NYU / "intrinsics.json")]


def pcseg(*args, timeout=300, cwd=ROOT):
    """Run the installed ``pcseg`` command as a user would (``python -m pcseg``)."""
    return subprocess.run([sys.executable, "-m", "pcseg", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@functools.cache
def nyu_frame():
    """NYU labeled frame 0001 at 640x480 (read once per test session)."""
    from pcseg.io import load_frame
    return load_frame(NYU / "rgb.png", NYU / "depth_filled.png", NYU / "intrinsics.json",
                      depth_scale=10000)


def random_terms(h, w, k, seed=0, invalid_frac=0.1):
    """Random finest-level energy terms of an ``h`` x ``w`` grid with ``k`` labels."""
    import numpy as np

    from pcseg.crf.energy import EnergyTerms
    rng = np.random.default_rng(seed)
    valid = rng.random((h, w)) > invalid_frac
    unary = rng.random((h, w, k)).astype(np.float32) * 4
    wr = (rng.random((h, w - 1)) * (valid[:, :-1] & valid[:, 1:])).astype(np.float32)
    wd = (rng.random((h - 1, w)) * (valid[:-1] & valid[1:])).astype(np.float32)
    return EnergyTerms(unary, wr, wd, valid)
