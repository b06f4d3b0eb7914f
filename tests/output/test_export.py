"""Tests of pcseg.export: palettes, label PNGs, overlays, components and PLY output."""

import cv2
import numpy as np
import plyfile
import pytest
import trimesh

from pcseg.output import export
from pcseg.errors import InputError

PLY_PROPERTIES = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"),
                  ("blue", "u1"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4"), ("label", "i4"),
                  ("region", "i4"), ("pixel_index", "i4")]


def organized(labels, seed=0):
    """Random organized maps (points, colors, normals, valid) for a label map."""
    rng = np.random.default_rng(seed)
    h, w = labels.shape
    points = rng.uniform(-2, 2, (h, w, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    normals = rng.normal(size=(h, w, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    return points, colors, normals, labels >= 0


@pytest.fixture
def blocks():
    """A 40x60 map: label 0 left, 1 right top, 2 right bottom, a 3x3 island of 1, -1 holes."""
    labels = np.zeros((40, 60), np.int32)
    labels[:20, 30:] = 1
    labels[20:, 30:] = 2
    labels[5:8, 5:8] = 1          # an island of label 1 inside label 0
    labels[::7, ::9] = -1         # scattered invalid pixels
    return labels


def test_palette_is_fixed_distinct_and_extends():
    p20, p50 = export.label_palette(20), export.label_palette(50)
    assert p20.shape == (20, 3) and p20.dtype == np.uint8
    assert np.array_equal(p50[:20], p20)
    assert np.array_equal(export.label_palette(50), p50)
    assert len(np.unique(p50, axis=0)) == 50
    assert not (np.abs(p50.astype(int) - export.INVALID_RGB).sum(axis=1) == 0).any()
    with pytest.raises(InputError, match="n_labels"):
        export.label_palette(-1)


def test_colorize_uses_palette_and_grey_for_invalid(blocks):
    rgb = export.colorize(blocks)
    palette = export.label_palette(3)
    assert rgb.shape == (40, 60, 3) and rgb.dtype == np.uint8
    assert (rgb[blocks == -1] == export.INVALID_RGB).all()
    for k in range(3):
        assert (rgb[blocks == k] == palette[k]).all()
    with pytest.raises(InputError, match=r"shape \(40, 60, 1\).*expected \(H, W\) integer"):
        export.colorize(blocks[..., None])
    with pytest.raises(InputError, match="-1 for invalid"):
        export.colorize(blocks - 2)


def test_labels_png_round_trip(tmp_path, blocks):
    path = tmp_path / "out" / "labels.png"
    export.write_labels_png(path, blocks)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16 and back.shape == blocks.shape
    assert (back[blocks == -1] == 0).all()
    assert np.array_equal(back.astype(np.int32) - 1, blocks)
    assert [p.name for p in path.parent.iterdir()] == ["labels.png"]  # no temporary left
    with pytest.raises(InputError, match="expected .png"):
        export.write_labels_png(tmp_path / "labels.jpg", blocks)


def test_label_components_hand_made():
    labels = np.array([[0, 0, 1, 1, -1],
                       [0, 1, 1, 0, 0],
                       [2, 0, -1, 0, 0],
                       [2, 2, 0, 0, 1]], np.int32)
    # 4-connectivity: the 0 at (2, 1) touches the big 0 region only diagonally.
    # Sizes 6, 4, 3, 3, 1, 1; ties are numbered in raster order of their first pixel.
    expected = np.array([[2, 2, 1, 1, -1],
                         [2, 1, 1, 0, 0],
                         [3, 4, -1, 0, 0],
                         [3, 3, 0, 0, 5]], np.int32)
    comp = export.label_components(labels)
    assert comp.dtype == np.int32
    assert np.array_equal(comp, expected)
    small_dropped = np.where(np.isin(expected, [4, 5]), -1, expected)
    assert np.array_equal(export.label_components(labels, min_pixels=3), small_dropped)
    assert (export.label_components(np.full((3, 3), -1, np.int32)) == -1).all()


def test_overlay_blends_label_colours_and_legend(blocks):
    color = np.full((40, 60, 3), 200, np.uint8)
    full = export.overlay_image(color, blocks, names=["floor", "wall"], alpha=1.0)
    assert full.dtype == np.uint8 and full.shape[1] == 60 and full.shape[0] > 40
    assert np.array_equal(full[:40], export.colorize(blocks))
    legend = full[40:]
    for rgb in [*export.label_palette(3), export.INVALID_RGB]:  # one swatch per label present
        assert np.all(legend == rgb, axis=2).sum() >= 12 * 12
    assert np.array_equal(export.overlay_image(color, blocks, alpha=0.0)[:40], color)
    half = export.overlay_image(color, blocks, alpha=0.5)[:40]
    mean = (color[0, 0].astype(int) + export.label_palette(1)[0]) / 2
    assert np.abs(half[blocks == 0] - mean).max() <= 0.5
    with pytest.raises(InputError, match=r"color has shape \(40, 59, 3\).*expected \(40, 60, 3\)"):
        export.overlay_image(color[:, 1:], blocks)
    with pytest.raises(InputError, match="alpha"):
        export.overlay_image(color, blocks, alpha=2)


def test_write_overlay_is_rgb_on_disk(tmp_path, blocks):
    color = np.random.default_rng(1).integers(0, 256, (40, 60, 3), dtype=np.uint8)
    export.write_overlay(tmp_path / "overlay.png", color, blocks, names={0: "floor"})
    back = cv2.cvtColor(cv2.imread(str(tmp_path / "overlay.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, export.overlay_image(color, blocks, names={0: "floor"}))


def test_legend_panel_wraps_rows():
    colors = export.label_palette(30)
    panel = export.legend_panel([f"label {k}" for k in range(30)], colors, 200)
    assert panel.shape[1] == 200 and panel.shape[0] >= 3 * 22 and panel.shape[0] % 22 == 0
    for rgb in colors:
        assert np.all(panel == rgb, axis=2).sum() >= 12 * 12
    with pytest.raises(InputError, match=r"legend colors has shape \(2, 3\)"):
        export.legend_panel(["a"], colors[:2], 100)


def read_vertices(path):
    ply = plyfile.PlyData.read(str(path))
    return ply, ply["vertex"].data


def test_write_ply_round_trip(tmp_path, blocks):
    points, colors, normals, valid = organized(blocks)
    regions = export.label_components(blocks)
    path = tmp_path / "cloud.ply"
    n = export.write_ply(path, points, colors, normals, blocks, regions, valid,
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
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1)
    assert np.array_equal(xyz, points.reshape(-1, 3)[pix])
    assert np.array_equal(np.stack([v["red"], v["green"], v["blue"]], 1), colors.reshape(-1, 3)[pix])
    assert np.array_equal(np.stack([v["nx"], v["ny"], v["nz"]], 1), normals.reshape(-1, 3)[pix])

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
    regions = export.label_components(blocks)
    with pytest.raises(InputError, match=r"normals has shape \(40, 60\).*expected \(40, 60, 3\)"):
        export.write_ply(tmp_path / "a.ply", points, colors, normals[..., 0], blocks, regions, valid)
    with pytest.raises(InputError, match=r"colors .* dtype float32; expected \(40, 60, 3\) uint8"):
        export.write_ply(tmp_path / "a.ply", points, colors.astype(np.float32), normals, blocks,
                         regions, valid)
    with pytest.raises(InputError, match="valid .* expected .* bool"):
        export.write_ply(tmp_path / "a.ply", points, colors, normals, blocks, regions, valid * 1)
    points[3, 4] = np.nan
    valid[3, 4] = True
    with pytest.raises(InputError, match="1 valid pixels with NaN"):
        export.write_ply(tmp_path / "a.ply", points, colors, normals, blocks, regions, valid)
    assert not list(tmp_path.iterdir())


def test_write_region_plys(tmp_path, blocks):
    points, colors, normals, valid = organized(blocks)
    regions = export.label_components(blocks)
    sizes = np.bincount(regions[regions >= 0])
    min_points = 100
    out = export.write_region_plys(tmp_path / "regions", points, colors, normals, blocks,
                                   regions, valid, min_points=min_points, names=["floor"])
    assert len(out) == (sizes >= min_points).sum() == 3  # the 3x3 island is dropped
    assert sorted(p.name for p in (tmp_path / "regions").iterdir()) == sorted(r["file"] for r in out)
    for r in out:
        assert r["file"] == f"region_{r['region']:03d}_label{r['label']}.ply"
        assert r["name"] == ("floor" if r["label"] == 0 else f"label {r['label']}")
        ply, v = read_vertices(tmp_path / "regions" / r["file"])
        assert len(v) == r["n_points"] == sizes[r["region"]]
        assert (v["region"] == r["region"]).all() and (v["label"] == r["label"]).all()
        assert f"label {r['label']} {r['name']}" in ply.comments
        mask = regions == r["region"]
        assert np.allclose(r["centroid"], points[mask].mean(axis=0), atol=1e-5)
    computed = export.write_region_plys(tmp_path / "computed", points, colors, normals, blocks,
                                        None, valid, min_points=min_points, names=["floor"])
    assert computed == out
