"""pcseg.synth.room: the furnished room mesh, its labels and planes (make_room)."""

import numpy as np
import pytest

from pcseg import synth
from pcseg.errors import InputError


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


def test_same_seed_same_room_different_seed_different_room():
    a, b, c = synth.make_room(7), synth.make_room(7), synth.make_room(8)
    assert np.array_equal(a.vertices_m, b.vertices_m)
    assert np.array_equal(a.triangle_instances, b.triangle_instances)
    assert np.array_equal(a.instance_colors, b.instance_colors)
    assert a.vertices_m.shape != c.vertices_m.shape or not np.allclose(a.vertices_m, c.vertices_m)


def test_bad_room_input_raises_input_error():
    with pytest.raises(InputError, match="shape"):
        synth.make_room(0, shape="hexagon")
    with pytest.raises(InputError, match="seed"):
        synth.make_room(-1)
    with pytest.raises(InputError, match="size_m"):
        synth.make_room(0, size_m=(1.0, 4.0))
    assert synth.CLASS_NAMES[synth.FLOOR] == "floor" and synth.CLASS_NAMES[0] == "unlabeled"
