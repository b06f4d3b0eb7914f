"""Every PLY pcseg writes opens with its labels in the tools people use (issue 15).

cloud.ply and regions/ (:mod:`pcseg.output.ply`), map.ply, map_points.ply and objects/
(:func:`pcseg.fusion.write_map_files` on a tiny hand-made map) are read back by the real
CloudCompare command line, pymeshlab (MeshLab), Open3D's tensor reader, plyfile and
trimesh, and each must return the labels that were written. CloudCompare and pymeshlab
are installed by CI (``make test``): there a missing one fails; elsewhere it skips.
"""

import os
import shutil
import subprocess

import numpy as np
import open3d as o3d
import plyfile
import pytest
import trimesh

from pcseg.errors import InputError
from pcseg.fusion.alignment import Alignment
from pcseg.fusion.files import write_map_files
from pcseg.fusion.labeled_map import LabeledMap
from pcseg.io import Intrinsics
from pcseg.output import frame_files
from pcseg.output.palette import colorize
from pcseg.output.ply import write_ply, write_region_plys
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.options import options_of

NAMES = ["floor", "ceiling", "wall-1", "other"]
CLOUDCOMPARE_TIMEOUT_S = 120


def _require(what: str, available: bool) -> None:
    """Fail under CI (which installs ``what``), skip elsewhere, when it is missing."""
    if available:
        return
    if os.environ.get("CI"):
        pytest.fail(f"{what} is not installed, but CI installs it (make syslibs / the test "
                    "extra)")
    pytest.skip(f"{what} is not installed")


def _grid(origin, u, v, n):
    """An n x n vertex grid spanning origin + [0, 1] u + [0, 1] v, and its triangles."""
    s = np.linspace(0, 1, n)
    a, b = np.meshgrid(s, s, indexing="ij")
    pts = np.asarray(origin) + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    i = np.arange(n * n).reshape(n, n)
    q = np.stack([i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(),
                  i[:-1, 1:].ravel()], 1)
    tris = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    return pts.astype(np.float32), tris


def _tiny_map() -> LabeledMap:
    """A floor, a wall and a box-top 'other' patch, one unlabeled loose vertex."""
    parts = [(_grid([0, 0, 0], [2, 0, 0], [0, 2, 0], 5), 0, 0),          # floor
             (_grid([0, 0, 0], [0, 2, 0], [0, 0, 2], 5), 2, 1),          # wall-1
             (_grid([1, 1, 0.5], [0.4, 0, 0], [0, 0.4, 0], 4), 3, 2)]    # other
    points, tris, labels, objects = [], [], [], []
    offset = 0
    for (pts, tri), label, obj in parts:
        points.append(pts)
        tris.append(tri + offset)
        labels.append(np.full(len(pts), label))
        objects.append(np.full(len(pts), obj))
        offset += len(pts)
    points.append(np.float32([[1.5, 1.5, 1.5]]))
    labels.append([-1])
    objects.append([-1])
    points = np.concatenate(points)
    n = len(points)
    rng = np.random.default_rng(1)
    return LabeledMap(
        points=points, colors=rng.integers(0, 256, (n, 3), dtype=np.uint8),
        normals=np.tile(np.float32([0, 0, 1]), (n, 1)),
        triangles=np.concatenate(tris).astype(np.int32),
        labels=np.concatenate(labels).astype(np.int32),
        confidence=rng.uniform(0, 1, n).astype(np.float32),
        objects=np.concatenate(objects).astype(np.int32), areas=np.full(n, 0.01),
        names=list(NAMES),
        alignment=Alignment(np.eye(4), np.array([0.0, 0.0, 1.0]), True),
        camera_poses=[np.eye(4)])


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Every kind of PLY, by name: (path, expected vertex values, triangles or None)."""
    out = tmp_path_factory.mktemp("plys")
    rng = np.random.default_rng(0)
    h, w = 12, 16
    labels = np.zeros((h, w), np.int32)
    labels[:, 8:] = 1
    labels[6:, 8:] = 3
    labels[0, :4] = -1                   # valid points without a label
    regions = np.where(labels >= 0, labels + 10, -1).astype(np.int32)
    points = rng.uniform(-2, 2, (h, w, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    normals = np.tile(np.float32([0, 0, 1]), (h, w, 1))
    valid = np.ones((h, w), bool)
    valid[-1, -3:] = False
    comments = [f"label {k} {n}" for k, n in enumerate(NAMES)]
    write_ply(out / "cloud.ply", points, colors, normals, labels, regions, valid, comments)
    files = write_region_plys(out / "regions", points, colors, normals, labels, regions,
                              valid, min_points=10, names=NAMES)
    assert [f["file"] for f in files] == ["region_010_label0.ply", "region_011_label1.ply",
                                          "region_013_label3.ply"]
    pix = np.flatnonzero(valid)
    kinds = {"cloud.ply": (out / "cloud.ply", {
        "xyz": points.reshape(-1, 3)[pix], "label": labels.ravel()[pix],
        "region": regions.ravel()[pix]}, None)}
    sel = pix[regions.ravel()[pix] == 13]
    kinds["regions/region_013_label3.ply"] = (out / "regions" / files[2]["file"], {
        "xyz": points.reshape(-1, 3)[sel], "label": labels.ravel()[sel],
        "region": regions.ravel()[sel]}, None)

    lmap = _tiny_map()
    result = write_map_files(out / "map", lmap, Intrinsics(64, 48, 50, 50, 32, 24), [0.0],
                             structure=True, ply_colors="labels", render=False,
                             min_object_vertices=10)
    assert {"map.ply", "map_points.ply", "objects/floor.ply", "objects/wall-1.ply",
            "objects/other-002.ply"} <= set(result["files"])
    everything = {"xyz": lmap.points, "label": lmap.labels, "confidence": lmap.confidence}
    kinds["map.ply"] = (out / "map" / "map.ply", everything, lmap.triangles)
    kinds["map_points.ply"] = (out / "map" / "map_points.ply",
                               {**everything, "object": lmap.objects}, None)
    other = lmap.labels == 3
    first = int(np.flatnonzero(other)[0])
    kinds["objects/other-002.ply"] = (out / "map" / "objects" / "other-002.ply", {
        "xyz": lmap.points[other], "label": lmap.labels[other],
        "confidence": lmap.confidence[other], "object": lmap.objects[other]},
        lmap.triangles[other[lmap.triangles].all(axis=1)] - first)
    return kinds


KINDS = ["cloud.ply", "regions/region_013_label3.ply", "map.ply", "map_points.ply",
         "objects/other-002.ply"]


def _cloudcompare(args, cwd):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    run = subprocess.run(["CloudCompare", "-SILENT", "-AUTO_SAVE", "OFF", *args], cwd=cwd,
                         env=env, capture_output=True, text=True,
                         timeout=CLOUDCOMPARE_TIMEOUT_S)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    return run.stdout


def _read_asc(path):
    """CloudCompare's ASC export with -ADD_HEADER: {column name: (N,) float64}."""
    with open(path) as f:
        header = f.readline()
    assert header.startswith("//"), header
    names = header[2:].split()
    data = np.loadtxt(path, comments="//", ndmin=2)
    assert data.shape[1] == len(names), (names, data.shape)
    return {n: data[:, i] for i, n in enumerate(names)}


@pytest.mark.parametrize("kind", KINDS)
def test_cloudcompare_reads_the_labels(written, kind, tmp_path):
    _require("CloudCompare", shutil.which("CloudCompare") is not None)
    path, want, tris = written[kind]
    args = ["-O", str(path)]
    if tris is not None:  # a mesh: its faces as CloudCompare saves them, then its vertices
        args += ["-M_EXPORT_FMT", "PLY", "-PLY_EXPORT_FMT", "ASCII", "-SAVE_MESHES", "FILE",
                 "mesh.ply", "-EXTRACT_VERTICES"]
    # The command line (the cloud export of the loaded cloud, or mesh vertices).
    args += ["-C_EXPORT_FMT", "ASC", "-ADD_HEADER", "-SAVE_CLOUDS", "FILE", "out.asc"]
    _cloudcompare(args, tmp_path)
    cols = _read_asc(tmp_path / "out.asc")
    np.testing.assert_allclose(np.stack([cols["X"], cols["Y"], cols["Z"]], 1), want["xyz"],
                               atol=1e-6)
    # scalar_label arrives as the scalar field "label" (as do region, object, confidence).
    np.testing.assert_array_equal(cols["label"], want["label"])
    for name in ("region", "object", "confidence"):
        if name in want:
            np.testing.assert_allclose(cols[name], want[name], atol=1e-6)
    if tris is not None:
        mesh = plyfile.PlyData.read(str(tmp_path / "mesh.ply"))
        np.testing.assert_array_equal(np.stack(mesh["face"]["vertex_indices"]), tris)
        np.testing.assert_array_equal(mesh["vertex"]["scalar_label"], want["label"])


def _pymeshlab():
    try:
        import pymeshlab
    except ImportError:
        pymeshlab = None
    _require("pymeshlab", pymeshlab is not None)
    return pymeshlab


@pytest.mark.parametrize("kind", KINDS)
def test_meshlab_reads_the_labels_as_quality(written, kind):
    pymeshlab = _pymeshlab()
    path, want, tris = written[kind]
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    mesh = ms.current_mesh()
    np.testing.assert_allclose(mesh.vertex_matrix(), want["xyz"], atol=1e-6)
    assert mesh.has_vertex_scalar()  # MeshLab's name for the PLY "quality"
    np.testing.assert_array_equal(mesh.vertex_scalar_array(), want["label"])
    if tris is not None:
        np.testing.assert_array_equal(mesh.face_matrix(), tris)


@pytest.mark.parametrize("kind", KINDS)
def test_open3d_plyfile_and_trimesh_read_the_labels(written, kind):
    path, want, tris = written[kind]
    ints = [n for n in ("label", "region", "object") if n in want]

    cloud = o3d.t.io.read_point_cloud(str(path))
    np.testing.assert_allclose(cloud.point.positions.numpy(), want["xyz"], atol=1e-6)
    for name in ints:
        assert cloud.point[name].dtype == o3d.core.int32, name
        np.testing.assert_array_equal(cloud.point[name].numpy().ravel(), want[name])
    if tris is not None:
        # Open3D's mesh reader keeps positions, colours, normals and faces only; the labels
        # of a mesh come from reading the same file as a point cloud, in the same order.
        mesh = o3d.t.io.read_triangle_mesh(str(path))
        np.testing.assert_array_equal(mesh.vertex.positions.numpy(),
                                      cloud.point.positions.numpy())
        np.testing.assert_array_equal(mesh.triangle.indices.numpy(), tris)

    ply = plyfile.PlyData.read(str(path))
    v = ply["vertex"]
    for name in ints:
        assert v[name].dtype == np.int32, name
        np.testing.assert_array_equal(v[name], want[name])
        np.testing.assert_array_equal(v["scalar_" + name], want[name])
    np.testing.assert_array_equal(v["quality"], want["label"])
    assert "label 3 other" in ply.comments

    loaded = trimesh.load(str(path), process=False)
    assert isinstance(loaded, trimesh.PointCloud if tris is None else trimesh.Trimesh)
    np.testing.assert_allclose(loaded.vertices, want["xyz"], atol=1e-6)
    raw = loaded.metadata["_ply_raw"]["vertex"]["data"]  # every property, as plyfile
    for name in ints:
        np.testing.assert_array_equal(raw[name], want[name])
    if tris is not None:
        np.testing.assert_array_equal(loaded.faces, tris)


def test_ply_colors_is_an_option_of_every_command():
    for command in ("label", "sequence", "map"):
        option = options_of(command)["ply_colors"]
        assert option.default == "photo" and option.valid_choices() == ("photo", "labels")


def test_cloud_ply_colors_photo_or_labels(nyu_small, tmp_path):
    result = label_frame(nyu_small, LabelConfig(segments=3, levels=1, rounds=1))
    labels = result.output_labels()[0]
    valid = result.cloud.valid
    for ply_colors, want in (("photo", nyu_small.color), ("labels", colorize(labels))):
        out = tmp_path / ply_colors
        outputs = frame_files.write_label_files(out, nyu_small, result, per_region=True,
                                                min_region_points=20, ply_colors=ply_colors)
        ply = plyfile.PlyData.read(str(out / "cloud.ply"))
        v = ply["vertex"]
        rgb = np.stack([v["red"], v["green"], v["blue"]], 1)
        np.testing.assert_array_equal(rgb, want.reshape(-1, 3)[v["pixel_index"]])
        np.testing.assert_array_equal(v["label"], labels[valid])
        assert f"vertex colors {ply_colors}" in ply.comments
        region = plyfile.PlyData.read(str(out / outputs["regions"][0]["file"]))["vertex"]
        np.testing.assert_array_equal(np.stack([region["red"], region["green"],
                                                region["blue"]], 1),
                                      want.reshape(-1, 3)[region["pixel_index"]])
    # The palette colours differ from the photo: the option does something.
    assert not np.array_equal(nyu_small.color[valid], colorize(labels)[valid])
    with pytest.raises(InputError, match="unknown --ply-colors 'rainbow'; valid choices: photo, "
                                         "labels"):
        frame_files.write_label_files(tmp_path / "bad", nyu_small, result,
                                      ply_colors="rainbow")
    assert not (tmp_path / "bad").exists()
