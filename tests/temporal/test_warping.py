"""Warping the previous labels into the current frame, and the clique modes."""

import numpy as np
import pytest

from pcseg.cloud.organized import organized_cloud
from pcseg.compiled import use_backend
from pcseg.errors import InputError
from pcseg.io import Intrinsics, open_sequence
from pcseg.temporal import Motion, estimate_motion, previous_labels, warp_labels
from tests.helpers import SAMPLES

INTR = Intrinsics(80, 60, 70.0, 70.0, 39.5, 29.5)


def fronto_parallel(z_m):
    v, u = np.mgrid[0:60, 0:80].astype(np.float32)
    pts = np.stack([(u - INTR.cx) / INTR.fx * z_m, (v - INTR.cy) / INTR.fy * z_m,
                    np.full_like(u, z_m)], axis=2)
    return pts, np.full((60, 80), z_m, np.float32)


def test_identity_warp_keeps_labels(backend):
    pts, depth = fronto_parallel(2.0)
    labels = (np.arange(80)[None, :] // 20).repeat(60, axis=0).astype(np.int32)
    warped = warp_labels(labels, pts, np.eye(4), INTR, depth)
    assert (warped == labels).all()


def test_translation_shifts_labels_by_the_projected_amount(backend):
    pts, depth = fronto_parallel(2.0)
    labels = (np.arange(80)[None, :] // 20).repeat(60, axis=0).astype(np.int32)
    T = np.eye(4)
    T[0, 3] = 2.0 * 10 / INTR.fx  # the scene moves 10 pixels to the right in the image
    warped = warp_labels(labels, pts, T, INTR, depth)
    assert (warped[:, 10:] == labels[:, :-10]).all()
    assert (warped[:, :10] == -1).all()   # newly seen pixels get no clique


def test_occluded_and_disagreeing_depth_get_no_clique(backend):
    pts, depth = fronto_parallel(2.0)
    labels = np.zeros((60, 80), np.int32)
    cur = depth.copy()
    cur[20:40, 20:40] = 1.0  # something new in front of the old surface
    cur[0:5] = 0.0            # no depth
    warped = warp_labels(labels, pts, np.eye(4), INTR, cur)
    assert (warped[20:40, 20:40] == -1).all() and (warped[0:5] == -1).all()
    assert (warped[45:] == 0).all()


def test_clique_modes(backend):
    pts, depth = fronto_parallel(2.0)
    lab = np.ones((60, 80), np.int32)
    assert previous_labels("none", lab, pts, None, INTR, depth) is None
    assert (previous_labels("same-pixel", lab, pts, None, INTR, depth) == lab).all()
    failed = Motion(np.eye(4), "identity", False, 0.0)
    assert (previous_labels("warped", lab, pts, failed, INTR, depth) == lab).all()
    with pytest.raises(InputError, match="warped, same-pixel, none"):
        previous_labels("optical-flow", lab, pts, None, INTR, depth)


def test_warp_fast_and_reference_agree(numba_backend):
    frames = list(open_sequence(SAMPLES / "sevenscenes_3"))
    cloud = organized_cloud(frames[0].depth_m, frames[0].intrinsics)
    labels = np.where(cloud.valid, (np.arange(640)[None, :] // 64) % 5, -1).astype(np.int32)
    labels = np.broadcast_to(labels, cloud.valid.shape).copy()
    T = estimate_motion(frames[0], frames[2]).transform
    fast = warp_labels(labels, cloud.points, T, frames[2].intrinsics, frames[2].depth_m)
    with use_backend("numpy"):
        ref = warp_labels(labels, cloud.points, T, frames[2].intrinsics, frames[2].depth_m)
    # Float rounding at pixel centres may move a few points to the neighbouring pixel.
    assert (fast == ref).mean() > 0.995
    assert (fast >= 0).mean() == pytest.approx((ref >= 0).mean(), abs=0.005)
