"""Writes on a background thread (:mod:`pcseg.output.background`)."""

import threading

import numpy as np
import pytest

from pcseg.output import write_labels_png
from pcseg.output.background import BackgroundWriter


def test_writes_happen_in_order_off_the_calling_thread(tmp_path):
    seen = []

    def record(k):
        seen.append((k, threading.current_thread().name))

    with BackgroundWriter(max_pending=2) as writer:
        for k in range(20):
            writer.submit(record, k)
        writer.drain()
        assert [k for k, _ in seen] == list(range(20))
    assert {name for _, name in seen} == {"pcseg-writer"}


def test_label_pngs_written_in_the_background_are_whole(tmp_path):
    labels = np.arange(12 * 16, dtype=np.int32).reshape(12, 16) % 5 - 1
    with BackgroundWriter() as writer:
        for k in range(6):
            writer.submit(write_labels_png, tmp_path / f"{k:06d}.png", labels)
    import cv2
    for k in range(6):
        png = cv2.imread(str(tmp_path / f"{k:06d}.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(png.astype(np.int32) - 1, labels)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{k:06d}.png" for k in range(6)]


def test_a_failed_write_is_raised_in_the_caller_and_stops_later_writes():
    done = []

    def fail():
        raise OSError(28, "No space left on device")

    go = threading.Event()
    writer = BackgroundWriter()
    writer.submit(go.wait)  # holds the writer until all three are queued
    writer.submit(fail)
    writer.submit(done.append, 1)  # skipped: an earlier write failed
    go.set()
    with pytest.raises(OSError, match="No space left"):
        writer.drain()
    writer.close()
    assert done == []
    with pytest.raises(RuntimeError, match="closed"):
        writer.submit(done.append, 2)
    with pytest.raises(ValueError):
        BackgroundWriter(max_pending=0)


def test_unthreaded_writer_writes_in_submit_and_raises_there():
    seen = []
    writer = BackgroundWriter(threaded=False)
    writer.submit(lambda: seen.append(threading.current_thread().name))
    assert seen == [threading.current_thread().name]  # done before submit returned

    def fail():
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space left"):
        writer.submit(fail)
    writer.drain()
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.submit(seen.append, 2)
    assert not [t for t in threading.enumerate() if t.name == "pcseg-writer"]
