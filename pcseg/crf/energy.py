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
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pcseg import kernels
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


@dataclass
class EnergyTerms:
    """All terms of the energy on one grid.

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
    ties : list of LabelTie
    best : (H, W) int32, optional
        The label of least unary (ties not included), -1 on invalid pixels, when the
        producer of the unaries computed it on the way; see :meth:`unary_argmin`.
    """

    unary: np.ndarray
    w_right: np.ndarray
    w_down: np.ndarray
    valid: np.ndarray
    ties: list = field(default_factory=list)
    best: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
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
    def shape(self):
        return self.unary.shape[:2]

    @property
    def n_labels(self):
        return self.unary.shape[2]

    def with_ties(self, ties):
        """The same terms with another list of ties."""
        return replace(self, ties=list(ties))

    def tie_arrays(self):
        """The ties stacked: labels (T, H, W) int32 and weights (T, H, W) float32.

        Cached: the terms of one solve are read many times and never changed in place
        (:meth:`with_ties` makes new terms).
        """
        key = tuple(id(t) for t in self.ties)
        cached = self.__dict__.get("_tie_cache")
        if cached is not None and cached[0] == key:
            return cached[1]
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
            weights = np.broadcast_to(np.array([t.weight for t in self.ties], np.float32)
                                      [:, None, None], labels.shape)
        else:
            weights = np.empty((len(self.ties), h, w), dtype=np.float32)
            for i, tie in enumerate(self.ties):
                weights[i] = tie.weight
        self.__dict__["_tie_cache"] = (key, (labels, weights))
        return labels, weights

    def unary_argmin(self):
        """(H, W) int32: the label of least unary without the ties, -1 on invalid pixels
        (``best`` when given, else computed once)."""
        if self.best is None:
            self.best = self.with_ties([]).argmin()
        return self.best

    def argmin(self):
        """(H, W) int32: the label of least unary (ties included), -1 on invalid pixels."""
        if kernels.AVAILABLE:
            out = np.empty(self.shape, dtype=np.int32)
            kernels.tied_argmin(self.unary, self.valid, *self.tie_arrays(), out)
            return out
        return np.where(self.valid, self.folded().unary.argmin(axis=2), -1).astype(np.int32)

    def folded(self):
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


def tie_unary(tie, n_labels):
    """The tie as a unary term: (H, W, K) float32 with ``weight [k != P_s]``."""
    ref = tie.labels
    weight = np.broadcast_to(np.asarray(tie.weight, dtype=np.float32), ref.shape)
    weight = np.where(ref >= 0, weight, 0.0).astype(np.float32)
    out = np.repeat(weight[:, :, None], n_labels, axis=2)
    rows, cols = np.nonzero(ref >= 0)
    out[rows, cols, ref[rows, cols]] = 0.0
    return out


def potts_weights(regions, lbp_right, lbp_down, valid, beta=0.5, eps=0.05, use_regions=True,
                  use_lbp=True):
    """Region/LBP-weighted Potts edge weights (eq. 8), beta included.

    ``w_rs = beta * ([R_r == R_s] (1 - D_LBP(r, s)) + eps [R_r != R_s])``; with
    ``use_regions=False`` every pair counts as same-region, with ``use_lbp=False``
    D_LBP = 0 (so both off gives the plain Potts model of eq. 5: ``w_rs = beta``).

    Parameters
    ----------
    regions : (H, W) int32
        Edge-region ids, -1 where invalid.
    lbp_right : (H, W-1) float32
        D_LBP between horizontal neighbours, in [0, 1].
    lbp_down : (H-1, W) float32
        D_LBP between vertical neighbours.
    valid : (H, W) bool
    beta : float
    eps : float
        Weight (relative to beta) of a clique that crosses a region boundary.

    Returns
    -------
    w_right : (H, W-1) float32
    w_down : (H-1, W) float32
    """
    out = []
    for sl_a, sl_b, d in (((slice(None), slice(None, -1)), (slice(None), slice(1, None)), lbp_right),
                          ((slice(None, -1), slice(None)), (slice(1, None), slice(None)), lbp_down)):
        both = valid[sl_a] & valid[sl_b]
        inside = 1.0 - d if use_lbp else np.ones_like(d)
        if use_regions:
            same = regions[sl_a] == regions[sl_b]
            w = np.where(same, inside, eps)
        else:
            w = inside
        out.append(np.where(both, beta * w, 0.0).astype(np.float32))
    return out[0], out[1]


def energy_parts(labels, terms):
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
    valid = terms.valid
    k = terms.n_labels
    lab = np.where(valid, labels, 0)
    if (lab < 0).any() or (lab >= k).any():
        raise InputError(f"labels on valid pixels must be in 0..{k - 1}; found "
                         f"{int(lab.min())}..{int(lab.max())}")
    if kernels.AVAILABLE:
        out = np.zeros(2 + len(terms.ties))
        kernels.energy_parts(terms.unary, terms.w_right, terms.w_down, valid,
                             lab.astype(np.int32, copy=False), *terms.tie_arrays(), out)
        return named_parts(out, terms.ties)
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


def named_parts(values, ties):
    """The energy parts as a dict from their values in kernel order.

    Parameters
    ----------
    values : (2 + T,) float
        Unary, pairwise, then one value per tie.
    ties : list of LabelTie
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


def energy(labels, terms):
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
