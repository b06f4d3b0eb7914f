"""Fixtures of the pcseg.io tests: writers of the small image files the tests make."""

import cv2
import numpy as np
import pytest


def _write_png16(path, array):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.asarray(array, dtype=np.uint16))


def _write_color(path, h=6, w=8, value=100):
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.full((h, w, 3), value, np.uint8))


@pytest.fixture
def write_png16():
    """``write_png16(path, array)``: a 16-bit PNG, making its folder."""
    return _write_png16


@pytest.fixture
def write_color():
    """``write_color(path, h=6, w=8, value=100)``: a uniform colour image, making its folder."""
    return _write_color
