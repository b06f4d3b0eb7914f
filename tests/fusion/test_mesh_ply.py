"""map.ply / map_points.ply read back by Open3D, plyfile and trimesh with their labels."""

import numpy as np
import open3d as o3d
import plyfile
import pytest

from pcseg.errors import InputError
from pcseg.fusion import write_map_ply


def _data(n=10):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
    colors = rng.integers(0, 255, (n, 3)).astype(np.uint8)
    normals = np.tile(np.float32([0, 0, 1]), (n, 1))
    labels = rng.integers(-1, 4, n).astype(np.int32)
    conf = rng.uniform(0, 1, n).astype(np.float32)
    return pts, colors, normals, labels, conf


def test_mesh_round_trip(tmp_path):
    pts, colors, normals, labels, conf = _data()
    tris = np.array([[0, 1, 2], [2, 3, 4], [5, 6, 7]])
    path = tmp_path / "map.ply"
    assert write_map_ply(path, pts, colors, normals, labels, conf, triangles=tris,
                         names=["floor", "ceiling", "other", "wall-1"]) == 10
    ply = plyfile.PlyData.read(str(path))
    v = ply["vertex"]
    assert np.array_equal(v["label"], labels) and np.allclose(v["confidence"], conf)
    # The names CloudCompare (scalar_*) and MeshLab (quality) read.
    assert np.array_equal(v["scalar_label"], labels) and np.array_equal(v["quality"], labels)
    assert np.allclose(v["scalar_confidence"], conf)
    assert np.array_equal(np.stack([v["red"], v["green"], v["blue"]], 1), colors)
    assert np.array_equal(np.stack(ply["face"]["vertex_indices"]), tris)
    assert "label 3 wall-1" in ply.comments
    mesh = o3d.t.io.read_triangle_mesh(str(path))
    assert np.allclose(mesh.vertex.positions.numpy(), pts)
    assert np.array_equal(mesh.triangle.indices.numpy(), tris)
    # Open3D's mesh reader drops the extra vertex properties; the point reader keeps them.
    vertices = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(vertices.point.positions.numpy(), mesh.vertex.positions.numpy())
    assert np.array_equal(vertices.point["label"].numpy().ravel(), labels)
    import trimesh
    tm = trimesh.load(str(path), process=False)
    assert np.allclose(tm.vertices, pts, atol=1e-6) and len(tm.faces) == 3


def test_points_with_objects(tmp_path):
    pts, colors, normals, labels, conf = _data()
    objects = np.arange(10, dtype=np.int32)
    path = tmp_path / "map_points.ply"
    write_map_ply(path, pts, colors, normals, labels, conf, objects=objects)
    cloud = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(cloud.point["label"].numpy().ravel(), labels)
    assert np.array_equal(cloud.point["object"].numpy().ravel(), objects)


def test_bad_triangles(tmp_path):
    pts, colors, normals, labels, conf = _data()
    with pytest.raises(InputError, match="triangles index"):
        write_map_ply(tmp_path / "x.ply", pts, colors, normals, labels, conf,
                      triangles=np.array([[0, 1, 10]]))
    assert not (tmp_path / "x.ply").exists()
