"""pcseg map --fuse-every N: only every N-th frame is read, labeled and fused."""

import json
import shutil

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.fusion import fuse_capture, map_job
from pcseg.fusion.build import keyframe_listing
from pcseg.io import open_sequence
from pcseg.io.layouts import base
from pcseg.pipeline.sequence import ListedFrames
from tests import helpers

VOXEL_M = 0.05


def test_the_frames_between_keyframes_are_never_read(synth_capture, tmp_path, monkeypatch):
    folder, _ = synth_capture
    read = []
    original = base.Sequence._read

    def counting_read(self, ref):
        read.append(ref.name)
        return original(self, ref)

    monkeypatch.setattr(base.Sequence, "_read", counting_read)
    out = tmp_path / "map"
    result = map_job({"input": str(folder), "voxel_size": VOXEL_M, "fuse_every": 3,
                      "max_frames": 10, "no_render": True, "no_progress": True}, out)
    names = [r.name for r in open_sequence(folder).refs]
    # Keyframes are listed positions 0, 3, 6, 9 of the 10 mapped; nothing else was decoded.
    assert sorted(set(read)) == [names[i] for i in (0, 3, 6, 9)]
    s = json.loads((out / "summary.json").read_text())
    assert s["fuse_every"] == 3 and s["frames_input"] == 10
    assert s["frames_between_keyframes"] == 6
    assert s["frames_labeled"] == 4 and s["frames_used"] == 4 and s["frames_skipped"] == 0
    assert len(result.map.camera_poses) == 4
    assert np.loadtxt(out / "poses.txt").shape == (4, 8)


def test_an_unreadable_frame_between_keyframes_costs_nothing(synth_capture, tmp_path):
    folder, _ = synth_capture
    copy = tmp_path / "capture"
    shutil.copytree(folder, copy)
    (copy / "depth" / "000001.png").write_bytes(b"not a png")

    def summary(every):
        out = tmp_path / f"every{every}"
        map_job({"input": str(copy), "voxel_size": VOXEL_M, "fuse_every": every,
                 "max_frames": 6, "no_render": True, "no_progress": True}, out)
        return json.loads((out / "summary.json").read_text())

    every1, every2 = summary(1), summary(2)
    assert every1["frames_skipped"] == 1 and every1["skipped"][0]["name"] == "000001"
    assert every1["frames_used"] == 6 - 1 and every1["frames_between_keyframes"] == 0
    # Keyframes 0, 2, 4 and the last, 5.
    assert every2["frames_skipped"] == 0 and every2["frames_used"] == 4
    assert every2["frames_between_keyframes"] == 2 and every2["frames_input"] == 6


def test_the_last_frame_is_a_keyframe_too(synth_capture, tmp_path):
    """Three frames at --fuse-every 3 map their first and last (the map reaches the end of
    the capture, and a capture shorter than N still maps)."""
    folder, _ = synth_capture
    out = tmp_path / "o"
    result = map_job({"input": str(folder), "max_frames": 3, "fuse_every": 3,
                      "voxel_size": VOXEL_M, "no_render": True, "no_progress": True}, out)
    s = json.loads((out / "summary.json").read_text())
    assert s["frames_used"] == 2 and s["frames_between_keyframes"] == 1
    assert len(result.map.camera_poses) == 2


def test_fuse_capture_labels_only_every_nth_frame_of_any_iterable(synth_capture):
    folder, _ = synth_capture
    seq = open_sequence(folder)
    frames = [seq[i] for i in range(8)]
    labeled = []
    capture = fuse_capture(iter(frames), n_labels=3, voxel_size_m=VOXEL_M, fuse_every=3,
                           on_step=lambda step: labeled.append(step.frame.name))
    # Every 3rd from the first, and the last.
    assert labeled == [frames[i].name for i in (0, 3, 6, 7)]
    assert capture.labeled == 4 and capture.between_keyframes == 4
    assert [f.index for f in capture.frames] == [0, 3, 6, 7]
    assert [f.name for f in capture.frames] == labeled


def test_keyframe_listing_keeps_positions_and_the_sequence(synth_capture):
    seq = open_sequence(synth_capture[0])
    listed = ListedFrames(seq, 2, 12)
    keyed = keyframe_listing(listed, 4)
    assert list(keyed.indices) == [2, 6, 10, 11] and keyed.sequence is seq
    assert [f.meta["index"] for f in keyed] == [2, 6, 10, 11]
    assert list(keyframe_listing(ListedFrames(seq, 2, 11), 4).indices) == [2, 6, 10]
    assert list(keyframe_listing(listed, 1).indices) == list(listed.indices)
    with pytest.raises(InputError, match="expected an integer >= 1"):
        keyframe_listing(listed, 0)


def test_odometry_tracks_from_keyframe_to_keyframe(tmp_path):
    """Odometry alone (--no-poses) over a gap of 2 frames at 10 fps: every keyframe
    tracked, the map's floor flat at z = 0."""
    folder, _ = helpers.synth_capture(tmp_path / "capture", n_frames=9, fps=10.0)
    out = tmp_path / "map"
    result = map_job({"input": str(folder), "voxel_size": VOXEL_M, "fuse_every": 2,
                      "no_poses": True, "no_render": True, "no_progress": True}, out)
    s = json.loads((out / "summary.json").read_text())
    assert s["pose_source"] == "odometry" and s["frames_used"] == 5
    assert s["frames_between_keyframes"] == 4 and s["frames_skipped"] == 0
    lmap = result.map
    floor = lmap.points[lmap.labels == lmap.names.index("floor"), 2]
    assert abs(float(np.median(floor))) < 0.01
