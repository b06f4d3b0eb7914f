"""Pictures of a label map (:mod:`pcseg.output.images`): label PNGs, overlays, legends and
the timeline."""

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.output import images
from pcseg.output.palette import INVALID_RGB, colorize, label_palette


def test_labels_png_round_trip(tmp_path, blocks):
    path = tmp_path / "out" / "labels.png"
    images.write_labels_png(path, blocks)
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16 and back.shape == blocks.shape
    assert (back[blocks == -1] == 0).all()
    assert np.array_equal(back.astype(np.int32) - 1, blocks)
    assert [p.name for p in path.parent.iterdir()] == ["labels.png"]  # no temporary left
    with pytest.raises(InputError, match="expected .png"):
        images.write_labels_png(tmp_path / "labels.jpg", blocks)


def test_overlay_blends_label_colours_and_legend(blocks):
    color = np.full((40, 60, 3), 200, np.uint8)
    full = images.overlay_image(color, blocks, names=["floor", "wall"], alpha=1.0)
    assert full.dtype == np.uint8 and full.shape[1] == 60 and full.shape[0] > 40
    assert np.array_equal(full[:40], colorize(blocks))
    legend = full[40:]
    for rgb in [*label_palette(3), INVALID_RGB]:  # one swatch per label present
        assert np.all(legend == rgb, axis=2).sum() >= 12 * 12
    assert np.array_equal(images.overlay_image(color, blocks, alpha=0.0)[:40], color)
    half = images.overlay_image(color, blocks, alpha=0.5)[:40]
    mean = (color[0, 0].astype(int) + label_palette(1)[0]) / 2
    assert np.abs(half[blocks == 0] - mean).max() <= 0.5
    with pytest.raises(InputError, match=r"color has shape \(40, 59, 3\).*expected \(40, 60, 3\)"):
        images.overlay_image(color[:, 1:], blocks)
    with pytest.raises(InputError, match="alpha"):
        images.overlay_image(color, blocks, alpha=2)


def test_write_overlay_is_rgb_on_disk(tmp_path, blocks):
    color = np.random.default_rng(1).integers(0, 256, (40, 60, 3), dtype=np.uint8)
    images.write_overlay(tmp_path / "overlay.png", color, blocks, names={0: "floor"})
    back = cv2.cvtColor(cv2.imread(str(tmp_path / "overlay.png")), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, images.overlay_image(color, blocks, names={0: "floor"}))


def test_legend_panel_wraps_rows():
    colors = label_palette(30)
    panel = images.legend_panel([f"label {k}" for k in range(30)], colors, 200)
    assert panel.shape[1] == 200 and panel.shape[0] >= 3 * 22 and panel.shape[0] % 22 == 0
    for rgb in colors:
        assert np.all(panel == rgb, axis=2).sum() >= 12 * 12
    with pytest.raises(InputError, match=r"legend colors has shape \(2, 3\)"):
        images.legend_panel(["a"], colors[:2], 100)


def test_write_image_checks_suffix_and_dtype(tmp_path):
    with pytest.raises(InputError, match="has suffix '.txt'; expected one of .png"):
        images.write_image(tmp_path / "a.txt", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="expected \\(H, W\\) uint8 or uint16"):
        images.write_image(tmp_path / "a.png", np.zeros((4, 4), np.float32))
    assert not list(tmp_path.iterdir())


def test_timeline_stacks_fractions_under_thumbnails():
    fractions = np.array([[1.0, 0.0], [0.25, 0.75]])
    thumb = np.zeros((10, 20, 3), np.uint8)
    picture = images.timeline_image(fractions, [thumb, thumb], ["floor", "wall"], bar_px=40,
                                    column_px=50)
    palette = label_palette(2)
    legend = images.legend_panel(["floor", "wall"], palette, 100)
    # thumbnails 10x40 scaled to the width 100 (25 rows), a 4-row gap, the bar, the legend
    assert picture.dtype == np.uint8 and picture.shape == (25 + 4 + 40 + len(legend), 100, 3)
    assert (picture[:25] == 0).all() and (picture[25:29] == 255).all()
    bar = picture[29:69]
    assert (bar[:, :50] == palette[0]).all()              # frame 0: all label 0
    assert (bar[:10, 50:] == palette[0]).all() and (bar[10:, 50:] == palette[1]).all()
    assert np.array_equal(picture[69:], legend)
    with pytest.raises(InputError, match="fractions have shape"):
        images.timeline_image(np.zeros(3))


def test_labels_to_png_array_is_label_plus_one_and_checks_the_range():
    rng = np.random.default_rng(1)
    for dtype in (np.int32, np.int64, np.int16, np.uint16):
        lo = 0 if np.dtype(dtype).kind == "u" else -1
        labels = rng.integers(lo, 200, (30, 40)).astype(dtype)
        png = images.labels_to_png_array(labels)
        assert png.dtype == np.uint16 and png.shape == labels.shape
        np.testing.assert_array_equal(png, (labels.astype(np.int64) + 1).astype(np.uint16))
    top = np.full((2, 3), 65534, np.int32)
    assert images.labels_to_png_array(top).max() == 65535
    with pytest.raises(InputError, match="65534"):
        images.labels_to_png_array(top + 1)
    with pytest.raises(InputError, match="range from -2"):
        images.labels_to_png_array(np.full((2, 3), -2, np.int32))
    with pytest.raises(InputError, match="integer"):
        images.labels_to_png_array(np.zeros((2, 3), np.float32))
    assert images.labels_to_png_array(np.zeros((0, 4), np.int32)).shape == (0, 4)


def test_write_image_without_atomic_writes_the_same_bytes(tmp_path, blocks):
    png = images.labels_to_png_array(blocks)
    images.write_image(tmp_path / "a.png", png)
    images.write_image(tmp_path / "b.png", png, atomic=False)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]
    back = cv2.imread(str(tmp_path / "b.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(back.astype(np.int32) - 1, blocks)
