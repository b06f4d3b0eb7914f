"""Gravity-aware per-pixel features (pcseg.crf.features.geometry) on a synthetic room."""

import numpy as np
import pytest

from pcseg import synth
from pcseg.cloud import GravityEstimate
from pcseg.crf.features.geometry import (
    DEFAULT_CAMERA_HEIGHT_M,
    GEOMETRY_FEATURES,
    frame_features,
    gravity_features,
)
from pcseg.errors import InputError
from pcseg.evaluation.training import lab_and_normals


@pytest.fixture(scope="module")
def room():
    sf = next(synth.make_sequence(4, 1, 160, 120))
    lab, normals, valid, points = lab_and_normals(sf.frame)
    return sf, lab, normals, valid, points


def test_floor_ceiling_and_walls_where_they_are(room):
    sf, lab, normals, valid, points = room
    x, gravity = frame_features(lab, points, normals, valid)
    assert x.shape == (120, 160, len(GEOMETRY_FEATURES)) and x.dtype == np.float32
    assert gravity.floor_plane is not None
    col = {n: i for i, n in enumerate(GEOMETRY_FEATURES)}
    cls = sf.classes
    floor, ceiling, wall = (valid & (cls == c) for c in (1, 2, 3))
    assert floor.sum() > 100 and wall.sum() > 100
    assert np.median(np.abs(x[floor, col["height_m"]])) < 0.05
    assert np.median(x[floor, col["normal_up"]]) > 0.95
    assert np.median(np.abs(x[wall, col["normal_up"]])) < 0.1
    if ceiling.sum() > 50:
        assert np.median(x[ceiling, col["normal_up"]]) < -0.9
        assert np.median(x[ceiling, col["height_m"]]) > 2.0
    assert np.allclose(x[valid, col["depth_m"]], points[valid, 2])
    assert np.allclose(x[valid, :3], lab[valid])
    assert (x[~valid] == 0).all()
    r = x[:, :, col["row"]]
    assert r[valid].min() >= 0 and r[valid].max() <= 1 and np.all(np.diff(r[:, 0]) >= 0)


def test_context_mean_and_texture(room):
    _, lab, normals, valid, points = room
    flat = np.full_like(lab, 50.0)
    g = GravityEstimate(np.array([0.0, -1.0, 0.0]))
    x = gravity_features(flat, points, normals, valid, g)
    col = {n: i for i, n in enumerate(GEOMETRY_FEATURES)}
    assert np.allclose(x[valid, col["L_mean"]], 50.0, atol=1e-3)
    assert np.allclose(x[valid, col["L_std"]], 0.0, atol=1e-2)
    # Without a floor plane, heights are camera-relative plus the assumed camera height.
    assert np.allclose(x[valid, col["height_m"]], -points[valid, 1] + DEFAULT_CAMERA_HEIGHT_M,
                       atol=1e-4)


def test_shapes_are_checked(room):
    _, lab, normals, valid, points = room
    g = GravityEstimate(np.array([0.0, -1.0, 0.0]))
    with pytest.raises(InputError, match="points has shape"):
        gravity_features(lab, points[:5], normals, valid, g)
    with pytest.raises(InputError, match="context_fraction"):
        gravity_features(lab, points, normals, valid, g, context_fraction=0.0)


def test_structure_channels_say_floor_wall_and_other_where_they_are(room):
    from pcseg.crf.features.geometry import NO_WALL_OFFSET_M, STRUCTURE_FEATURES

    sf, lab, normals, valid, points = room
    plain, _ = frame_features(lab, points, normals, valid)
    x, _ = frame_features(lab, points, normals, valid, structure=True)
    s = [GEOMETRY_FEATURES.index(f) for f in STRUCTURE_FEATURES]
    assert (plain[..., s] == 0).all()                     # not asked for: not computed
    assert np.array_equal(plain[..., :s[0]], x[..., :s[0]])
    floor_c, _, wall_c, offset = (x[..., i] for i in s)
    floor, wall, other = (valid & (sf.classes == c) for c in (1, 3, 4))
    # < 0 where the structure mode prefers the class over other, > 0 where it does not.
    assert np.median(floor_c[floor]) < 0 < np.median(floor_c[wall | other])
    assert np.median(wall_c[wall]) < 0 < np.median(wall_c[floor])
    assert np.median(np.abs(offset[wall])) < 0.1          # walls lie on the layout walls
    assert np.median(offset[other]) > 0.1                 # furniture stands in front
    assert np.abs(offset).max() <= NO_WALL_OFFSET_M and (x[~valid] == 0).all()
