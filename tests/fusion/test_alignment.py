"""The map frame: z up, floor at z = 0, walls along the axes."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pcseg.fusion import map_alignment, rotate_vectors, transform_points


def _box_room(rng, n=4000):
    """Points and inward normals of a 4 x 3 x 2.5 m box room, floor z = 0, z up."""
    pts, nrm = [], []
    for axis, value, normal in ((2, 0.0, (0, 0, 1)), (0, -2.0, (1, 0, 0)), (0, 2.0, (-1, 0, 0)),
                                (1, -1.5, (0, 1, 0)), (1, 1.5, (0, -1, 0))):
        p = rng.uniform([-2, -1.5, 0], [2, 1.5, 2.5], (n, 3))
        p[:, axis] = value
        pts.append(p)
        nrm.append(np.tile(normal, (n, 1)))
    return np.concatenate(pts), np.concatenate(nrm).astype(float)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (12, -5, 40), (-80, 3, 170)])
def test_a_turned_and_shifted_room_comes_back_level_with_the_floor_at_zero(tilt):
    rng = np.random.default_rng(0)
    pts, nrm = _box_room(rng)
    world_from_room = np.eye(4)
    world_from_room[:3, :3] = Rotation.from_euler("xyz", tilt, degrees=True).as_matrix()
    world_from_room[:3, 3] = (0.3, -1.2, 0.8)
    w_pts = transform_points(world_from_room, pts)
    w_nrm = rotate_vectors(world_from_room, nrm)
    up_true = world_from_room[:3, :3] @ [0, 0, 1]
    # A rough hint (as from the frames' gravity), 8 degrees off.
    hint = Rotation.from_euler("x", 8, degrees=True).apply(up_true)
    cams = transform_points(world_from_room, np.array([[0, 0, 1.4], [0.5, 0.2, 1.5]]))
    al = map_alignment(w_pts, w_nrm, hint, cams)
    assert al.floor_found
    assert np.allclose(al.gravity, up_true, atol=1e-3)
    m_pts = transform_points(al.map_from_world, w_pts)
    m_nrm = rotate_vectors(al.map_from_world, w_nrm)
    floor = np.abs(nrm[:, 2]) > 0.9
    assert np.abs(m_pts[floor, 2]).max() < 1e-3
    assert np.allclose(m_pts[~floor, 2].max(), 2.5, atol=1e-2)
    # Walls along the axes: every wall normal is +-x or +-y.
    walls = m_nrm[~floor]
    assert np.abs(walls[:, :2]).max(axis=1).min() > math.cos(math.radians(1))


def test_without_a_floor_z_zero_is_the_lowest_surface():
    rng = np.random.default_rng(1)
    pts, nrm = _box_room(rng)
    walls = np.abs(nrm[:, 2]) < 0.5
    al = map_alignment(pts[walls] + [0, 0, 5.0], nrm[walls], np.array([0, 0, 1.0]),
                       np.array([[0, 0, 6.4]]))
    assert not al.floor_found
    z = transform_points(al.map_from_world, pts[walls] + [0, 0, 5.0])[:, 2]
    assert abs(np.percentile(z, 0.5)) < 1e-6
