"""pcseg.structure.outputs, views and meshes: views.png, render.png, structure.glb,
structure.ply and legend.json of a generated room (rendered in a child process)."""

import json
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from pcseg.output.palette import label_palette
from tests.helpers import ROOT

RENDER = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[2])
    from pcseg.synth import box_room
    from pcseg.structure import label_structure, write_structure_outputs
    room = box_room(width=320, height=240)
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
