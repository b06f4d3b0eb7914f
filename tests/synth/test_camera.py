"""pcseg.synth.camera: intrinsics and handheld trajectories inside the room's free space."""

import numpy as np

from pcseg import synth
from pcseg.io import Intrinsics
from pcseg.synth.room import _disk_obb_distance


def test_trajectory_stays_in_free_space():
    for seed in range(4):
        room = synth.make_room(seed)
        poses = synth.make_trajectory(room, 300, seed)
        xy = poses[:, :2, 3]
        assert (np.linalg.norm(xy - room.free_center_m, axis=1) < room.free_radius_m).all()
        assert room.contains_xy(xy, margin_m=0.3).all()
        for b in room.boxes:
            assert all(_disk_obb_distance(p, 0.0, b.corners_xy()) > 0.1 for p in xy[::10])


def test_kinect_intrinsics():
    assert isinstance(synth.kinect_intrinsics(), Intrinsics)
