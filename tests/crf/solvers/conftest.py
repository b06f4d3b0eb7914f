"""The energy terms of a real frame, shared by the solver tests."""

import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.crf import models
from pcseg.crf.features import compute_features
from pcseg.pipeline.frame import LabelConfig, build_terms


@pytest.fixture(scope="package")
def real_terms():
    """Energy terms of the real NYU frame at 640x480 with a k-means model."""
    from tests.helpers import nyu_frame as _nyu_frame
    f = _nyu_frame()
    cloud = organized_cloud(f.depth_m, f.intrinsics)
    feats = compute_features(f.color, cloud)
    model, init = models.kmeans_init(feats.lab, feats.normals, feats.valid, 5, seed=0)
    return build_terms(feats, model, LabelConfig()), init
