"""What every solver returns, and the starting and final labels they share.

Both solvers (:mod:`pcseg.crf.solvers.icm`, :mod:`pcseg.crf.solvers.expansion`) start
from :func:`initial_labels` and return a :class:`SolveResult` with the energy computed by
:func:`pcseg.crf.energy.energy`, so that different solvers compare.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pcseg.crf.energy import EnergyTerms, start_labels
from pcseg.errors import InputError


@dataclass
class SolveResult:
    """Output of a solver.

    Attributes
    ----------
    labels : (H, W) int32
        0..K-1 on valid pixels, -1 elsewhere.
    energy : float
        Energy of ``labels`` under the finest-level terms.
    parts : dict
        The energy split into unary, pairwise and ties.
    trace : list of (int, float)
        (level, energy at that level) after every sweep / move, coarsest level first.
    level_ms : dict
        Milliseconds spent solving each level.
    """

    labels: np.ndarray
    energy: float
    parts: dict[str, float] = field(default_factory=dict)
    trace: list[tuple[int, float]] = field(default_factory=list)
    level_ms: dict[int, float] = field(default_factory=dict)


def initial_labels(terms: EnergyTerms, init: np.ndarray | None) -> np.ndarray:
    """A solver's starting labels.

    Parameters
    ----------
    terms : EnergyTerms
    init : (H, W) int, optional
        Warm start; its holes (values outside 0..K-1) take the tied unary minimum.

    Returns
    -------
    (H, W) int32
        The tied unary minimum (``init`` None) or the filled ``init``; 0 on invalid pixels.
    """
    if init is None:
        lab = terms.argmin()
        lab[~terms.valid] = 0
        return lab
    if init.shape != terms.shape:
        raise InputError(f"initial labels have shape {init.shape}; expected {terms.shape}")
    return start_labels(terms, init)


def final_labels(labels: np.ndarray, terms: EnergyTerms) -> np.ndarray:
    """(H, W) int32: ``labels`` with -1 on the invalid pixels of ``terms``."""
    return np.where(terms.valid, labels, -1).astype(np.int32, copy=False)
