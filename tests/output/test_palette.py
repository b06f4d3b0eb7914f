"""Label colours and names (:mod:`pcseg.output.palette`)."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.output import palette


def test_palette_is_fixed_distinct_and_extends():
    p20, p50 = palette.label_palette(20), palette.label_palette(50)
    assert p20.shape == (20, 3) and p20.dtype == np.uint8
    assert np.array_equal(p50[:20], p20)
    assert np.array_equal(palette.label_palette(50), p50)
    assert len(np.unique(p50, axis=0)) == 50
    assert not (np.abs(p50.astype(int) - palette.INVALID_RGB).sum(axis=1) == 0).any()
    with pytest.raises(InputError, match="n_labels"):
        palette.label_palette(-1)


def test_colorize_uses_palette_and_grey_for_invalid(blocks):
    rgb = palette.colorize(blocks)
    colors = palette.label_palette(3)
    assert rgb.shape == (40, 60, 3) and rgb.dtype == np.uint8
    assert (rgb[blocks == -1] == palette.INVALID_RGB).all()
    for k in range(3):
        assert (rgb[blocks == k] == colors[k]).all()
    with pytest.raises(InputError, match=r"shape \(40, 60, 1\).*expected \(H, W\) integer"):
        palette.colorize(blocks[..., None])
    with pytest.raises(InputError, match="-1 for invalid"):
        palette.colorize(blocks - 2)


def test_label_name_falls_back_to_the_id():
    assert palette.label_name(["floor", "wall"], 1) == "wall"
    assert palette.label_name({0: "floor"}, 0) == "floor"
    assert palette.label_name({0: "floor"}, 3) == "label 3"
    assert palette.label_name(["floor"], 2) == "label 2"
    assert palette.label_name(None, 0) == "label 0"
    assert palette.label_name(["floor"], -1) == "unlabeled"


def test_colorize_commutes_with_subsampling():
    # The sequence's timeline paints its thumbnails after subsampling: a label's colour
    # must not depend on the labels present (here the largest one is not in the sample).
    labels = np.full((8, 8), -1, np.int32)
    labels[::4, ::4] = [[0, 3], [21, -1]]
    labels[1, 1] = 30
    sub = labels[::4, ::4]
    assert sub.max() < labels.max()
    assert np.array_equal(palette.colorize(sub), palette.colorize(labels)[::4, ::4])
