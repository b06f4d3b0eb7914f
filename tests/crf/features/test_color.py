"""Lab colour."""

import cv2
import numpy as np

from pcseg.crf.features.color import lab_color


def test_lab_in_place_equals_a_separate_buffer():
    rng = np.random.default_rng(11)
    color = rng.integers(0, 256, (37, 53, 3)).astype(np.uint8)
    expected = cv2.cvtColor(color.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    assert (lab_color(color) == expected).all()
