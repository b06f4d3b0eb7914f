"""Random streams of the synthetic data: every draw comes from a seeded Generator.

Everything in :mod:`pcseg.synth` is deterministic from the seeds: every random draw goes
through a :class:`numpy.random.Generator` made here from the seed given, never through
global state. One integer seed feeds several independent streams, keyed by a sub-stream
number: 0 the room (:func:`pcseg.synth.make_room`), 1 the camera trajectory
(:func:`pcseg.synth.make_trajectory`), 2 a frame's noise (:func:`pcseg.synth.render_frame`),
``(3, i)`` the seed of frame ``i`` of a sequence (:func:`pcseg.synth.make_sequence`).
"""

from __future__ import annotations

import numpy as np

from pcseg.errors import InputError


def generator(seed: int | np.random.Generator, *stream: int) -> np.random.Generator:
    """A Generator for ``seed`` and a sub-stream key.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        A non-negative integer, or a Generator, which is returned as is (the stream key
        is then ignored).
    *stream : int
        Sub-stream key; the same seed with different keys gives independent streams.

    Returns
    -------
    numpy.random.Generator
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed is {seed!r}; expected a non-negative integer or a "
                         "numpy.random.Generator")
    if seed < 0:
        raise InputError(f"seed is {seed}; expected a non-negative integer")
    return np.random.default_rng([int(seed), *stream])
