import numpy as np
import pytest

from pcseg import synth
from pcseg.pipeline.frame import LabelConfig
from pcseg.pipeline.sequence import label_sequence


def synthetic_frames(n=5):
    return [s.frame for s in synth.make_sequence(3, n, width=160, height=120)]


def test_sequence_carries_labels_and_ties_pixels():
    frames = synthetic_frames()
    steps = list(label_sequence(frames, LabelConfig(segments=4), "warped"))
    assert [s.index for s in steps] == list(range(len(frames)))
    assert steps[0].motion is None and np.isnan(steps[0].flicker)
    for s in steps[1:]:
        assert s.motion.method == "poses" and s.motion.ok
        assert s.clique == "warped"
        assert s.tied_fraction > 0.5
        # Label identities are stable: few pixels change label against the warped labels.
        assert s.flicker < 0.2
    assert all(s.result.model.n_labels == 4 for s in steps)


def test_same_pixel_ties_every_valid_pixel_and_none_ties_nothing():
    frames = synthetic_frames(3)
    same = list(label_sequence(frames, LabelConfig(segments=3), "same-pixel"))
    none = list(label_sequence(frames, LabelConfig(segments=3), "none"))
    assert all(s.tied_fraction > 0.9 for s in same[1:])
    assert all(s.tied_fraction == 0 for s in none)
    assert all(np.isfinite(s.flicker) for s in none[1:])  # measured even without cliques


def test_inter_frame_term_is_in_the_energy():
    frames = synthetic_frames(2)
    steps = list(label_sequence(frames, LabelConfig(segments=3), "warped"))
    assert "inter-frame" in steps[1].result.parts
    assert "inter-frame" not in steps[0].result.parts


def test_warm_levels_skips_coarse_levels_after_the_first_frame():
    frames = synthetic_frames(3)
    steps = list(label_sequence(frames, LabelConfig(segments=3, warm_levels=1), "warped"))
    assert set(steps[0].result.level_ms) == {0, 1, 2}
    assert all(set(s.result.level_ms) == {0} for s in steps[1:])
    assert all(s.flicker < 0.2 for s in steps[1:])


def test_listed_frames_keep_their_index_and_skip_odd_frames(tmp_path):
    from pcseg.io import open_sequence
    from pcseg.pipeline.sequence import ListedFrames
    from tests.helpers import small_sequence

    o = small_sequence(tmp_path / "s", frames=5, width=64, odd=(1,))
    (tmp_path / "s" / "rgb" / "003.png").write_bytes(b"\x89PNG truncated")
    seq = open_sequence(o["input"], "folders", color_glob=o["color_glob"],
                        depth_glob=o["depth_glob"], depth_scale=1000.0,
                        intrinsics=o["intrinsics"])
    listed = ListedFrames(seq, stop=5)
    assert len(listed) == 5 and listed.current is None
    steps = list(label_sequence(listed, LabelConfig(segments=2, levels=1, rounds=1), "none"))
    # frame 1 has another size, frame 3 cannot be read: gaps, not a shift
    assert [s.source_index for s in steps] == [0, 2, 4] and [s.index for s in steps] == [0, 1, 2]
    assert [s.frame.name for s in steps] == ["000", "002", "004"]
    assert [(i, n) for i, n, _ in listed.skipped] == [(1, "001"), (3, "003")]
    assert "32x24 but frame '000' is 64x48" in listed.skipped[0][2] and listed.current == 4
    assert [s.source_index for s in label_sequence(ListedFrames(seq, 3, 5), LabelConfig(
        segments=2, levels=1, rounds=1), "none")] == [4]  # --start 3
    # frames given as a plain list count from 0
    frames = synthetic_frames(2)
    assert [s.source_index for s in label_sequence(frames, LabelConfig(segments=2))] == [0, 1]


def test_reading_ahead_gives_the_same_labels_and_leaves_no_thread():
    import threading

    frames = synthetic_frames(4)
    cfg = LabelConfig(segments=3)
    ahead = [s.result.labels for s in label_sequence(frames, cfg, "warped", read_ahead=True)]
    inline = [s.result.labels for s in label_sequence(frames, cfg, "warped", read_ahead=False)]
    assert all(np.array_equal(a, b) for a, b in zip(ahead, inline, strict=True))
    # Closed after one frame: the worker (which had the next frame in flight) is gone.
    steps = label_sequence(frames, cfg, "warped", read_ahead=True)
    next(steps)
    steps.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("pcseg-read-ahead")]


def test_no_read_ahead_thread_on_one_cpu(monkeypatch):
    """Pinned to one CPU, the frames are prepared on the calling thread (a worker there
    overlaps nothing); with a spare CPU, on the worker."""
    import threading

    from pcseg.pipeline import frame as frame_module
    from pcseg.pipeline import sequence

    seen = []
    real = sequence.frame_inputs

    def record(frame, config=None):
        seen.append(threading.current_thread().name)
        return real(frame, config)

    # Prepared ahead (the sequence's worker) or by label_frame itself.
    monkeypatch.setattr(sequence, "frame_inputs", record)
    monkeypatch.setattr(frame_module, "frame_inputs", record)
    frames = synthetic_frames(2)
    cfg = LabelConfig(segments=2, levels=1, rounds=1)
    for cpus, where in (({0}, "MainThread"), ({0, 1}, "pcseg-read-ahead")):
        monkeypatch.setattr(sequence.os, "sched_getaffinity", lambda pid, c=cpus: c)
        assert sequence.spare_cpu() == (len(cpus) > 1)
        seen.clear()
        list(label_sequence(frames, cfg, "none"))
        assert len(seen) == 2 and all(name.startswith(where) for name in seen)


def test_an_error_preparing_a_frame_read_ahead_comes_when_that_frame_is_due():
    from pcseg.errors import InputError

    frames = synthetic_frames(3)
    bad = frames[1]
    frames[1] = type(bad)(bad.color, np.zeros_like(bad.depth_m), bad.intrinsics, name="empty")
    steps = label_sequence(frames, LabelConfig(segments=3, levels=1, rounds=1), "none",
                           read_ahead=True)
    first = next(steps)  # frame 1 is already prepared (and failed) on the worker
    assert first.index == 0
    with pytest.raises(InputError, match="empty: no pixel has both a depth and a normal"):
        next(steps)
