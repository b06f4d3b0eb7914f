"""Minimisers of the energy of :mod:`pcseg.crf.energy`, single- and multi-scale.

Modules, in the order a solve uses them: :mod:`~pcseg.crf.solvers.result` (the starting
labels and the :class:`SolveResult` every solver returns), :mod:`~pcseg.crf.solvers.icm`
(iterated conditional modes, checkerboard updates; compiled with numba when available),
:mod:`~pcseg.crf.solvers.expansion` (alpha-expansion graph cuts) and
:mod:`~pcseg.crf.solvers.multiscale` (:func:`solve`: the top-down scheme over the Haar
pyramid of :mod:`pcseg.crf.pyramid`, with either solver on every level).
"""

from pcseg.crf.solvers.expansion import alpha_expansion
from pcseg.crf.solvers.icm import icm, neighbour_costs
from pcseg.crf.solvers.multiscale import SOLVERS, solve, uncertain_pixels
from pcseg.crf.solvers.result import SolveResult, final_labels, initial_labels

__all__ = ["SOLVERS", "SolveResult", "alpha_expansion", "final_labels", "icm",
           "initial_labels", "neighbour_costs", "solve", "uncertain_pixels"]
