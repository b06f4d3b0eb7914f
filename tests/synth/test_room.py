"""Tests of the synthetic RGB-D benchmark (pcseg.synth).

The ground truth is checked against an independent ray caster written here with numpy:
the room is convex, so a ray from inside leaves it through the nearest plane it moves
towards; boxes are intersected with the slab method.
"""

import math

import cv2
import numpy as np
import pytest

from pcseg import synth
from pcseg.errors import InputError
from pcseg.io.frames import Intrinsics, read_color, read_depth, read_depth_raw, read_intrinsics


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


@pytest.fixture(scope="module")
def room():
    return synth.make_room(5)


@pytest.fixture(scope="module")
def k320():
    return synth.kinect_intrinsics(320, 240)


def corner_view(room):
    """A pose at the free disk looking at the farthest floor corner (near and far depths)."""
    c = room.free_center_m
    far = room.footprint_m[np.argmax(np.linalg.norm(room.footprint_m - c, axis=1))]
    return synth.look_at((*c, 1.4), (*far, 0.4))


def test_room_mesh_labels_and_planes_are_consistent(room):
    assert room.triangles.shape[1] == 3 and room.triangles.dtype == np.int32
    assert len(room.triangle_classes) == len(room.triangles) == len(room.triangle_instances)
    assert np.array_equal(room.up, [0, 0, 1])
    # Every planar instance's vertices lie on its plane, and the faces point into the room.
    v = room.vertices_m
    tri_n = np.cross(v[room.triangles[:, 1]] - v[room.triangles[:, 0]],
                     v[room.triangles[:, 2]] - v[room.triangles[:, 0]])
    tri_n /= np.linalg.norm(tri_n, axis=1, keepdims=True)
    for inst, plane in room.planes.items():
        sel = room.triangle_instances == inst
        assert sel.any()
        pts = v[room.triangles[sel].ravel()]
        assert np.abs(pts @ plane[:3] + plane[3]).max() < 1e-9
        assert np.allclose(tri_n[sel], plane[:3], atol=1e-9)
        assert room.instance_classes[inst] == room.triangle_classes[sel][0]
    assert room.instance_classes[synth.FLOOR_INSTANCE] == synth.FLOOR
    assert room.instance_classes[synth.CEILING_INSTANCE] == synth.CEILING
    assert all(room.instance_classes[w] == synth.WALL for w in room.wall_instances)
    assert np.allclose(room.planes[synth.FLOOR_INSTANCE], [0, 0, 1, 0])
    # Each wall its own instance; boxes are class "other", at least some rotated.
    assert len(set(room.wall_instances.tolist())) == len(room.footprint_m) >= 4
    assert room.boxes and all(room.instance_classes[b.instance] == synth.OTHER for b in room.boxes)
    yaws = np.array([b.yaw_rad for b in room.boxes])
    assert np.any(np.abs(np.sin(2 * yaws)) > 0.1), "expected some boxes not wall-aligned"


def test_polygon_room_has_oblique_walls():
    room = synth.make_room(11, shape="polygon")
    assert len(room.wall_instances) in (5, 6)
    normals = np.array([room.planes[w][:3] for w in room.wall_instances])
    oblique = np.min(np.abs(normals[:, :2]), axis=1) > 0.05
    assert oblique.any()
    assert np.allclose(normals[:, 2], 0)
    # The walls point inwards: the free disk centre is on their positive side.
    c = np.array([*room.free_center_m, 1.0])
    assert all(room.planes[w][:3] @ c + room.planes[w][3] > room.free_radius_m
               for w in room.wall_instances)


def test_same_seed_same_data_different_seed_different_data(k320):
    a, b, c = synth.make_room(7), synth.make_room(7), synth.make_room(8)
    assert np.array_equal(a.vertices_m, b.vertices_m)
    assert np.array_equal(a.triangle_instances, b.triangle_instances)
    assert np.array_equal(a.instance_colors, b.instance_colors)
    assert a.vertices_m.shape != c.vertices_m.shape or not np.allclose(a.vertices_m, c.vertices_m)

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

    s1 = list(synth.make_sequence(2, 2, 160, 120))
    s2 = list(synth.make_sequence(2, 2, 160, 120))
    s3 = list(synth.make_sequence(3, 2, 160, 120))
    for x, y in zip(s1, s2):
        assert np.array_equal(x.frame.pose, y.frame.pose)
        assert np.array_equal(x.frame.depth_m, y.frame.depth_m)
        assert np.array_equal(x.instances, y.instances)
    assert not np.allclose(s1[0].frame.pose, s3[0].frame.pose)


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


def test_sequence_classes_and_smooth_motion():
    frames = list(synth.make_sequence(4, 5, width=160, height=120))
    assert [f.index for f in frames] == list(range(5))
    assert [f.frame.name for f in frames] == [f"{i:06d}" for i in range(5)]
    assert np.allclose(np.diff([f.frame.timestamp for f in frames]), 1 / 30)
    present = set()
    for f in frames:
        assert f.frame.color.shape == (120, 160, 3) and f.frame.color.dtype == np.uint8
        assert f.classes.dtype == np.uint8 and f.instances.dtype == np.int32
        assert f.normals.shape == (120, 160, 3)
        assert f.frame.intrinsics == synth.kinect_intrinsics(160, 120)
        present |= set(np.unique(f.classes).tolist())
    assert {synth.FLOOR, synth.WALL, synth.OTHER} <= present
    for a, b in zip(frames, frames[1:]):
        pa, pb = a.frame.pose, b.frame.pose
        step = np.linalg.norm(pb[:3, 3] - pa[:3, 3])
        rel = pa[:3, :3].T @ pb[:3, :3]
        angle = math.degrees(math.acos(np.clip((np.trace(rel) - 1) / 2, -1, 1)))
        assert 1e-4 < step < 0.03, step
        assert 0.01 < angle < 3.0, angle
        assert (a.classes == b.classes).mean() > 0.85
    for f in frames:
        h = f.frame.pose[2, 3]
        assert 1.1 < h < 1.7
        forward = f.frame.pose[:3, 2]
        assert forward[2] < 0  # pitched down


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


def test_trajectory_stays_in_free_space():
    for seed in range(4):
        room = synth.make_room(seed)
        poses = synth.make_trajectory(room, 300, seed)
        xy = poses[:, :2, 3]
        assert (np.linalg.norm(xy - room.free_center_m, axis=1) < room.free_radius_m).all()
        assert room.contains_xy(xy, margin_m=0.3).all()
        for b in room.boxes:
            assert all(synth._disk_obb_distance(p, 0.0, b.corners_xy()) > 0.1 for p in xy[::10])


def test_write_sequence_layout_and_round_trip(tmp_path):
    o3d = pytest.importorskip("open3d")
    frames = list(synth.make_sequence(1, 3, width=160, height=120))
    out = tmp_path / "seq"
    assert synth.write_sequence(out, iter(frames)) == 3
    for sub in ("color", "depth", "labels", "instances"):
        assert sorted(p.name for p in (out / sub).iterdir()) == [f"{i:06d}.png" for i in range(3)]
    assert not [p for p in out.rglob(".*")], "temporary files left behind"
    k = read_intrinsics(out / "intrinsics.json")
    assert k == frames[0].frame.intrinsics
    k_o3d = o3d.io.read_pinhole_camera_intrinsic(str(out / "intrinsics.json"))
    assert np.allclose(k_o3d.intrinsic_matrix, k.matrix)
    for i, f in enumerate(frames):
        name = f"{i:06d}.png"
        assert np.array_equal(read_color(out / "color" / name), f.frame.color)
        raw = read_depth_raw(out / "depth" / name)
        assert raw.dtype == np.uint16
        assert np.array_equal(raw, np.round(f.frame.depth_m.astype(np.float64) * 1000).astype(np.uint16))
        assert np.allclose(read_depth(out / "depth" / name), f.frame.depth_m, atol=1e-6)
        labels = cv2.imread(str(out / "labels" / name), cv2.IMREAD_UNCHANGED)
        assert labels.dtype == np.uint8 and np.array_equal(labels, f.classes)
        inst = read_depth_raw(out / "instances" / name)
        assert np.array_equal(inst, f.instances)
    traj = o3d.io.read_pinhole_camera_trajectory(str(out / "trajectory.log"))
    assert len(traj.parameters) == 3
    for p, f in zip(traj.parameters, frames):
        assert np.allclose(np.linalg.inv(p.extrinsic), f.frame.pose, atol=1e-8)
    first = (out / "trajectory.log").read_text().splitlines()[0]
    assert first.split() == ["0", "0", "1"]


def test_bad_input_raises_input_error(room, k320):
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
    with pytest.raises(InputError, match="shape"):
        synth.make_room(0, shape="hexagon")
    with pytest.raises(InputError, match="seed"):
        synth.make_room(-1)
    with pytest.raises(InputError, match="n_frames"):
        synth.make_sequence(0, 0)
    with pytest.raises(InputError, match="no frames"):
        synth.write_sequence("/nonexistent-never-created", [])
    with pytest.raises(InputError, match="size_m"):
        synth.make_room(0, size_m=(1.0, 4.0))
    assert synth.CLASS_NAMES[synth.FLOOR] == "floor" and synth.CLASS_NAMES[0] == "unlabeled"
    assert isinstance(synth.kinect_intrinsics(), Intrinsics)
