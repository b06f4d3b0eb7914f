"""The files of one labeled frame (:mod:`pcseg.output.frame_files`)."""

import json

import cv2
import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.output import frame_files
from pcseg.pipeline import LabelConfig, label_frame


@pytest.fixture
def labeled(nyu_small):
    config = LabelConfig(segments=3, levels=1, rounds=1)
    return nyu_small, label_frame(nyu_small, config), config


def test_save_frame_writes_every_file_summary_last(labeled, tmp_path):
    frame, result, config = labeled
    out = tmp_path / "f"
    outputs = frame_files.save_frame(out, frame, result, per_region=True, min_region_points=20,
                                     render=False, inputs={"color": "c.png"}, config=config,
                                     timings={"read": 1.0})
    assert {"labels", "overlay", "cloud", "cloud_points", "regions"} <= set(outputs)
    assert "render" not in outputs and "render_error" not in outputs
    names = sorted(p.name for p in out.iterdir())
    assert names == ["cloud.ply", "labels.png", "overlay.png", "regions", "summary.json"]
    s = json.loads((out / "summary.json").read_text())
    assert s["outputs"] == outputs and s["inputs"] == {"color": "c.png"}
    assert s["parameters"] == config.to_dict()
    assert list(s["timings_ms"]) == ["read", "export", "total"]
    assert s["timings_ms"]["total"] == pytest.approx(s["timings_ms"]["read"]
                                                     + s["timings_ms"]["export"])
    png = cv2.imread(str(out / "labels.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(png.astype(np.int32) - 1, result.output_labels()[0])
    assert sum(lab["pixels"] for lab in s["labels"]) == s["image"]["valid_pixels"]


def test_render_failure_is_returned_not_raised(labeled, tmp_path, monkeypatch):
    frame, result, _ = labeled

    def no_renderer(*args):
        raise RuntimeError("offscreen rendering is unavailable")

    monkeypatch.setattr(frame_files, "write_camera_render", no_renderer)
    outputs = frame_files.save_frame(tmp_path, frame, result)
    assert outputs["render_error"] == "offscreen rendering is unavailable"
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["render_error"] == outputs["render_error"] and "render" in s["timings_ms"]
    assert "render_error" not in s["outputs"]


def test_read_prev_labels_round_trip_and_errors(labeled, tmp_path):
    frame, result, _ = labeled
    frame_files.write_label_files(tmp_path, frame, result)
    prev = frame_files.read_prev_labels(tmp_path / "labels.png", frame.shape, 3)
    np.testing.assert_array_equal(prev, result.output_labels()[0])
    with pytest.raises(InputError, match="are 160x120 but the frame is 320x240"):
        frame_files.read_prev_labels(tmp_path / "labels.png", (240, 320), 3)
    with pytest.raises(InputError, match="but the model has 1 labels"):
        frame_files.read_prev_labels(tmp_path / "labels.png", frame.shape, 1)
    with pytest.raises(InputError, match="must be a 16-bit labels.png"):
        frame_files.read_prev_labels(tmp_path / "labels.jpg", frame.shape, 3)
