"""pcseg.pipeline.frame: which pixels the CRF labels."""

import cv2
import numpy as np
import pytest

from pcseg.io import Frame, load_frame
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.modes import mode_model
from tests.helpers import NYU


@pytest.fixture(scope="module")
def raw_small():
    """NYU 0001 with its raw depth (about 24 % holes) at 160x120."""
    f = load_frame(NYU / "rgb.png", NYU / "depth_raw.png", NYU / "intrinsics.json",
                   depth_scale=10000)
    color = cv2.resize(f.color, (160, 120), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(f.depth_m, (160, 120), interpolation=cv2.INTER_NEAREST)
    return Frame(color, depth, f.intrinsics.scaled(160, 120), name="raw_small")


@pytest.mark.parametrize("labels", ["segments", "structure"])
def test_every_pixel_with_depth_gets_a_label(raw_small, labels):
    has_depth = raw_small.depth_m > 0
    assert 0.6 < has_depth.mean() < 0.9
    config = LabelConfig(levels=2)
    mode = mode_model(raw_small, config, labels)
    result = label_frame(raw_small, config, model=mode.model, inputs=mode.inputs)
    # Beside the holes too (their raw normals are undefined): labeled from the window.
    assert (result.labels[has_depth] >= 0).all()
    assert (result.labels[~has_depth] == -1).all()
    assert len(np.unique(result.labels[has_depth])) > 2
