"""Fixtures of the output tests: a small hand-made label map."""

import numpy as np
import pytest


@pytest.fixture
def blocks():
    """A 40x60 map: label 0 left, 1 right top, 2 right bottom, a 3x3 island of 1, -1 holes."""
    labels = np.zeros((40, 60), np.int32)
    labels[:20, 30:] = 1
    labels[20:, 30:] = 2
    labels[5:8, 5:8] = 1          # an island of label 1 inside label 0
    labels[::7, ::9] = -1         # scattered invalid pixels
    return labels
