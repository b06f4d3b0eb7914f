"""pcseg.structure and pcseg.planes: floor / ceiling / wall-N / other labels on generated
rooms with exact ground truth, the wall/floor check, plane patches, views, and the CLI."""

import json
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from tests.helpers import NYU, ROOT
from tests.helpers import pcseg
from pcseg.errors import InputError
from pcseg.output.export import label_palette
from pcseg.cloud.gravity import angle_deg
from pcseg.pipeline.frame import LabelConfig, label_frame
from pcseg.structure.planes import region_planes
from pcseg.structure.model import (CLASS_IDS, StructureModel, frame_features, label_structure,
                             prepare_structure, wall_floor_check)
from tests.roomgen import FLOOR, make_room

CORRIDOR = dict(half_x=1.5, camera_xy=(0.0, -2.0), pitch_down_deg=8)  # left, right, back walls


def accuracy(room, result):
    """Share of labeled pixels whose structure class is right, and share labeled."""
    pred = result.model.structure_class(result.labels)
    ok = result.labels >= 0
    return float((pred[ok] == room.classes[ok]).mean()), float(ok.mean())


def wall_purity(room, result):
    """{gt wall index: (majority label name, share of its pixels)} for visible walls."""
    out = {}
    for w in range(4):
        sel = (room.walls == w) & (result.labels >= 0)
        if sel.sum() > 300:
            counts = np.bincount(result.labels[sel], minlength=result.model.n_labels)
            out[w] = (result.model.names[counts.argmax()], counts.max() / sel.sum())
    return out


@pytest.mark.parametrize("room_args", [
    dict(),
    dict(pitch_down_deg=35, roll_deg=8),
    dict(yaw_deg=60, room_yaw_deg=17, roll_deg=-5),
    dict(uniform_color=True),                       # geometry alone
    dict(uniform_color=True, depth_noise=0.004, roll_deg=4),
    dict(CORRIDOR, uniform_color=True),
    dict(width=160, height=120),
], ids=["level", "tilted", "turned", "grey", "grey-noisy", "corridor", "small"])
def test_generated_room_is_labeled_right(room_args):
    room = make_room(**{"width": 320, "height": 240, **room_args})
    result, gravity = label_structure(room.frame)
    assert angle_deg(gravity.up, room.up_camera) < 2.0
    acc, labeled = accuracy(room, result)
    assert labeled > 0.97          # only the border without normals is unlabeled
    assert acc >= 0.98, acc
    names = result.model.names
    assert names[:3] == ["floor", "ceiling", "other"] and names[3] == "wall-1"
    assert result.model.ids[:3] == [CLASS_IDS["floor"], CLASS_IDS["ceiling"], CLASS_IDS["other"]]


def test_wall_directions_get_separate_labels():
    # Looking down a corridor: left and right walls face each other (opposite normals),
    # the back wall is at right angles to both.
    room = make_room(**CORRIDOR)
    result, _ = label_structure(room.frame)
    purity = wall_purity(room, result)
    assert set(purity) == {0, 1, 2}
    labels = {name for name, _ in purity.values()}
    assert len(labels) == 3 and all(n.startswith("wall-") for n in labels)
    assert all(share > 0.95 for _, share in purity.values()), purity
    walls = {w.name: w for w in result.model.walls}
    for w, (name, _) in purity.items():
        assert angle_deg(walls[name].direction, room.wall_normals_camera[w]) < 3.0


def test_model_protocol_and_refit_keeps_geometry():
    room = make_room(width=160, height=120)
    model, gravity = prepare_structure(room.frame)
    assert isinstance(model, StructureModel) and model.supervised is False
    assert model.n_labels == len(model.names) == len(model.ids) == 3 + len(model.walls)
    _, features = frame_features(room.frame)
    u = model.unaries(features)
    assert u.shape == (120, 160, model.n_labels) and u.dtype == np.float32
    assert np.isfinite(u).all()
    labels = np.where(features.valid, u.argmin(axis=2), -1)
    refit = model.refit(features, labels)
    assert isinstance(refit, StructureModel) and refit.walls is model.walls
    assert refit.gravity is gravity
    assert np.array_equal(refit.geometric_unaries(features), model.geometric_unaries(features))
    floor = room.classes == FLOOR
    # The floor's colour Gaussian follows the floor's (brown) pixels.
    assert np.abs(refit.color_mean[0] - features.lab[floor & features.valid].mean(0)).max() < 3


def test_sequence_keeps_wall_names_and_label_indices():
    config = LabelConfig(rounds=1)
    first = make_room(yaw_deg=70, width=160, height=120)
    model, _ = prepare_structure(first.frame, config)
    result = label_frame(first.frame, config, model=model)
    before = wall_purity(first, result)
    names = list(result.model.names)
    for yaw in (76, 82, 88, 94):            # panning right, 6 degrees a frame
        room = make_room(yaw_deg=yaw, roll_deg=2, width=160, height=120)
        _, features = frame_features(room.frame, config)
        model = result.model.for_frame(features)
        assert model.names[:len(names)] == names         # no label renumbered
        result = label_frame(room.frame, config, model=model)
        assert "prior" in model.gravity.method
        names = list(result.model.names)
    after = wall_purity(room, result)
    assert after[2][0] == before[2][0]     # the back wall kept its name all along
    assert after[1][0] not in {n for n, _ in before.values()}  # newly seen wall: new name
    assert after[1][0] != after[2][0]


def test_check_passes_and_fails_on_merged_floor_and_wall():
    room = make_room()
    result, gravity = label_structure(room.frame)
    names, labels, cloud = result.names, result.labels, result.cloud
    good = wall_floor_check(labels, names, cloud, gravity)
    assert good["pass"], good["failures"]
    assert good["floor"]["tilt_from_up_deg"] < 2.0
    assert good["floor"]["within_distance_fraction"] > 0.95
    assert all(abs(w["angle_to_floor_deg"] - 90) < 3 for w in good["walls"])
    json.dumps(good)

    floor, wall1 = names.index("floor"), names.index("wall-1")
    back = wall_purity(room, result)[2][0]
    merged_as_floor = labels.copy()
    merged_as_floor[labels == names.index(back)] = floor
    bad = wall_floor_check(merged_as_floor, names, cloud, gravity)
    assert not bad["pass"]
    assert any("merged" in f for f in bad["failures"]), bad["failures"]

    merged_as_wall = labels.copy()
    merged_as_wall[labels == floor] = wall1
    bad = wall_floor_check(merged_as_wall, names, cloud, gravity)
    assert not bad["pass"] and bad["floor"] is None
    assert any("floor label has 0 points" in f for f in bad["failures"])
    assert any("merged" in f for f in bad["failures"])

    no_floor_name = ["ground" if n == "floor" else n for n in names]
    bad = wall_floor_check(labels, no_floor_name, cloud, gravity)
    assert not bad["pass"] and bad["failures"][0] == "no floor label"

    with pytest.raises(InputError, match="unknown check thresholds"):
        wall_floor_check(labels, names, cloud, gravity, floor_cm=3)


def test_plane_fits_of_structure_regions():
    room = make_room()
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


RENDER = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[2])
    from tests.roomgen import make_room
    from pcseg.structure.model import label_structure, write_structure_outputs
    room = make_room(width=320, height=240)
    result, gravity = label_structure(room.frame)
    outputs, summary = write_structure_outputs(sys.argv[1], room.frame, result, gravity,
                                               view_size=(320, 240))
    assert outputs["views"] == "views.png", summary.get("render_error")
""")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("structure")
    proc = subprocess.run([sys.executable, "-c", RENDER, str(out), str(ROOT / "tests")],
                          capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def colour_share(image, rgb, tol=8):
    return float(np.all(np.abs(image.astype(int) - np.asarray(rgb, int)) <= tol, axis=2).mean())


def test_views_png_shows_three_views_in_label_colours(rendered):
    legend = json.loads((rendered / "legend.json").read_text())
    names = [e["name"] for e in legend["labels"]]
    picture = cv2.cvtColor(cv2.imread(str(rendered / "views.png")), cv2.COLOR_BGR2RGB)
    assert picture.shape[1] == 3 * 320 and picture.shape[0] > 240
    assert picture.std() > 20
    palette = label_palette(len(names))
    views = {v: picture[:240, i * 320:(i + 1) * 320]
             for i, v in enumerate(("camera", "top", "side"))}
    for view, image in views.items():
        assert colour_share(image, (255, 255, 255)) < 0.97, f"{view} is blank"
    for name in ("floor", "wall-1", "wall-2"):
        assert colour_share(views["camera"], palette[names.index(name)]) > 0.02, name
    # The top view looks down through the (cut away) ceiling at the floor.
    assert colour_share(views["top"], palette[names.index("floor")]) > 0.05
    assert colour_share(views["top"], palette[names.index("ceiling")]) == 0.0
    # render.png is the camera view alone, with the legend.
    camera = cv2.cvtColor(cv2.imread(str(rendered / "render.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(camera[30:240], views["camera"][30:240])


def test_structure_glb_and_ply_read_back(rendered):
    trimesh = pytest.importorskip("trimesh")
    scene = trimesh.load(str(rendered / "structure.glb"), force="scene")
    names = sorted(scene.geometry)
    assert any(n.startswith("floor#") for n in names)
    assert sum(n.startswith("wall-") for n in names) >= 2
    legend = {e["name"]: e for e in json.loads((rendered / "legend.json").read_text())["labels"]}
    floor = next(g for n, g in scene.geometry.items() if n.startswith("floor#"))
    # Gravity-aligned frame: the floor patch is flat at y = 0, walls are vertical.
    assert np.abs(floor.vertices[:, 1]).max() < 0.02
    assert floor.area > 2.0
    assert list(floor.visual.material.baseColorFactor[:3]) == legend["floor"]["color_rgb"]
    for n, g in scene.geometry.items():
        if n.startswith("wall-"):
            assert np.abs(g.face_normals[:, 1]).max() < 0.05
    ply = trimesh.load(str(rendered / "structure.ply"), process=False)
    assert len(ply.faces) > 0 and len(ply.vertices) > 0
    colours = {tuple(c[:3]) for c in ply.visual.vertex_colors}
    assert tuple(legend["floor"]["color_rgb"]) in colours
    assert tuple(legend["other"]["color_rgb"]) not in colours   # only structure patches


@pytest.fixture(scope="module")
def nyu_320(tmp_path_factory):
    """NYU frame 0001 at 320x240, written as a user's input files."""
    from pcseg.io.frames import load_frame
    folder = tmp_path_factory.mktemp("nyu320")
    f = load_frame(NYU / "rgb.png", NYU / "depth_filled.png", NYU / "intrinsics.json", 10000)
    cv2.imwrite(str(folder / "rgb.png"), cv2.resize(f.color[:, :, ::-1], (320, 240),
                                                    interpolation=cv2.INTER_AREA))
    depth = cv2.resize(f.depth_m, (320, 240), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(folder / "depth.png"), np.round(depth * 1000).astype(np.uint16))
    return folder




def test_cli_structure_labels_on_nyu(nyu_320, tmp_path):
    out = tmp_path / "s"
    proc = pcseg("label", "--color", nyu_320 / "rgb.png", "--depth", nyu_320 / "depth.png",
                 "--depth-scale", 1000, "--intrinsics", NYU / "intrinsics.json",
                 "--labels", "structure", "--out", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("labels.png", "overlay.png", "cloud.ply", "render.png", "views.png",
                 "structure.glb", "structure.ply", "legend.json", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.rglob(".*"))
    s = json.loads((out / "summary.json").read_text())
    names = [lab["name"] for lab in s["labels"]]
    assert {"floor", "ceiling", "other", "wall-1"} <= set(names)
    pixels = {lab["name"]: lab["pixels"] for lab in s["labels"]}
    assert pixels["floor"] > 0 and pixels["ceiling"] > 0 and pixels["wall-1"] > 0
    st = s["structure"]
    assert st["wall_floor_check"]["pass"], st["wall_floor_check"]["failures"]
    assert st["gravity"]["ok"] and len(st["planes"]) >= 2
    assert s["inputs"]["labels"] == "structure"
    assert s["outputs"]["structure_glb"] == "structure.glb"
    legend = json.loads((out / "legend.json").read_text())
    assert [e["name"] for e in legend["labels"]] == names
    # Floor and wall pixels of the NYU ground truth end up on different labels.
    labels = cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED).astype(int) - 1
    gt = cv2.resize(cv2.imread(str(NYU / "label13.png"), cv2.IMREAD_UNCHANGED), (320, 240),
                    interpolation=cv2.INTER_NEAREST)
    floor = (gt == 5) & (labels >= 0)
    wall = (gt == 12) & (labels >= 0)
    assert (labels[floor] == names.index("floor")).mean() > 0.5
    assert (labels[wall] == names.index("floor")).mean() < 0.01


def test_cli_rejects_bad_structure_options(tmp_path):
    base = ["label", "--color", NYU / "rgb.png", "--depth", NYU / "depth_filled.png",
            "--depth-scale", 10000, "--intrinsics", NYU / "intrinsics.json",
            "--out", tmp_path / "x"]
    proc = pcseg(*base, "--labels", "walls")
    assert proc.returncode == 2
    assert "unknown --labels mode 'walls'; valid choices: segments, structure" in proc.stderr
    model = tmp_path / "m.json"
    model.write_text("{}")
    proc = pcseg(*base, "--labels", "structure", "--model", model)
    assert proc.returncode == 2 and "exclude each other" in proc.stderr
    assert not (tmp_path / "x").exists()
