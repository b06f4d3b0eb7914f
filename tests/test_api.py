"""The Python front door: ``pcseg.label``, ``pcseg.label_sequence``, ``LabelResult``."""

import numpy as np
import pytest

import pcseg
from tests.helpers import NYU, SAMPLES


@pytest.fixture
def small(nyu_small):
    """NYU 0001 at 160x120 as plain arrays: RGB uint8, depth float metres, intrinsics."""
    i = nyu_small.intrinsics
    return nyu_small.color, nyu_small.depth_m, (i.fx, i.fy, i.cx, i.cy)


def test_all_lists_importable_names():
    for name in pcseg.__all__:
        assert getattr(pcseg, name) is not None, name
    assert {"label", "label_sequence", "LabelResult", "InputError", "Intrinsics"} <= \
        set(pcseg.__all__)


def test_label_matches_the_pipeline(small):
    color, depth, intr = small
    r = pcseg.label(color, depth, intr, segments=4, levels=2)
    assert r.labels.shape == depth.shape and r.labels.dtype == np.int32
    assert set(np.unique(r.labels)) <= set(range(-1, 4))
    assert len(r.names) == 4
    # Pixels without depth have no label; the rest mostly do.
    assert (r.labels[depth == 0] == -1).all()
    assert r.valid.sum() > 0.5 * (depth > 0).sum()
    n = int(r.valid.sum())
    assert r.points.shape == (n, 3) and r.point_labels.shape == (n,)
    assert r.normals.shape == (n, 3) and r.colors.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(r.normals, axis=1), 1.0, atol=1e-4)
    # Same result as the stages called by hand.
    from pcseg.io import Frame, Intrinsics
    from pcseg.pipeline import LabelConfig, label_frame
    frame = Frame(color, depth, Intrinsics(160, 120, *intr))
    direct = label_frame(frame, LabelConfig(segments=4, levels=2))
    np.testing.assert_array_equal(direct.labels, r.labels)
    assert direct.energy == pytest.approx(r.energy)


def test_to_open3d_carries_labels(small):
    color, depth, intr = small
    r = pcseg.label(color, depth, intr, segments=3, levels=1, rounds=1)
    pcd = r.to_open3d()
    assert pcd.point.positions.shape == (r.valid.sum(), 3)
    assert pcd.point.label.dtype.__str__() == "Int32"
    np.testing.assert_array_equal(pcd.point.label.numpy().ravel(), r.point_labels)
    assert 0.0 <= pcd.point.colors.numpy().min() and pcd.point.colors.numpy().max() <= 1.0
    assert pcd.point.normals.shape == pcd.point.positions.shape


def test_intrinsics_forms_agree(small):
    import open3d as o3d
    color, depth, (fx, fy, cx, cy) = small
    o3d_intr = o3d.camera.PinholeCameraIntrinsic(160, 120, fx, fy, cx, cy)
    a = pcseg.label(color, depth, (fx, fy, cx, cy), levels=1, rounds=1)
    b = pcseg.label(color, depth, o3d_intr, levels=1, rounds=1)
    c = pcseg.label(color, depth, pcseg.Intrinsics(160, 120, fx, fy, cx, cy), levels=1,
                    rounds=1)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.labels, c.labels)


def test_structure_mode_names_floor_and_walls(nyu_frame):
    f = nyu_frame
    r = pcseg.label(f.color, f.depth_m, f.intrinsics, labels="structure")
    assert "floor" in r.names and any(n.startswith("wall") for n in r.names)
    assert r.gravity is not None
    floor = r.names.index("floor")
    assert (r.labels == floor).sum() > 1000


def test_integer_depth_needs_a_scale(small):
    color, depth, intr = small
    mm = np.round(depth * 1000).astype(np.uint16)
    with pytest.raises(pcseg.InputError, match="uint16.*1000"):
        pcseg.label(color, mm, intr)
    with pytest.raises(pcseg.InputError, match="millimetres"):
        pcseg.label(color, mm.astype(np.float32), intr)
    r = pcseg.label(color, mm, intr, depth_scale=1000, levels=1, rounds=1)
    assert r.valid.any()


@pytest.mark.parametrize("kwargs, message", [
    ({"solver": "magic"}, "valid choices: icm, expansion"),
    ({"labels": "rooms"}, "valid choices: segments, structure"),
    ({"colour": 3}, "unknown option 'colour'"),
    ({"beta": float("nan")}, "beta is nan"),
])
def test_bad_options_are_input_errors(small, kwargs, message):
    color, depth, intr = small
    with pytest.raises(pcseg.InputError, match=message):
        pcseg.label(color, depth, intr, **kwargs)


def test_bad_shapes_say_what_was_seen(small):
    color, depth, intr = small
    with pytest.raises(pcseg.InputError, match="160x120"):
        pcseg.label(color[:100], depth, intr)
    with pytest.raises(pcseg.InputError, match=r"\(fx, fy, cx, cy\)"):
        pcseg.label(color, depth, (1.0, 2.0))


def test_save_writes_the_files_of_pcseg_label(small, tmp_path):
    color, depth, intr = small
    r = pcseg.label(color, depth, intr, segments=3, levels=1, rounds=1)
    outputs = r.save(tmp_path / "frame", render=False)
    for name in ("labels.png", "overlay.png", "cloud.ply", "summary.json"):
        assert (tmp_path / "frame" / name).stat().st_size > 0, name
    assert outputs["labels"] == "labels.png"
    import cv2
    png = cv2.imread(str(tmp_path / "frame" / "labels.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(png.astype(np.int32) - 1, r.labels)


def test_save_paints_the_cloud_with_label_colours(small, tmp_path):
    from plyfile import PlyData

    from pcseg.output.palette import colorize

    color, depth, intr = small
    r = pcseg.label(color, depth, intr, segments=3, levels=1, rounds=1)
    r.save(tmp_path / "frame", render=False, ply_colors="labels")
    v = PlyData.read(str(tmp_path / "frame" / "cloud.ply"))["vertex"]
    rgb = np.stack([v["red"], v["green"], v["blue"]], axis=1)
    expected = colorize(r.labels).reshape(-1, 3)[v["pixel_index"]]
    np.testing.assert_array_equal(rgb, expected)
    assert len(np.unique(rgb, axis=0)) == len(np.unique(v["label"]))
    with pytest.raises(pcseg.InputError, match="photo, labels"):
        r.save(tmp_path / "other", render=False, ply_colors="rainbow")
    assert not (tmp_path / "other").exists()


def test_label_sequence_yields_results_in_order():
    results = list(pcseg.label_sequence(SAMPLES / "sevenscenes_3", levels=1, rounds=1))
    assert [r.index for r in results] == [0, 1, 2]
    assert results[0].flicker is None and results[1].flicker is not None
    assert all(r.labels.shape == (480, 640) for r in results)
    # Label identities carry over: the same names throughout.
    assert all(r.names == results[0].names for r in results)


def test_structure_sequence_labels_every_wall_of_a_room_with_cut_corners():
    """Synthetic room 9 has six walls; 40 frames at 3 fps go round it. With the sequence
    defaults each wall that comes into view gets a label of its own (at max_walls 4 the
    last walls seen stayed `other`: frame accuracy down to 0.47)."""
    from pcseg import synth
    from pcseg.evaluation import pixel_accuracy
    frames = list(synth.make_sequence(9, 40, 320, 240, noise=True, fps=3))
    worst, walls = 1.0, 0
    for f, r in zip(frames, pcseg.label_sequence([f.frame for f in frames],
                                                 labels="structure")):
        model = r.result.model
        pred = model.class_prediction(r.labels)
        truth = np.where(f.frame.depth_m > 0, f.classes.astype(np.int32), 0)
        worst, walls = min(worst, pixel_accuracy(pred, truth)), len(model.walls)
    assert walls > 4 and worst > 0.9, (walls, worst)


def test_readme_python_example_runs(tmp_path):
    """The README's "Python" section, run as written from the project root (in a
    subprocess: it renders offscreen)."""
    import re
    import subprocess
    import sys

    from tests.helpers import ROOT
    text = (ROOT / "README.md").read_text()
    match = re.search(r"## Python\n.*?```python\n(.*?)```", text, re.S)
    assert match, "README has no Python section with a python code block"
    code = match.group(1).replace('"out/', f'"{tmp_path}/')
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert list(tmp_path.glob("*/labels.png")), "the example saves a labeled frame"
    assert NYU.exists()
