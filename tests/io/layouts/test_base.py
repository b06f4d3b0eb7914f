"""Tests of pcseg.io.layouts.base: a Sequence reads lazily and skips bad frames."""

import logging
import shutil

import pytest

import pcseg.io.layouts.base as base
from pcseg.errors import InputError
from pcseg.io import open_sequence
from tests.helpers import SAMPLES


def test_corrupt_and_missing_frames_are_skipped(tmp_path, caplog):
    seq_dir = tmp_path / "seq"
    shutil.copytree(SAMPLES / "sevenscenes_3", seq_dir)
    depth = seq_dir / "frame-000001.depth.png"
    data = depth.read_bytes()
    depth.chmod(0o644)
    depth.write_bytes(data[: len(data) // 2])
    seq = open_sequence(seq_dir)
    with caplog.at_level(logging.WARNING, logger="pcseg.io.layouts.base"):
        names = [f.name for f in seq]
    assert names == ["frame-000000", "frame-000002"]
    assert len(seq.skipped) == 1 and seq.skipped[0][0] == "frame-000001"
    assert "could not be decoded" in seq.skipped[0][1]
    assert "skipping frame frame-000001" in caplog.text
    with pytest.raises(InputError, match="could not be decoded"):
        seq[1]
    # A frame whose colour file is missing is still listed, then skipped when read.
    (seq_dir / "frame-000002.color.jpg").unlink()
    seq = open_sequence(seq_dir)
    assert len(seq) == 3
    assert [f.name for f in seq] == ["frame-000000"]
    assert [n for n, _ in seq.skipped] == ["frame-000001", "frame-000002"]
    assert "does not exist" in seq.skipped[1][1]


def test_frames_are_read_lazily(monkeypatch):
    calls = []
    real = base.read_color
    monkeypatch.setattr(base, "read_color", lambda p: calls.append(p) or real(p))
    seq = open_sequence(SAMPLES / "nyu_sync")
    assert calls == []
    it = iter(seq)
    first = next(it)
    assert len(calls) == 1 and first.name == "rgb_00000"
    del first
    assert len(list(it)) == 2 and len(calls) == 3
