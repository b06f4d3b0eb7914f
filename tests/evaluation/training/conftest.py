"""A synthetic labeled frame shared by the training tests."""

import numpy as np
import pytest

from pcseg import synth
from pcseg.evaluation import training


@pytest.fixture(scope="module")
def synth_frame():
    """One noisy synthetic frame, 160x120, with exact classes."""
    return next(synth.make_sequence(4, 1, 160, 120))


@pytest.fixture
def labeled_synth(synth_frame):
    """``synth_frame`` as a :class:`~pcseg.evaluation.training.LabeledFrame` (synth kind)."""
    return training.LabeledFrame(synth_frame.frame, synth_frame.classes.astype(np.int32), "synth")
