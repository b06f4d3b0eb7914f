import numpy as np
import pytest

from pcseg.cloud.organized import (
    cloud_from_maps,
    organized_cloud,
    orient_and_mask,
    smooth_normals,
)
from pcseg.compiled import use_backend
from pcseg.io import Intrinsics


def plane_depth(normal, offset_m, intr):
    """Depth of the plane n . p = d seen by a pinhole camera (z along the optical axis)."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float64)
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=2)
    z = offset_m / (rays @ normal)
    return z.astype(np.float32)


@pytest.mark.parametrize("tilt_deg,axis", [(0, "x"), (25, "x"), (40, "y"), (60, "x")])
@pytest.mark.parametrize("smooth", [0, 9])
def test_tilted_planes_give_true_normals(backend, tilt_deg, axis, smooth):
    intr = Intrinsics(160, 120, 140.0, 140.0, 79.5, 59.5)
    t = np.radians(tilt_deg)
    if axis == "x":
        n = np.array([0, np.sin(t), -np.cos(t)])
    else:
        n = np.array([np.sin(t), 0, -np.cos(t)])
    depth = plane_depth(n, -2.0, intr)  # n . p = -2: the plane faces the camera
    cloud = organized_cloud(depth, intr, bilateral_kernel_px=5, normal_smooth_px=smooth)
    inner = np.zeros_like(cloud.valid)
    inner[5:-5, 5:-5] = True
    m = cloud.valid & inner
    assert m.sum() > 0.9 * inner.sum()
    ang = np.degrees(np.arccos(np.clip(cloud.normals[m] @ n, -1, 1)))
    assert ang.max() < 2.0
    # Points lie on the plane.
    assert np.abs(cloud.points[m] @ n + 2.0).max() < 1e-3


def test_normals_face_camera_and_invalid_pixels_stay_on_grid(backend):
    intr = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)
    depth = np.full((48, 64), 1.5, np.float32)
    depth[10:20, 10:20] = 0.0
    cloud = organized_cloud(depth, intr)
    assert cloud.points.shape == (48, 64, 3) and cloud.normals.shape == (48, 64, 3)
    assert not cloud.valid[12:18, 12:18].any()
    assert (cloud.points[~cloud.valid] == 0).all()
    v = cloud.valid
    assert (np.einsum("nc,nc->n", cloud.normals[v], cloud.points[v]) < 0).all()
    assert np.allclose(np.linalg.norm(cloud.normals[v], axis=1), 1.0, atol=1e-5)


def test_every_pixel_with_depth_gets_a_smoothed_normal(backend):
    # Open3D's raw normals need the right and lower neighbours: the last row and column
    # and the pixels beside a hole have none. With averaging they take their window's.
    intr = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)
    depth = np.full((48, 64), 1.5, np.float32)
    depth[10:20, 10:20] = 0.0
    depth[30, 40] = 0.0
    cloud = organized_cloud(depth, intr, normal_smooth_px=9)
    assert (cloud.valid == (depth > 0)).all()
    assert np.allclose(cloud.normals[cloud.valid] @ np.array([0, 0, -1.0]), 1.0, atol=1e-3)
    raw = organized_cloud(depth, intr, normal_smooth_px=0)
    assert not raw.valid[-1].any() and raw.valid.sum() < cloud.valid.sum()


def test_read_only_depth_is_left_alone_and_outputs_are_independent(backend):
    intr = Intrinsics(64, 48, 60.0, 60.0, 31.5, 23.5)
    depth = np.full((48, 64), 1.5, np.float32)
    depth[5:9, 5:9] = 0.0
    depth.flags.writeable = False
    a = organized_cloud(depth, intr)
    b = organized_cloud(depth, intr)
    assert (depth[5:9, 5:9] == 0).all() and (depth[20:, 20:] == 1.5).all()
    for arr in (a.points, a.normals, a.valid):
        assert arr.flags.writeable and arr.flags.c_contiguous
    # The arrays are each call's own: writing one leaves the other call's result intact.
    a.normals[...] = 7.0
    a.points[...] = 7.0
    assert np.allclose(np.linalg.norm(b.normals[b.valid], axis=1), 1.0, atol=1e-5)
    assert not np.shares_memory(a.points, b.points) and not np.shares_memory(a.normals, depth)


@pytest.mark.parametrize("smooth", [9, 4, 2, 0])
def test_organized_cloud_fast_and_reference_agree(numba_backend, nyu_frame, smooth):
    f = nyu_frame
    fast = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=smooth)
    with use_backend("numpy"):
        ref = organized_cloud(f.depth_m, f.intrinsics, normal_smooth_px=smooth)
    assert (fast.valid == ref.valid).all()
    assert (fast.points == ref.points).all()
    np.testing.assert_allclose(fast.normals, ref.normals, atol=1e-5)
    assert fast.points.dtype == fast.normals.dtype == np.float32


def test_smoothed_cloud_kernel_matches_box_filter_on_odd_shapes(numba_backend):
    # Windows wider than the image, even windows (OpenCV's anchor), odd widths, holes.
    rng = np.random.default_rng(9)
    for h, w, window in ((7, 5, 9), (1, 13, 3), (12, 1, 4), (31, 27, 9), (20, 33, 2)):
        points = rng.normal(0, 1, (h, w, 3)).astype(np.float32)
        points[..., 2] = np.abs(points[..., 2]) + 0.5
        normals = rng.normal(0, 1, (h, w, 3)).astype(np.float32)
        normals[rng.random((h, w)) < 0.1] = np.nan
        depth = np.where(rng.random((h, w)) < 0.2, 0.0, points[..., 2]).astype(np.float32)
        with use_backend("numpy"):
            first = orient_and_mask(points, normals, depth > 0)
            # Every pixel with depth takes its window's averaged normal.
            ref = orient_and_mask(np.where((depth > 0)[..., None], points, 0.0),
                                  smooth_normals(first.normals, window), depth > 0)
        # The compiled path works in place, on copies here.
        fast = cloud_from_maps(points.copy(), normals.copy(), depth, window)
        assert (fast.valid == ref.valid).all()
        assert (fast.points == ref.points).all()
        np.testing.assert_allclose(fast.normals, ref.normals, atol=1e-5)


def test_orient_and_mask_fast_and_reference_agree(numba_backend):
    rng = np.random.default_rng(10)
    points = rng.normal(0, 1, (17, 23, 3)).astype(np.float32)
    points[0, 0] = np.inf
    normals = rng.normal(0, 1, (17, 23, 3)).astype(np.float32)
    normals[1, 1] = 0.0
    normals[2, 2, 1] = np.nan
    depth_valid = rng.random((17, 23)) > 0.2
    fast = orient_and_mask(points, normals, depth_valid)
    with use_backend("numpy"):
        ref = orient_and_mask(points, normals, depth_valid)
    assert (fast.valid == ref.valid).all() and (fast.points == ref.points).all()
    np.testing.assert_allclose(fast.normals, ref.normals, atol=1e-6)
