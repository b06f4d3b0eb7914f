"""pcseg map on a small synthetic capture with exact ground truth and true poses."""

import json

import numpy as np
import open3d as o3d
import pytest

from pcseg.errors import InputError
from pcseg.fusion import map_job
from tests import helpers

VOXEL_M = 0.03


@pytest.fixture(scope="module")
def mapped(synth_capture, tmp_path_factory):
    folder, room = synth_capture
    out = tmp_path_factory.mktemp("map") / "out"
    result = map_job({"input": str(folder), "voxel_size": VOXEL_M, "no_render": True,
                      "no_progress": True}, out)
    return result, out, room


def test_vertex_labels_agree_with_the_ground_truth(mapped):
    result, _, room = mapped
    lmap = result.map
    assert (lmap.labels >= 0).all()
    truth = helpers.map_truth(lmap, room)
    assert truth.agreement >= 0.98, truth.agreement
    # Every ground-truth wall the capture saw has a wall label of its own.
    names = list(truth.owners.values())
    assert len(names) >= 3 and len(set(names)) == len(names), truth.owners
    assert all(n.startswith("wall-") for n in names), truth.owners


def test_the_map_frame_has_z_up_and_the_floor_at_zero(mapped):
    result, _, _ = mapped
    lmap = result.map
    floor = lmap.points[lmap.labels == lmap.names.index("floor")]
    assert abs(float(np.median(floor[:, 2]))) < 0.01
    # The synthetic world is z up with the floor at z = 0: the map frame is it, turned
    # about z at most.
    m = lmap.alignment.map_from_world
    assert np.allclose(m[2, :3], [0, 0, 1], atol=0.01)
    assert abs(m[2, 3]) < 0.01
    assert np.allclose(lmap.alignment.gravity, [0, 0, 1], atol=0.01)


def test_the_files_and_summary(mapped):
    result, out, _ = mapped
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    # The default keyframes (--fuse-every 2): frames 0, 2, ..., 14 and the last, 15.
    assert summary["frames_used"] == 9 and summary["frames_skipped"] == 0
    assert summary["frames_input"] == 16 and summary["frames_between_keyframes"] == 7
    assert summary["pose_source"] == "poses"
    assert np.array(summary["map_from_world"]).shape == (4, 4)
    assert summary["labels"] == result.map.names
    assert summary["label_areas_m2"]["floor"] > 1.0
    for name, fit in summary["plane_fits"].items():
        if name.startswith("wall-"):
            assert abs(fit["tilt_from_vertical_deg"]) < 2.0, (name, fit)
    for f in ("map.ply", "map_points.ply", "trajectory.json", "poses.txt", "floorplan.png",
              "objects/floor.ply", "objects/wall-1.ply"):
        assert (out / f).is_file(), f
    assert not (out / "views.png").exists()
    mesh = o3d.t.io.read_triangle_mesh(str(out / "map.ply"))
    assert len(mesh.triangle.indices) == len(result.map.triangles)
    header = (out / "map.ply").read_bytes().split(b"end_header")[0].decode()
    assert "comment label 0 floor" in header and "property int label" in header
    traj = o3d.io.read_pinhole_camera_trajectory(str(out / "trajectory.json"))
    assert len(traj.parameters) == 9
    poses = np.loadtxt(out / "poses.txt")
    assert poses.shape == (9, 8)
    # Camera heights in the map frame are those of the synthetic trajectory (1.2..1.6 m).
    assert ((poses[:, 3] > 1.1) & (poses[:, 3] < 1.7)).all()


def test_fewer_than_two_usable_frames_is_bad_input(synth_capture, tmp_path):
    folder, _ = synth_capture
    with pytest.raises(InputError, match="expected at least 2"):
        map_job({"input": str(folder), "max_frames": 1, "no_progress": True}, tmp_path / "o")
    assert not (tmp_path / "o").exists()
