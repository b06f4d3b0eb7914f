"""pcseg.synth.box_room: the analytic box room's labels, wall indices and camera agree."""

import numpy as np
import pytest

from pcseg import synth


def camera_points(room):
    """(H, W, 3) camera-frame points of the depth map."""
    k, z = room.frame.intrinsics, room.frame.depth_m.astype(np.float64)
    v, u = np.mgrid[0:k.height, 0:k.width].astype(np.float64)
    return np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=-1)


@pytest.mark.parametrize("view", [dict(), dict(yaw_deg=60, room_yaw_deg=17, roll_deg=-5),
                                  dict(pitch_down_deg=35, roll_deg=8, box=None)])
def test_labels_wall_indices_and_planes_are_exact(view):
    room = synth.box_room(width=160, height=120, **view)
    p = camera_points(room)
    assert room.classes.dtype == np.uint8 and room.walls.dtype == np.int8
    assert np.array_equal(room.walls >= 0, room.classes == synth.WALL)
    assert set(np.unique(room.classes)) <= {synth.FLOOR, synth.CEILING, synth.WALL, synth.OTHER}
    # The floor lies camera_height_m below the camera along up; the ceiling 2.6 m above it.
    height = p @ room.up_camera
    floor, ceiling = room.classes == synth.FLOOR, room.classes == synth.CEILING
    assert floor.any() and np.abs(height[floor] + room.camera_height_m).max() < 1e-4
    if ceiling.any():
        assert np.abs(height[ceiling] - (2.6 - room.camera_height_m)).max() < 1e-4
    # Every wall's pixels lie on one plane whose into-room normal is wall_normals_camera[w].
    for w in np.unique(room.walls[room.walls >= 0]):
        n = room.wall_normals_camera[w]
        offsets = p[room.walls == w] @ n
        assert np.ptp(offsets) < 1e-3 and offsets.mean() < 0   # the camera is inside
    assert np.allclose(np.linalg.norm(room.wall_normals_camera, axis=1), 1)
    assert np.allclose(room.wall_normals_camera @ room.up_camera, 0, atol=1e-12)


def test_floor_and_ceiling_can_be_left_out_and_colour_made_uniform():
    room = synth.box_room(width=160, height=120, floor=False, ceiling=False, pitch_down_deg=10,
                          uniform_color=True, box=None)
    assert set(np.unique(room.classes)) == {synth.WALL}
    assert abs(float(room.frame.color.mean()) - 180) < 1
    assert room.frame.depth_m.dtype == np.float32 and np.isfinite(room.frame.depth_m).all()
