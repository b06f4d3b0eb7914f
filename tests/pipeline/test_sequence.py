import numpy as np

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
