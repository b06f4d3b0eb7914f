"""The CRF energy on one grid level, in PyMaxflow's layout.

A labeling is an (H, W) int32 array with values in 0..K-1 on valid pixels and -1 on
invalid ones. The energy is

    E(L) = sum_s U[s, L_s]                                       (unary, C1)
         + sum_{(r, s) horizontal} w_right[r] [L_r != L_s]
         + sum_{(r, s) vertical}   w_down[r]  [L_r != L_s]       (region Potts, C2)
         + sum_t sum_s tie_t.weight[s] [L_s != tie_t.labels[s]]  (label ties, C3 / C4)

where the edge weights already contain beta (eq. 8: ``w_rs = beta ([R_r == R_s]
(1 - D_LBP(r, s)) + eps [R_r != R_s])``), and a label tie holds a reference labeling:
the parent level's labels for the inter-scale term (weight beta2, eq. 6) or the
previous frame's labels for the inter-frame term (weight beta3, eq. 10). A tie with
reference label -1 at a pixel adds nothing there. Invalid pixels take no part: their
edges have weight 0 and their unaries are ignored.

Every solver is scored with :func:`energy`, so results of different solvers compare.

The per-pixel loops (tied argmin, starting labels, energy parts) have a numba kernel
beside their numpy reference; :mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.errors import InputError


@dataclass
class LabelTie:
    """A Potts tie of every pixel to a reference label, ``weight [L_s != labels_s]``.

    Attributes
    ----------
    labels : (H, W) int32
        Reference labels, -1 where there is no tie.
    weight : float or (H, W) float32
    name : str
        ``"inter-scale"`` or ``"inter-frame"``, for reports.
    """

    labels: np.ndarray
    weight: float | np.ndarray
    name: str = "tie"


@dataclass(frozen=True)
class EnergyTerms:
    """All terms of the energy on one grid.

    Frozen, and its arrays are never changed in place: the terms of one solve are read
    many times, so what is derived from them (the stacked ties, the unary argmin) is
    computed once per instance. :meth:`with_ties` makes new terms.

    Attributes
    ----------
    unary : (H, W, K) float32
        U[s, k], the cost of label k at pixel s.
    w_right : (H, W-1) float32
        Weight of the Potts clique between (r, c) and (r, c+1).
    w_down : (H-1, W) float32
        Weight of the Potts clique between (r, c) and (r+1, c).
    valid : (H, W) bool
        Pixels that are labeled.
    ties : tuple of LabelTie
        Any sequence is accepted and kept as a tuple.
    best : (H, W) int32, optional
        The label of least unary (ties not included), -1 on invalid pixels, when the
        producer of the unaries computed it on the way; see :meth:`unary_argmin`.
    """

    unary: np.ndarray
    w_right: np.ndarray
    w_down: np.ndarray
    valid: np.ndarray
    ties: Sequence[LabelTie] = ()
    best: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        # A tuple, so that the cached tie stack cannot go stale.
        object.__setattr__(self, "ties", tuple(self.ties))
        if self.unary.ndim != 3:
            raise InputError(f"unary has shape {self.unary.shape}; expected (H, W, K)")
        h, w, _ = self.unary.shape
        for name, arr, shape in (("w_right", self.w_right, (h, w - 1)),
                                 ("w_down", self.w_down, (h - 1, w)),
                                 ("valid", self.valid, (h, w))):
            if arr.shape != shape:
                raise InputError(f"{name} has shape {arr.shape}; expected {shape}")
        if self.best is not None and self.best.shape != (h, w):
            raise InputError(f"best has shape {self.best.shape}; expected {(h, w)}")
        for tie in self.ties:
            if tie.labels.shape != (h, w):
                raise InputError(f"{tie.name} labels have shape {tie.labels.shape}; "
                                 f"expected {(h, w)}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.unary.shape[:2]

    @property
    def n_labels(self) -> int:
        return self.unary.shape[2]

    def with_ties(self, ties: Sequence[LabelTie]) -> EnergyTerms:
        """The same terms with another list of ties."""
        return replace(self, ties=tuple(ties))

    def tie_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The ties stacked: labels (T, H, W) int32 and weights (max(T, 1), H, W) float32.

        Computed once per terms (see the class docstring).
        """
        return self._tie_stack

    @cached_property
    def _tie_stack(self) -> tuple[np.ndarray, np.ndarray]:
        h, w = self.shape
        if len(self.ties) == 1:
            # One tie (the usual case on all but the finest level): a view, no copy.
            labels = np.ascontiguousarray(self.ties[0].labels, dtype=np.int32)[None]
        else:
            labels = np.empty((len(self.ties), h, w), dtype=np.int32)
            for i, tie in enumerate(self.ties):
                labels[i] = tie.labels
        if all(np.ndim(tie.weight) == 0 for tie in self.ties):
            # Constant weights: a broadcast view, so the kernels read one cached value
            # per tie instead of a whole plane.
            # With no ties, one unused zero plane: the kernels take the tie count from the
            # labels, and one array type (strided, read-only) means one compilation.
            values = [t.weight for t in self.ties] or [0.0]
            weights = np.broadcast_to(np.array(values, np.float32)[:, None, None],
                                      (len(values), h, w))
        else:
            weights = np.empty((len(self.ties), h, w), dtype=np.float32)
            for i, tie in enumerate(self.ties):
                weights[i] = tie.weight
        return labels, weights

    def unary_argmin(self) -> np.ndarray:
        """(H, W) int32: the label of least unary without the ties, -1 on invalid pixels
        (``best`` when given, else computed once)."""
        return self._untied_argmin if self.best is None else self.best

    @cached_property
    def _untied_argmin(self) -> np.ndarray:
        return self.with_ties([]).argmin()

    def argmin(self) -> np.ndarray:
        """(H, W) int32: the label of least unary (ties included), -1 on invalid pixels."""
        return tied_argmin(self)

    def folded(self) -> EnergyTerms:
        """Unaries with every tie folded in, and no ties.

        A tie is a unary in disguise: ``weight [k != P_s]`` is added to ``U[s, k]`` for
        every k. The result has exactly the same energy for every labeling.
        """
        if not self.ties:
            return self
        unary = self.unary.copy()
        for tie in self.ties:
            unary += tie_unary(tie, self.n_labels)
        return EnergyTerms(unary, self.w_right, self.w_down, self.valid, [])


def tie_unary(tie: LabelTie, n_labels: int) -> np.ndarray:
    """The tie as a unary term: (H, W, K) float32 with ``weight [k != P_s]``."""
    ref = tie.labels
    weight = np.broadcast_to(np.asarray(tie.weight, dtype=np.float32), ref.shape)
    weight = np.where(ref >= 0, weight, 0.0).astype(np.float32)
    out = np.repeat(weight[:, :, None], n_labels, axis=2)
    rows, cols = np.nonzero(ref >= 0)
    out[rows, cols, ref[rows, cols]] = 0.0
    return out


@kernel(inline=True)
def _tied_best(unary, tie_labels, tie_weight, r, c, cost):
    """The label of least unary at pixel (r, c) with the ties folded in (``cost`` (K,)
    float64 is scratch); inlined into the kernels below."""
    k = unary.shape[2]
    for j in range(k):
        cost[j] = unary[r, c, j]
    for t in range(tie_labels.shape[0]):
        ref = tie_labels[t, r, c]
        if ref >= 0:
            cost[ref] -= tie_weight[t, r, c]
    best = 0
    for j in range(1, k):
        if cost[j] < cost[best]:
            best = j
    return best


@kernel
def _tied_argmin_kernel(unary, valid, tie_labels, tie_weight, out, cost):
    """Per-pixel label of least unary with the ties folded in (-1 on invalid pixels);
    ``cost`` (K,) float64 scratch."""
    h, w, k = unary.shape
    for r in range(h):
        for c in range(w):
            out[r, c] = _tied_best(unary, tie_labels, tie_weight, r, c, cost) if valid[r, c] \
                else -1


def _tied_argmin_numba(terms: EnergyTerms) -> np.ndarray:
    out = np.empty(terms.shape, dtype=np.int32)
    _tied_argmin_kernel(terms.unary, terms.valid, *terms.tie_arrays(), out,
                        np.empty(terms.n_labels, np.float64))
    return out


@dispatch(_tied_argmin_numba)
def tied_argmin(terms: EnergyTerms) -> np.ndarray:
    """The label of least unary with the ties folded in.

    Parameters
    ----------
    terms : EnergyTerms

    Returns
    -------
    (H, W) int32
        -1 on invalid pixels.
    """
    return np.where(terms.valid, terms.folded().unary.argmin(axis=2), -1).astype(np.int32)


@kernel
def _start_labels_kernel(init, unary, valid, tie_labels, tie_weight, out, cost):
    """Starting labels in one pass: ``init`` where it is a label (0..K-1), the label of
    least unary with the ties folded in on valid pixels where it is not, 0 on invalid
    pixels; ``cost`` (K,) float64 scratch."""
    h, w, k = unary.shape
    for r in range(h):
        for c in range(w):
            lab = init[r, c]
            if not valid[r, c]:
                out[r, c] = 0
            elif 0 <= lab < k:
                out[r, c] = lab
            else:
                out[r, c] = _tied_best(unary, tie_labels, tie_weight, r, c, cost)


def _start_labels_numba(terms: EnergyTerms, init: np.ndarray) -> np.ndarray:
    # Unusable starting labels (a warped previous frame's holes) are filled where they
    # are: the argmin of the whole frame is not needed.
    lab = np.empty(terms.shape, dtype=np.int32)
    _start_labels_kernel(np.ascontiguousarray(init, dtype=np.int32), terms.unary,
                         terms.valid, *terms.tie_arrays(), lab,
                         np.empty(terms.n_labels, np.float64))
    return lab


@dispatch(_start_labels_numba)
def start_labels(terms: EnergyTerms, init: np.ndarray) -> np.ndarray:
    """A solver's starting labels from a warm start that may have holes.

    Parameters
    ----------
    terms : EnergyTerms
    init : (H, W) int
        Starting labels; values outside 0..K-1 (such as -1) are holes.

    Returns
    -------
    (H, W) int32
        ``init`` where it is a label, :func:`tied_argmin` in the holes, 0 on invalid
        pixels.
    """
    lab = np.where(terms.valid, init, 0).astype(np.int32, copy=False)
    bad = (lab < 0) | (lab >= terms.n_labels)
    if bad.any():
        lab[bad] = terms.argmin()[bad]
    lab[~terms.valid] = 0
    return lab


@kernel
def _energy_parts_kernel(unary, w_right, w_down, valid, labels, tie_labels, tie_weight, out):
    """out[0] = unary sum, out[1] = Potts sum, out[2 + t] = tie t's sum (labels on valid
    pixels must be in range; invalid pixels are skipped, their edges have weight 0)."""
    h, w, k = unary.shape
    n_ties = tie_labels.shape[0]
    for i in range(out.shape[0]):
        out[i] = 0.0
    for r in range(h):
        for c in range(w):
            if not valid[r, c]:
                continue
            lab = labels[r, c]
            out[0] += unary[r, c, lab]
            if c < w - 1 and labels[r, c + 1] != lab and valid[r, c + 1]:
                out[1] += w_right[r, c]
            if r < h - 1 and labels[r + 1, c] != lab and valid[r + 1, c]:
                out[1] += w_down[r, c]
            for t in range(n_ties):
                ref = tie_labels[t, r, c]
                if ref >= 0 and ref != lab:
                    out[2 + t] += tie_weight[t, r, c]


def energy_parts(labels: np.ndarray, terms: EnergyTerms) -> dict[str, float]:
    """The energy split into its terms.

    Parameters
    ----------
    labels : (H, W) int
        0..K-1 on valid pixels (values elsewhere are ignored).
    terms : EnergyTerms

    Returns
    -------
    dict
        ``unary``, ``pairwise`` and one entry per tie name, and ``total``; floats.
    """
    if labels.shape != terms.shape:
        raise InputError(f"labels have shape {labels.shape}; expected {terms.shape}")
    k = terms.n_labels
    lab = np.where(terms.valid, labels, 0)
    if (lab < 0).any() or (lab >= k).any():
        raise InputError(f"labels on valid pixels must be in 0..{k - 1}; found "
                         f"{int(lab.min())}..{int(lab.max())}")
    return _checked_energy_parts(lab, terms)


def _checked_energy_parts_numba(lab: np.ndarray, terms: EnergyTerms) -> dict[str, float]:
    out = np.zeros(2 + len(terms.ties))
    _energy_parts_kernel(terms.unary, terms.w_right, terms.w_down, terms.valid,
                         lab.astype(np.int32, copy=False), *terms.tie_arrays(), out)
    return named_parts(out, terms.ties)


@dispatch(_checked_energy_parts_numba)
def _checked_energy_parts(lab: np.ndarray, terms: EnergyTerms) -> dict[str, float]:
    """:func:`energy_parts` of labels already checked, 0..K-1 everywhere."""
    valid = terms.valid
    u = np.take_along_axis(terms.unary, lab[:, :, None], axis=2)[:, :, 0]
    parts = {"unary": float(u[valid].sum(dtype=np.float64))}
    pw = (terms.w_right * (lab[:, :-1] != lab[:, 1:])).sum(dtype=np.float64)
    pw += (terms.w_down * (lab[:-1, :] != lab[1:, :])).sum(dtype=np.float64)
    parts["pairwise"] = float(pw)
    for tie in terms.ties:
        weight = np.broadcast_to(np.asarray(tie.weight, dtype=np.float32), lab.shape)
        differ = valid & (tie.labels >= 0) & (lab != tie.labels)
        parts[tie.name] = parts.get(tie.name, 0.0) + float(weight[differ].sum(dtype=np.float64))
    parts["total"] = float(sum(parts.values()))
    return parts


def named_parts(values: np.ndarray, ties: Sequence[LabelTie]) -> dict[str, float]:
    """The energy parts as a dict from their values in kernel order.

    Parameters
    ----------
    values : (2 + T,) float
        Unary, pairwise, then one value per tie.
    ties : sequence of LabelTie
        The T ties, in order (ties of one name are summed).

    Returns
    -------
    dict
        As :func:`energy_parts` returns it.
    """
    parts = {"unary": float(values[0]), "pairwise": float(values[1])}
    for i, tie in enumerate(ties):
        parts[tie.name] = parts.get(tie.name, 0.0) + float(values[2 + i])
    parts["total"] = float(np.sum(values))
    return parts


def energy(labels: np.ndarray, terms: EnergyTerms) -> float:
    """Total energy of a labeling (see the module docstring for the formula).

    Parameters
    ----------
    labels : (H, W) int
    terms : EnergyTerms

    Returns
    -------
    float
    """
    return energy_parts(labels, terms)["total"]
