"""Tests of pcseg.io.layouts.pairing: timestamp association."""

from pcseg.io import associate_timestamps


def test_associate_timestamps_is_greedy_and_unique():
    pairs = associate_timestamps([0.0, 0.01, 0.5], [0.008, 0.5, 0.9], max_dt_s=0.02)
    # 0.01 is closer to 0.008 than 0.0 is, so it wins; 0.0 is left unpaired.
    assert pairs == [(1, 0), (2, 1)]
    assert associate_timestamps([0.0], [1.0]) == []
