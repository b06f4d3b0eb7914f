"""pcseg.structure.planes: plane fits of the connected structure regions."""

import json

import numpy as np
import pytest

from pcseg.cloud.planes import angle_deg
from pcseg.structure import label_structure, region_planes
from pcseg.synth import box_room


def test_plane_fits_of_structure_regions():
    room = box_room()
    result, gravity = label_structure(room.frame)
    fits = region_planes(result.labels, result.names, result.cloud, gravity)
    by_name = {}
    for f in fits:
        by_name.setdefault(f.name, []).append(f)
    assert set(by_name) >= {"floor", "wall-1", "wall-2"} and "other" not in by_name
    floor = by_name["floor"][0]
    assert angle_deg(floor.normal, room.up_camera) < 1.0 and floor.angle_to_up_deg < 1.0
    assert floor.offset_m == pytest.approx(room.camera_height_m, abs=0.02)
    assert floor.rms_m < 0.01 and floor.n_inliers > 0.95 * floor.n_points
    assert floor.area_m2 > 2.0 and len(floor.outline) >= 3
    # Outline vertices lie on the plane.
    assert np.abs(floor.outline @ floor.normal + floor.offset_m).max() < 1e-6
    gt_normals = room.wall_normals_camera
    for f in fits:
        if f.name.startswith("wall"):
            assert min(angle_deg(f.normal, n) for n in gt_normals) < 2.0
            assert abs(f.angle_to_up_deg - 90) < 2.0
    json.dumps([f.to_json() for f in fits])
