"""pcseg.synth.render: ray-cast frames against an independent ray caster; noise; normals.

The ground truth is checked against an independent ray caster written here with numpy:
the room is convex, so a ray from inside leaves it through the nearest plane it moves
towards; boxes are intersected with the slab method.
"""

import math

import numpy as np
import pytest

from pcseg import synth
from pcseg.errors import InputError


def pixel_rays(pose, intrinsics):
    """World ray directions (H, W, 3) with camera z component 1, and the origin."""
    k = intrinsics
    u, v = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height, dtype=np.float64))
    d_cam = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)
    return pose[:3, 3], d_cam @ pose[:3, :3].T


def analytic_cast(room, pose, intrinsics):
    """Independent ray cast: z depth (H, W) and instance id (H, W) of the first hit."""
    o, d = pixel_rays(pose, intrinsics)
    best_t = np.full(d.shape[:2], np.inf)
    best_inst = np.zeros(d.shape[:2], np.int64)
    for inst, plane in room.planes.items():
        n, off = plane[:3], plane[3]
        nd = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -(n @ o + off) / nd
        t = np.where(nd < 0, t, np.inf)
        closer = t < best_t
        best_t[closer], best_inst[closer] = t[closer], inst
    for b in room.boxes:
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        rot = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # world -> box axes
        o_l = rot @ (o - np.array([*b.center_xy_m, b.base_z_m]))
        d_l = d @ rot.T
        lo = np.array([-b.size_m[0] / 2, -b.size_m[1] / 2, 0.0])
        hi = np.array([b.size_m[0] / 2, b.size_m[1] / 2, b.size_m[2]])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - o_l) / d_l, (hi - o_l) / d_l
        t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
        t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
        ok = (t_near <= t_far) & (t_near > 0) & (t_near < best_t)
        best_t[ok], best_inst[ok] = t_near[ok], b.instance
    return best_t, best_inst


def corner_view(room):
    """A pose at the free disk looking at the farthest floor corner (near and far depths)."""
    c = room.free_center_m
    far = room.footprint_m[np.argmax(np.linalg.norm(room.footprint_m - c, axis=1))]
    return synth.look_at((*c, 1.4), (*far, 0.4))


def test_same_seed_same_frame_different_seed_different_noise(k320):
    a, b = synth.make_room(7), synth.make_room(7)
    pose = corner_view(a)
    f1 = synth.render_frame(a, pose, k320, seed=3)
    f2 = synth.render_frame(b, pose, k320, seed=3)
    for name in ("color", "depth_m"):
        assert np.array_equal(getattr(f1.frame, name), getattr(f2.frame, name))
    for name in ("classes", "instances", "normals", "depth_true_m"):
        assert np.array_equal(getattr(f1, name), getattr(f2, name))
    f3 = synth.render_frame(a, pose, k320, seed=4)
    assert not np.array_equal(f1.frame.depth_m, f3.frame.depth_m)
    assert not np.array_equal(f1.frame.color, f3.frame.color)
    assert np.array_equal(f1.classes, f3.classes)  # labels do not depend on the noise


def test_exact_depth_and_labels_match_independent_ray_cast(room, k320):
    poses = [corner_view(room), *synth.make_trajectory(room, 40, seed=5)[::13]]
    for pose in poses:
        sf = synth.render_frame(room, pose, k320, seed=0, noise=False)
        depth = sf.frame.depth_m
        assert depth.dtype == np.float32 and depth.shape == (240, 320)
        assert np.array_equal(depth, sf.depth_true_m)
        t, inst = analytic_cast(room, pose, k320)
        agree = inst == sf.instances
        assert agree.mean() > 0.995  # disagreements only on edges, within float32 rounding
        assert np.abs(depth[agree] - t[agree]).max() < 1e-3
        assert np.array_equal(sf.classes, room.instance_classes[sf.instances])

        # By hand against the floor plane z = 0: depth is z along the optical axis.
        floor = sf.classes == synth.FLOOR
        assert floor.sum() > 500
        o, d = pixel_rays(pose, k320)
        z_floor = -o[2] / d[..., 2]
        assert np.abs(depth[floor] - z_floor[floor]).max() < 1e-3
        ray_length = z_floor * np.linalg.norm(d, axis=-1)
        assert np.abs(depth[floor] - ray_length[floor]).max() > 0.05  # not the ray length


def test_normals_and_up_vector(room, k320):
    pose = corner_view(room)
    sf = synth.render_frame(room, pose, k320, seed=0, noise=False)
    assert np.allclose(sf.up_camera, pose[:3, :3].T @ [0, 0, 1])
    assert abs(np.linalg.norm(sf.up_camera) - 1) < 1e-12
    floor, wall = sf.classes == synth.FLOOR, sf.classes == synth.WALL
    assert (sf.normals[floor] @ sf.up_camera).min() > 0.9999
    assert np.abs(sf.normals[wall] @ sf.up_camera).max() < 1e-4
    assert np.allclose(sf.normals_world[floor], [0, 0, 1], atol=1e-4)
    # Normals face the camera: their dot product with the viewing ray is negative.
    _, d = pixel_rays(np.eye(4), k320)
    hit = sf.classes > 0
    assert ((sf.normals * d).sum(-1)[hit] < 0).all()
    # Walls have the plane normal of their instance.
    for w in np.unique(sf.instances[wall]):
        assert np.allclose(sf.normals_world[sf.instances == w], room.planes[w][:3], atol=1e-4)


def test_depth_noise_grows_with_distance_as_modelled(room, k320):
    pose = corner_view(room)
    exact = synth.render_frame(room, pose, k320, seed=0, noise=False)
    noisy = synth.render_frame(room, pose, k320, seed=1, noise=True)
    model = synth.NoiseModel()
    z, zn = exact.frame.depth_m.astype(np.float64), noisy.frame.depth_m.astype(np.float64)
    assert np.array_equal(noisy.depth_true_m, exact.depth_true_m)
    valid = zn > 0
    assert 0.005 < 1 - valid.mean() < 0.3  # some holes, not too many
    assert np.allclose(zn[valid] * 1000, np.round(zn[valid] * 1000), atol=1e-3)  # mm steps
    _, d = pixel_rays(np.eye(4), k320)
    cos_inc = -(exact.normals * d).sum(-1) / np.linalg.norm(d, axis=-1)
    inc = np.arccos(np.clip(cos_inc, 0, 1))
    resid = zn - z
    edges = np.quantile(z[valid], [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    stds, expected, mean_z = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = valid & (z >= lo) & (z < hi)
        stds.append(resid[sel].std())
        expected.append(np.sqrt(np.mean(model.sigma_m(z[sel], inc[sel]) ** 2) + 1e-6 / 12))
        mean_z.append(z[sel].mean())
    stds, expected = np.array(stds), np.array(expected)
    assert mean_z[-1] - mean_z[0] > 1.5, mean_z
    assert np.all(np.diff(stds) > 0), stds
    assert stds[-1] > 2 * stds[0]
    assert np.all(np.abs(stds / expected - 1) < 0.2), (stds, expected)
    # Holes at grazing incidence, and on the far side of depth discontinuities.
    grazing = (inc > np.radians(model.max_incidence_deg)) & (exact.classes > 0)
    assert (zn[grazing] == 0).all()


def test_projector_shadow_makes_holes_beside_objects(k320):
    room = synth.make_room(0, n_pictures=0, n_objects=0)
    box = max(room.boxes, key=lambda b: b.size_m[2])
    eye = np.array([*room.free_center_m, 1.4])
    sf = synth.render_frame(room, synth.look_at(eye, (*box.center_xy_m, box.top_z_m * 0.5)),
                            k320, seed=0, noise=synth.NoiseModel(dropout_fraction=0,
                                                                 dropout_blobs=0, edge_jump=0))
    holes = (sf.frame.depth_m == 0) & (sf.classes > 0)
    assert holes.any()
    # Every hole here is a projector shadow or grazing: the projector (+x) side of an
    # object edge, i.e. some pixel to the right in the same row is nearer.
    rows, cols = np.nonzero(holes)
    z = sf.depth_true_m
    nearer_right = [(z[r, c + 1:c + 40] < z[r, c] - 0.05).any() for r, c in zip(rows, cols)]
    _, d = pixel_rays(np.eye(4), k320)
    cos_inc = -(sf.normals * d).sum(-1) / np.linalg.norm(d, axis=-1)
    grazing = cos_inc[rows, cols] < math.cos(math.radians(78)) + 1e-3
    assert np.all(np.array(nearer_right) | grazing)


def test_looking_up_shows_the_ceiling():
    (sf,) = synth.make_sequence(4, 1, 160, 120, noise=False,
                                trajectory_options={"pitch_down_deg": -20.0})
    ceiling = sf.classes == synth.CEILING
    assert ceiling.mean() > 0.05
    assert (sf.normals[ceiling] @ sf.up_camera).max() < -0.9999
    o, d = pixel_rays(sf.frame.pose, sf.frame.intrinsics)
    room = synth.make_room(4)
    z_ceiling = (room.height_m - o[2]) / d[..., 2]
    assert np.abs(sf.frame.depth_m[ceiling] - z_ceiling[ceiling]).max() < 1e-3


def test_bad_render_input_raises_input_error(room, k320):
    with pytest.raises(InputError, match="pose"):
        synth.render_frame(room, np.eye(3), k320)
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(InputError, match="rotation"):
        synth.render_frame(room, bad, k320)
    with pytest.raises(InputError, match="intrinsics"):
        synth.render_frame(room, np.eye(4), (320, 240))
    with pytest.raises(InputError, match="noise"):
        synth.render_frame(room, np.eye(4), k320, noise="kinect")
    with pytest.raises(InputError, match="room"):
        synth.render_frame("room", np.eye(4), k320)
