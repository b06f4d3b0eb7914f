"""Labeled point clouds as PLY files (:mod:`pcseg.output.ply`)."""

import numpy as np
import plyfile
import pytest
import trimesh

from pcseg.errors import InputError
from pcseg.output import ply as ply_out
from pcseg.output.components import label_components

PLY_PROPERTIES = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"),
                  ("blue", "u1"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4"), ("label", "i4"),
                  ("region", "i4"), ("pixel_index", "i4"), ("scalar_label", "f4"),
                  ("scalar_region", "f4"), ("quality", "f4")]


def organized(labels, seed=0):
    """Random organized maps (points, colors, normals, valid) for a label map."""
    rng = np.random.default_rng(seed)
    h, w = labels.shape
    points = rng.uniform(-2, 2, (h, w, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    normals = rng.normal(size=(h, w, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    return points, colors, normals, labels >= 0


def read_vertices(path):
    ply = plyfile.PlyData.read(str(path))
    return ply, ply["vertex"].data


def test_ply_dtype_is_the_file_layout():
    assert [(n, ply_out.PLY_DTYPE[n].str[1:]) for n in ply_out.PLY_DTYPE.names] \
        == PLY_PROPERTIES


def test_write_ply_in_blocks_writes_the_same_bytes(tmp_path, blocks, monkeypatch):
    points, colors, normals, valid = organized(blocks)
    regions = label_components(blocks)
    ply_out.write_ply(tmp_path / "whole.ply", points, colors, normals, blocks, regions, valid)
    monkeypatch.setattr(ply_out, "_BLOCK_VERTICES", 7)  # many blocks, a short last one
    ply_out.write_ply(tmp_path / "blocks.ply", points, colors, normals, blocks, regions,
                      valid)
    assert valid.sum() % 7
    assert (tmp_path / "whole.ply").read_bytes() == (tmp_path / "blocks.ply").read_bytes()


def test_write_ply_round_trip(tmp_path, blocks):
    points, colors, normals, valid = organized(blocks)
    regions = label_components(blocks)
    path = tmp_path / "cloud.ply"
    n = ply_out.write_ply(path, points, colors, normals, blocks, regions, valid,
                          comments=["label 0 floor", "label 1 wall\nsecond line"])
    assert n == valid.sum()

    ply, v = read_vertices(path)
    assert ply.text is False and ply.byte_order == "<"
    assert ply.comments == ["label 0 floor", "label 1 wall second line"]
    assert [(p.name, p.val_dtype) for p in ply["vertex"].properties] == PLY_PROPERTIES
    assert len(v) == valid.sum()
    pix = v["pixel_index"]
    assert np.array_equal(pix, np.flatnonzero(valid))  # raster order, valid pixels only
    assert np.array_equal(v["label"], blocks.ravel()[pix])
    assert np.array_equal(v["region"], regions.ravel()[pix])
    # The copies for viewers: CloudCompare's scalar fields, MeshLab's quality.
    assert np.array_equal(v["scalar_label"], v["label"])
    assert np.array_equal(v["scalar_region"], v["region"])
    assert np.array_equal(v["quality"], v["label"])
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1)
    assert np.array_equal(xyz, points.reshape(-1, 3)[pix])
    assert np.array_equal(np.stack([v["red"], v["green"], v["blue"]], 1),
                          colors.reshape(-1, 3)[pix])
    assert np.array_equal(np.stack([v["nx"], v["ny"], v["nz"]], 1),
                          normals.reshape(-1, 3)[pix])

    mesh = trimesh.load(path)
    assert isinstance(mesh, trimesh.PointCloud)
    assert np.allclose(mesh.vertices, xyz)
    assert np.array_equal(mesh.colors[:, :3], colors.reshape(-1, 3)[pix])

    o3d = pytest.importorskip("open3d")
    cloud = o3d.io.read_point_cloud(str(path))
    assert np.allclose(np.asarray(cloud.points), xyz)
    assert np.array_equal(np.rint(np.asarray(cloud.colors) * 255), colors.reshape(-1, 3)[pix])
    assert np.allclose(np.asarray(cloud.normals), normals.reshape(-1, 3)[pix])


def test_write_ply_validates(tmp_path, blocks):
    points, colors, normals, valid = organized(blocks)
    regions = label_components(blocks)
    with pytest.raises(InputError, match=r"normals has shape \(40, 60\).*expected \(40, 60, 3\)"):
        ply_out.write_ply(tmp_path / "a.ply", points, colors, normals[..., 0], blocks, regions,
                          valid)
    with pytest.raises(InputError, match=r"colors .* dtype float32; expected \(40, 60, 3\) uint8"):
        ply_out.write_ply(tmp_path / "a.ply", points, colors.astype(np.float32), normals,
                          blocks, regions, valid)
    with pytest.raises(InputError, match="valid .* expected .* bool"):
        ply_out.write_ply(tmp_path / "a.ply", points, colors, normals, blocks, regions,
                          valid * 1)
    points[3, 4] = np.nan
    valid[3, 4] = True
    with pytest.raises(InputError, match="1 valid pixels with NaN"):
        ply_out.write_ply(tmp_path / "a.ply", points, colors, normals, blocks, regions, valid)
    assert not list(tmp_path.iterdir())


def test_write_region_plys(tmp_path, blocks):
    points, colors, normals, valid = organized(blocks)
    regions = label_components(blocks)
    sizes = np.bincount(regions[regions >= 0])
    min_points = 100
    out = ply_out.write_region_plys(tmp_path / "regions", points, colors, normals, blocks,
                                    regions, valid, min_points=min_points, names=["floor"])
    assert len(out) == (sizes >= min_points).sum() == 3  # the 3x3 island is dropped
    assert sorted(p.name for p in (tmp_path / "regions").iterdir()) \
        == sorted(r["file"] for r in out)
    for r in out:
        assert r["file"] == f"region_{r['region']:03d}_label{r['label']}.ply"
        assert r["name"] == ("floor" if r["label"] == 0 else f"label {r['label']}")
        ply, v = read_vertices(tmp_path / "regions" / r["file"])
        assert len(v) == r["n_points"] == sizes[r["region"]]
        assert (v["region"] == r["region"]).all() and (v["label"] == r["label"]).all()
        assert f"label {r['label']} {r['name']}" in ply.comments
        mask = regions == r["region"]
        assert np.allclose(r["centroid"], points[mask].mean(axis=0), atol=1e-5)
    computed = ply_out.write_region_plys(tmp_path / "computed", points, colors, normals,
                                         blocks, None, valid, min_points=min_points,
                                         names=["floor"])
    assert computed == out
