"""pcseg.cloud.gravity: up direction, floor and ceiling planes, on generated rooms and NYU."""

import json

import numpy as np
import pytest

from pcseg.cloud.gravity import GravityEstimate, estimate_gravity
from pcseg.cloud.organized import organized_cloud
from pcseg.cloud.planes import angle_deg
from pcseg.errors import InputError
from pcseg.synth import box_room


def cloud_of(room):
    return organized_cloud(room.frame.depth_m, room.frame.intrinsics)


@pytest.mark.parametrize("pose", [
    dict(),                                                    # 20 deg down, level
    dict(pitch_down_deg=35, roll_deg=8),                       # tilted and rolled
    dict(yaw_deg=60, room_yaw_deg=17, roll_deg=-5),            # room at an odd angle
    dict(pitch_down_deg=5, depth_noise=0.005),                 # noisy depth
    dict(width=160, height=120, pitch_down_deg=25, roll_deg=-10),
])
def test_up_and_floor_of_a_generated_room(pose):
    room = box_room(**{"width": 320, "height": 240, **pose})
    g = estimate_gravity(cloud_of(room))
    assert angle_deg(g.up, room.up_camera) < 2.0
    assert g.ok and "floor" in g.method and g.confidence > 0.5
    assert g.up @ [0, -1, 0] > 0.5                         # roughly the camera's -y
    assert g.camera_height_m == pytest.approx(room.camera_height_m, abs=0.05)
    assert angle_deg(g.floor_plane[:3], room.up_camera) < 2.0
    # Floor points are at height 0, the camera 1.4 m above them.
    floor = (room.classes == 1) & (room.frame.depth_m > 0)
    pts = cloud_of(room).points[floor]
    assert np.abs(np.median(g.height_m(pts))) < 0.02


def test_ceiling_and_room_height():
    room = box_room(pitch_down_deg=0, box=None)          # level: ceiling and floor in view
    g = estimate_gravity(cloud_of(room))
    assert angle_deg(g.up, room.up_camera) < 2.0
    assert g.ceiling_plane is not None and "ceiling" in g.method
    assert angle_deg(-g.ceiling_plane[:3], room.up_camera) < 2.0
    assert g.room_height_m == pytest.approx(2.6, abs=0.05)


def test_walls_alone_give_up_when_no_floor_is_visible():
    # No floor or ceiling in sight: walls of two directions (at right angles) fix up.
    room = box_room(floor=False, ceiling=False, yaw_deg=60, roll_deg=6, pitch_down_deg=10,
                    box=None)
    g = estimate_gravity(cloud_of(room))
    assert g.floor_plane is None and g.ceiling_plane is None
    assert g.method == "walls" and g.ok
    assert angle_deg(g.up, room.up_camera) < 2.0
    assert g.up @ [0, -1, 0] > 0                           # sign from the camera's -y


def test_a_single_wall_direction_is_stated_not_guessed_silently():
    # Facing one wall of a very wide room, nothing else in view: roll is undetermined.
    room = box_room(half_x=30.0, floor=False, ceiling=False, box=None, roll_deg=7,
                    pitch_down_deg=0)
    g = estimate_gravity(cloud_of(room))
    assert not g.ok
    assert "single direction" in g.message
    # Still perpendicular to the wall, and the closest such direction to camera -y.
    wall = room.wall_normals_camera[2]
    assert abs(angle_deg(g.up, wall) - 90.0) < 2.0
    assert angle_deg(g.up, [0, -1, 0]) < 2.0


def test_prior_keeps_a_sequence_stable_and_rejects_jumps():
    room = box_room(pitch_down_deg=30, roll_deg=4)
    cloud = cloud_of(room)
    near = room.up_camera + np.array([0.03, 0.0, 0.03])   # about 2.5 deg off
    g = estimate_gravity(cloud, prior=near)
    assert angle_deg(g.up, room.up_camera) < 2.0 and "prior" in g.method
    # A prior 40 deg off (a glitch): the frame's up is found, but the jump is refused and
    # the prior kept, flagged.
    t = np.radians(40.0)
    side = np.cross(room.up_camera, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    far = np.cos(t) * room.up_camera + np.sin(t) * side
    g2 = estimate_gravity(cloud, prior=far, max_change_deg=30.0)
    assert not g2.ok and g2.method == "prior only" and "max_change_deg" in g2.message
    assert np.allclose(g2.up, far)
    # A GravityEstimate is accepted as a prior.
    g3 = estimate_gravity(cloud, prior=g)
    assert angle_deg(g3.up, g.up) < 0.5


def test_nyu_frame_up_is_near_camera_y_with_a_floor(nyu_small):
    cloud = organized_cloud(nyu_small.depth_m, nyu_small.intrinsics)
    g = estimate_gravity(cloud)
    assert g.ok and "floor" in g.method
    assert angle_deg(g.up, [0, -1, 0]) < 10.0              # a handheld Kinect, held level
    assert 0.9 < g.camera_height_m < 1.7
    assert angle_deg(g.floor_plane[:3], g.up) < 5.0


def test_to_json_round_trips():
    g = estimate_gravity(cloud_of(box_room(width=160, height=120)))
    d = json.loads(json.dumps(g.to_json()))
    assert d["ok"] is True and len(d["up"]) == 3 and len(d["floor_plane"]) == 4
    assert d["camera_height_m"] == pytest.approx(1.4, abs=0.05)


def test_bad_input_is_rejected():
    with pytest.raises(InputError, match="OrganizedCloud or Features"):
        estimate_gravity(np.zeros((4, 4, 3)))
    cloud = cloud_of(box_room(width=160, height=120))
    with pytest.raises(InputError, match="gravity prior"):
        estimate_gravity(cloud, prior=[0, 0, 0])
    empty = type(cloud)(cloud.points, cloud.normals, np.zeros_like(cloud.valid))
    g = estimate_gravity(empty)
    assert isinstance(g, GravityEstimate) and not g.ok and "valid normals" in g.message


@pytest.mark.parametrize("fraction", [0.01, 0.03])
def test_far_outliers_do_not_hide_the_floor(fraction):
    # Invalid-depth sentinels read as depths (65535 mm with a large depth_max_m), in
    # blobs over the lower half of the image: many lie far below the floor plane.
    room = box_room(width=160, height=120)
    depth = room.frame.depth_m.copy()
    rng = np.random.default_rng(3)
    mask = np.zeros(depth.shape, bool)
    while mask.mean() < fraction:
        y, x = rng.integers(60, 120), rng.integers(0, 160)
        mask[y:y + 4, x:x + 4] = True
    depth[mask] = 65.535
    g = estimate_gravity(organized_cloud(depth, room.frame.intrinsics))
    assert g.floor_plane is not None and "floor" in g.method
    assert angle_deg(g.up, room.up_camera) < 2.0
    assert g.camera_height_m == pytest.approx(room.camera_height_m, abs=0.05)
