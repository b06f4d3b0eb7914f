"""Argument checks of the output writers (:mod:`pcseg.output.checks`)."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.output.checks import FLOAT, check_array, check_labels


def test_check_array_names_observed_and_expected():
    points = np.zeros((5, 3), np.float32)
    assert check_array("points", points, ("N", 3), FLOAT, "float") is points
    with pytest.raises(InputError, match=r"points has shape \(5, 2\) and dtype float32; "
                                         r"expected \(N, 3\) float"):
        check_array("points", points[:, :2], ("N", 3), FLOAT, "float")
    with pytest.raises(InputError, match="dtype int64"):
        check_array("points", points.astype(np.int64), ("N", 3), FLOAT, "float")


def test_check_labels_casts_to_int32_and_checks_the_range():
    labels = check_labels(np.array([[0, -1], [2, 1]], np.int64))
    assert labels.dtype == np.int32
    with pytest.raises(InputError, match=r"prev range from -2 to 1"):
        check_labels(np.array([[-2, 1]]), name="prev")
