"""Offscreen pictures (:mod:`pcseg.output.render`). Rendering runs in child processes (a
broken driver aborts the process, and renderers should not be created repeatedly in one
process)."""

import json
import os
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.output.palette import label_palette
from pcseg.output.render import legend_strip, render_views, write_render

NAMES = ["floor", "back wall", "left wall", "panel"]
TOL = 8  # per-channel tolerance for a rendered label colour

# A synthetic room seen by the NYU camera: floor y = 1.2 m (label 0), back wall z = 4 m (1),
# left wall x = -1.8 m (2), and a panel at z = 2.5 m standing on the floor (3); a 10 px
# border and 5 % random pixels have no depth. Points are coloured with their label colour.
SCRIPT = textwrap.dedent("""
    import json, sys, time
    import numpy as np
    from pcseg.output.palette import label_palette
    from pcseg.io import Intrinsics
    from pcseg.output.render import CloudRenderer, write_render

    K = Intrinsics(640, 480, 518.8579, 519.4696, 325.5824, 253.7362)
    v, u = np.mgrid[0:480, 0:640].astype(np.float64)
    ray = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], -1)
    depth, labels = np.full(u.shape, np.inf), np.full(u.shape, -1, np.int32)
    def hit(t, ok, label):
        nearer = ok & (t > 0) & (t < depth)
        depth[nearer], labels[nearer] = t[nearer], label
    with np.errstate(divide="ignore", invalid="ignore"):
        hit(1.2 / ray[..., 1], ray[..., 1] > 0, 0)
        hit(np.full(u.shape, 4.0), np.ones(u.shape, bool), 1)
        hit(-1.8 / ray[..., 0], ray[..., 0] < 0, 2)
        x, y = ray[..., 0] * 2.5, ray[..., 1] * 2.5
        hit(np.full(u.shape, 2.5), (x > 0.3) & (x < 1.0) & (y > 0.2) & (y < 1.2), 3)
    points = (ray * depth[..., None]).astype(np.float32)
    colors = label_palette(4)[labels]
    valid = np.random.default_rng(0).random(u.shape) >= 0.05
    valid[:10] = valid[-10:] = valid[:, :10] = valid[:, -10:] = False
    labels[~valid] = -1

    out = sys.argv[1]
    images, seconds = {}, {}
    with CloudRenderer(640, 480) as renderer:
        for name, view, kw in (("camera", "camera", dict(intrinsics=K)),
                               ("camera_fit", "camera", {}),
                               ("top", "top", {}), ("side", "side", {})):
            images[name] = renderer.render(points[valid], colors[valid], view, **kw)
        start = time.perf_counter()  # all 307200 pixels: subsampled to 300k points
        renderer.render(points.reshape(-1, 3), colors.reshape(-1, 3), "camera", intrinsics=K)
        seconds["camera_307200"] = time.perf_counter() - start
    write_render(out + "/views.png", {k: images[k] for k in ("camera", "top")},
                 legend=(["floor", "back wall", "left wall", "panel"], label_palette(4)))
    np.savez(out + "/views.npz", labels=labels, valid=valid, **images)
    json.dump(seconds, open(out + "/seconds.json", "w"))
""")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    (out / "render_views.py").write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(out / "render_views.py"), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = dict(np.load(out / "views.npz"))
    data["seconds"] = json.loads((out / "seconds.json").read_text())
    data["dir"] = out
    return data


def colour_mask(image, rgb):
    return np.all(np.abs(image.astype(int) - np.asarray(rgb, int)) <= TOL, axis=2)


def centre(image, label):
    rows, cols = np.nonzero(colour_mask(image, label_palette(4)[label]))
    return rows.mean(), cols.mean()


@pytest.mark.parametrize("view", ["camera", "camera_fit", "top", "side"])
def test_views_are_not_blank_and_show_label_colours(rendered, view):
    image = rendered[view]
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert image.std() > 20
    assert (~colour_mask(image, (255, 255, 255))).mean() > 0.05
    for label, rgb in enumerate(label_palette(4)):
        assert colour_mask(image, rgb).sum() > 50, f"{NAMES[label]} missing from {view}"


def test_camera_view_lines_up_with_the_photo(rendered):
    labels, valid = rendered["labels"], rendered["valid"]
    expected = label_palette(4)[np.maximum(labels, 0)]
    same = np.all(np.abs(rendered["camera"].astype(int) - expected) <= TOL, axis=2)
    assert same[valid].mean() > 0.95


def test_top_and_side_views_are_oriented(rendered):
    floor, back, left, panel = range(4)
    top, side = rendered["top"], rendered["side"]
    # Top: far (back wall) at the top, camera's left on the left, panel nearer than the floor.
    assert centre(top, back)[0] < centre(top, floor)[0] < centre(top, panel)[0]
    assert centre(top, left)[1] < centre(top, panel)[1]
    # Side, from the camera's right: up is up, near on the left, far on the right.
    assert centre(side, floor)[0] > centre(side, panel)[0]
    assert centre(side, panel)[1] < centre(side, back)[1]


def test_written_render_and_timing(rendered):
    picture = cv2.cvtColor(cv2.imread(str(rendered["dir"] / "views.png")), cv2.COLOR_BGR2RGB)
    assert picture.shape[1] == 1280 and picture.shape[0] > 480
    assert np.array_equal(picture[30:480, :640], rendered["camera"][30:])  # below the caption
    assert rendered["seconds"]["camera_307200"] < 30


def test_render_error_without_a_driver(tmp_path):
    code = textwrap.dedent("""
        from pcseg.output.render import CloudRenderer, RenderError
        try:
            CloudRenderer(64, 48)
        except RenderError as exc:
            print(exc)
            raise SystemExit(3)
    """)
    env = dict(os.environ, VK_ICD_FILENAMES=str(tmp_path / "missing_icd.json"))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert "offscreen rendering is unavailable" in proc.stdout
    for package in ("libegl1", "libgl1", "libvulkan1", "mesa-vulkan-drivers"):
        assert package in proc.stdout


def test_bad_view_is_rejected_before_rendering():
    points, colors = np.zeros((4, 3), np.float32), np.zeros((4, 3), np.uint8)
    with pytest.raises(InputError, match="unknown view 'front'"):
        render_views(points, colors, views=("camera", "front"))


def test_legend_strip_has_swatches():
    colors = label_palette(4)
    strip = legend_strip(NAMES, colors, 300)
    assert strip.dtype == np.uint8 and strip.shape[1:] == (300, 3) and strip.shape[0] >= 22
    for rgb in colors:
        assert colour_mask(strip, rgb).sum() >= 12 * 12


def test_write_render_composes_side_by_side(tmp_path):
    red = np.zeros((40, 50, 3), np.uint8)
    red[..., 0] = 255
    blue = np.zeros((30, 70, 3), np.uint8)
    blue[..., 2] = 255
    legend = (NAMES[:2], label_palette(2))
    picture = write_render(tmp_path / "r.png", [red, blue], legend=legend)
    back = cv2.cvtColor(cv2.imread(str(tmp_path / "r.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, picture)
    strip = legend_strip(*legend, 120)
    assert picture.shape == (40 + strip.shape[0], 120, 3)
    assert np.array_equal(picture[:40, :50], red) and np.array_equal(picture[:30, 50:], blue)
    assert (picture[30:40, 50:] == 255).all()  # shorter image padded with background
    assert np.array_equal(picture[40:], strip)
    with pytest.raises(InputError, match=r"image 1 has shape \(30, 70\)"):
        write_render(tmp_path / "bad.png", [red, blue[..., 0]])
