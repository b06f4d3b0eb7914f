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


@pytest.mark.parametrize("dtype", [np.int32, np.int64])
def test_the_inter_frame_tie_drops_labels_the_model_does_not_have(nyu_small, dtype):
    from pcseg.crf import models
    from pcseg.pipeline.frame import build_terms, frame_inputs
    cfg = LabelConfig()
    _, feats, _ = frame_inputs(nyu_small, cfg)
    model, labels0 = models.kmeans_init(feats.lab, feats.normals, feats.valid, 4)
    prev = np.where(feats.valid, labels0, -1).astype(dtype)
    tie = build_terms(feats, model, cfg, prev).ties[0]
    assert tie.name == "inter-frame" and tie.weight == cfg.beta3
    assert tie.labels.dtype == np.int32 and np.array_equal(tie.labels, prev)
    prev[:10] = 7   # a label the model does not have (a structure model lost a wall)
    tie = build_terms(feats, model, cfg, prev).ties[0]
    assert tie.labels.dtype == np.int32
    assert np.array_equal(tie.labels, np.where(prev < 4, prev, -1))
    assert (tie.labels[:10] == -1).all() and prev[0, 0] == 7   # the input is left alone
