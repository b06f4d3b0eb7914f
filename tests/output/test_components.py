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


def _components_by_scipy(labels):
    """An independent reference: scipy.ndimage.label per label value, then the documented
    numbering (decreasing size, ties by the first pixel in raster order)."""
    from scipy import ndimage

    comps = []
    for value in np.unique(labels[labels >= 0]):
        ids, n = ndimage.label(labels == value)  # the default structure is 4-connected
        for i in range(1, n + 1):
            where = np.flatnonzero(ids == i)
            comps.append((-where.size, where[0], where))
    out = np.full(labels.size, -1, np.int32)
    for rank, (_, _, where) in enumerate(sorted(comps, key=lambda c: c[:2])):
        out[where] = rank
    return out.reshape(labels.shape)


def test_label_components_match_an_independent_labeling():
    rng = np.random.default_rng(3)
    for shape, k in (((40, 50), 3), ((31, 17), 6), ((1, 30), 2), ((25, 1), 2)):
        labels = rng.integers(-1, k, shape).astype(np.int32)
        # Some larger blobs too, so that sizes differ.
        labels[: shape[0] // 2, : shape[1] // 2] = 0
        assert np.array_equal(label_components(labels), _components_by_scipy(labels))
