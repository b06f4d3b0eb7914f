"""Connected regions of a label map (:mod:`pcseg.output.components`)."""

import numpy as np

from pcseg.output.components import label_components


def test_label_components_hand_made():
    labels = np.array([[0, 0, 1, 1, -1],
                       [0, 1, 1, 0, 0],
                       [2, 0, -1, 0, 0],
                       [2, 2, 0, 0, 1]], np.int32)
    # 4-connectivity: the 0 at (2, 1) touches the big 0 region only diagonally.
    # Sizes 6, 4, 3, 3, 1, 1; ties are numbered in raster order of their first pixel.
    expected = np.array([[2, 2, 1, 1, -1],
                         [2, 1, 1, 0, 0],
                         [3, 4, -1, 0, 0],
                         [3, 3, 0, 0, 5]], np.int32)
    comp = label_components(labels)
    assert comp.dtype == np.int32
    assert np.array_equal(comp, expected)
    small_dropped = np.where(np.isin(expected, [4, 5]), -1, expected)
    assert np.array_equal(label_components(labels, min_pixels=3), small_dropped)
    assert (label_components(np.full((3, 3), -1, np.int32)) == -1).all()
