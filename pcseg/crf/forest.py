"""Learned class models: a random forest over colour and gravity-aware geometry.

A :class:`ForestModel` is a trained classifier (scikit-learn's random forest, fitted by
:func:`pcseg.evaluation.training.train_forest`) stored as plain arrays: for every tree
the ``children_left``, ``children_right``, ``feature``, ``threshold`` and ``value`` arrays
of scikit-learn's ``tree_``. It predicts with its own traversal (a numba kernel beside the
numpy reference, chosen by :mod:`pcseg.compiled`), so a model file never holds code and is
read without pickle (:func:`load_forest`).

Its features are those of :func:`pcseg.crf.features.geometry.frame_features`: Lab colour,
its local mean and texture, height above the floor, the normal against up, depth and
image row, from the frame's own gravity estimate, and (version 2) the untrained structure
mode's layout evidence: its geometric floor / ceiling / wall costs and the offset in
front of the nearest layout wall (computed only for a model whose trees split on them).
The unary of class k at pixel s is

    D(s, k) = -w log max(p_k(s), p_min)

with p_k(s) the forest's class probability (the mean of the trees' leaf class fractions)
and w the model's ``unary_weight`` (1 unless trained otherwise).
Unlike the Gaussian models' densities these unaries are already (negative)
log-probabilities: a pixel's best two labels differ by log(p1 / p2), at most
-log p_min (6.9 nats for the default p_min = 1e-3), which is the scale the CRF's Potts
terms can overrule where the forest is unsure.

A forest of the ``structure`` label kind can instead be a prior of the untrained
structure mode (:class:`ForestPrior`, ``pcseg label --labels structure --model M``): its
``-log p`` terms, weighted by the file's ``settings.structure_prior_weight``, are added
to the structure mode's own unaries (a product of experts), whose spread
``settings.structure_prior_cap`` bounds; with ``settings.structure_prior_keep_pictures``
the prior is left off the pixels of the structure mode's picture rule.

Model files are ``.npz`` archives (:func:`save_forest`) of the tree arrays and one
``meta`` string, JSON::

    {"format": "pcseg-forest-model", "version": 2, "features": ["L", ...],
     "classes": [{"id": 5, "name": "floor"}, ...], "settings": {...},
     "label_kind": "nyu13", "training": {...}}

The version names the feature set the splits index
(:data:`pcseg.crf.features.geometry.FEATURE_SETS`): version 1 files (before the structure
features) are still read, as their channels are the first ones of version 2; ``features``
must be exactly that version's list, so that a file from a pcseg with other features is
refused rather than read with shifted columns.

:func:`load_label_model` reads either kind of model file (this one or the JSON Gaussian
models of :mod:`pcseg.crf.models`).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.atomic import write_bytes
from pcseg.compiled import dispatch, kernel
from pcseg.crf.features.geometry import (
    DEFAULT_CAMERA_HEIGHT_M,
    FEATURE_SETS,
    GEOMETRY_FEATURES,
    STRUCTURE_FEATURES,
    frame_features,
)
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.crf.features import Features
    from pcseg.crf.models import ClassModel

__all__ = ["FOREST_FORMAT", "FOREST_VERSION", "MAX_CLASSES", "MAX_NODES", "MAX_TREES",
           "ForestModel", "ForestPrior", "check_prior_settings", "forest_probabilities",
           "is_forest_file", "load_forest", "load_label_model", "save_forest"]

FOREST_FORMAT = "pcseg-forest-model"
#: The version written for models over the full :data:`GEOMETRY_FEATURES`.
FOREST_VERSION = max(FEATURE_SETS)
#: Bounds checked on load: a file beyond them is refused before its arrays are read.
MAX_CLASSES = 256
MAX_TREES = 2000
MAX_NODES = 20_000_000
_MAX_UNCOMPRESSED_BYTES = 2 * 1024 ** 3
_ARRAYS = ("tree_nodes", "children_left", "children_right", "feature", "threshold", "value")
_ZIP_MAGIC = b"PK\x03\x04"


@dataclass
class ForestModel:
    """A random forest of decision trees, as flat arrays, with its classes.

    Attributes
    ----------
    tree_nodes : (T,) int64
        Nodes per tree; tree t's nodes are rows ``offset[t] .. offset[t] + tree_nodes[t]``
        of the node arrays.
    children_left, children_right : (N,) int32
        Child of each node within its tree (scikit-learn's ``tree_`` numbering), -1 on leaves.
    feature : (N,) int32
        Feature tested at each split node (ignored on leaves).
    threshold : (N,) float64
        A pixel goes left when ``x[feature] <= threshold``.
    value : (N, K) float32
        Class fractions of each node (rows sum to 1).
    names : list of str
        Class names, one per label.
    ids : list of int
        Class id of each label (for example the NYU class number).
    feature_names : tuple of str
        The channels the splits index: a feature set of
        :data:`pcseg.crf.features.geometry.FEATURE_SETS` (default all of
        :data:`GEOMETRY_FEATURES`).
    settings : dict
        ``context_fraction``, ``camera_height_m``, ``min_probability`` (p_min),
        ``unary_weight`` (w), ``max_walls`` (of the structure features) and, for a
        structure-mode prior (:class:`ForestPrior`), ``structure_prior_weight`` and
        ``structure_prior_cap``.
    extra : dict
        Entries of the model file kept as they are (``label_kind``, ``training``).
    """

    tree_nodes: np.ndarray
    children_left: np.ndarray
    children_right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    value: np.ndarray
    names: list = field(default_factory=list)
    ids: list = field(default_factory=list)
    feature_names: tuple = GEOMETRY_FEATURES
    settings: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    supervised: bool = True

    def __post_init__(self) -> None:
        self.feature_names = tuple(self.feature_names)
        if self.feature_names not in FEATURE_SETS.values():
            raise InputError(f"forest model uses features {list(self.feature_names)}; this "
                             f"pcseg computes {list(GEOMETRY_FEATURES)} (version "
                             f"{FOREST_VERSION}) or the first {len(FEATURE_SETS[1])} of them "
                             "(version 1)")
        _check_arrays(self, "forest model")
        self.settings = {"context_fraction": 0.025, "camera_height_m": DEFAULT_CAMERA_HEIGHT_M,
                         "min_probability": 1e-3, "unary_weight": 1.0, "max_walls": 4,
                         **dict(self.settings)}
        mw = self.settings["max_walls"]
        if not (isinstance(mw, int) and not isinstance(mw, bool) and 1 <= mw <= 16):
            raise InputError(f"forest model max_walls is {mw!r}; expected an integer 1..16")
        p_min = self.settings["min_probability"]
        if not (isinstance(p_min, (int, float)) and 0 < p_min < 1):
            raise InputError(f"forest model min_probability is {p_min!r}; expected 0 < p < 1")
        w = self.settings["unary_weight"]
        if not (isinstance(w, (int, float)) and 0 < w <= 100):
            raise InputError(f"forest model unary_weight is {w!r}; expected 0 < w <= 100")
        check_prior_settings(self.settings.get("structure_prior_weight"),
                             self.settings.get("structure_prior_cap"), "forest model ")
        keep = self.settings.get("structure_prior_keep_pictures", False)
        if not isinstance(keep, bool):
            raise InputError(f"forest model structure_prior_keep_pictures is {keep!r}; expected "
                             "true or false")
        k = self.value.shape[1]
        self.names = [str(n) for n in self.names] or [f"class {i}" for i in range(k)]
        self.ids = [int(i) for i in self.ids] if len(self.ids) else list(range(k))
        if len(self.names) != k or len(self.ids) != k:
            raise InputError(f"forest model has {k} classes but {len(self.names)} names and "
                             f"{len(self.ids)} ids")
        if len(set(self.ids)) != k:
            raise InputError(f"forest model class ids {self.ids} repeat; expected one label "
                             "per class")
        self._roots = np.concatenate([[0], np.cumsum(self.tree_nodes)[:-1]]).astype(np.int64)
        # Global child indices for the traversal (-1 stays -1 on leaves).
        off = np.repeat(self._roots, self.tree_nodes)
        self._left = np.where(self.children_left >= 0, self.children_left + off, -1)
        self._right = np.where(self.children_right >= 0, self.children_right + off, -1)
        # The kernel's node table: (left, right, feature) int32 side by side for locality,
        # and float32 thresholds rounded down, so that for float32 x, ``x <= t32`` exactly
        # when ``x <= t64`` (scikit-learn's float64 comparison).
        self._nodes = np.stack([self._left, self._right, self.feature], axis=1).astype(np.int32)
        t32 = self.threshold.astype(np.float32)
        above = t32.astype(np.float64) > self.threshold
        t32[above] = np.nextafter(t32[above], np.float32(-np.inf))
        self._threshold32 = t32

    @property
    def n_labels(self) -> int:
        """Number of classes K."""
        return int(self.value.shape[1])

    @property
    def n_trees(self) -> int:
        """Number of trees T."""
        return len(self.tree_nodes)

    @property
    def version(self) -> int:
        """The model file version of this model's feature set."""
        return next(v for v, f in FEATURE_SETS.items() if f == self.feature_names)

    @property
    def structure_prior_weight(self) -> float | None:
        """The weight w of this model as a structure-mode prior (:class:`ForestPrior`), or
        None for a model that labels on its own."""
        w = self.settings.get("structure_prior_weight")
        return None if w is None else float(w)

    @property
    def uses_structure(self) -> bool:
        """Whether any split reads a structure feature (the frame's wall search is needed)."""
        first = GEOMETRY_FEATURES.index(STRUCTURE_FEATURES[0])
        return bool(((self.children_left >= 0) & (self.feature >= first)).any())

    def pixel_features(self, features: Features) -> np.ndarray:
        """(H, W, F) float32 inputs of the trees for a frame's features (gravity estimated)."""
        x, _ = frame_features(features.lab, features.points, features.normals,
                              features.valid, self.settings["context_fraction"],
                              self.settings["camera_height_m"], structure=self.uses_structure,
                              max_walls=self.settings["max_walls"])
        return x

    def probabilities(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 class probabilities of a frame (0 on invalid pixels)."""
        return forest_probabilities(self, self.pixel_features(features), features.valid)

    def unaries(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 unaries ``-w log max(p, p_min)`` (0 on invalid pixels)."""
        p = self.probabilities(features)
        u = -np.float32(self.settings["unary_weight"]) * np.log(
            np.maximum(p, np.float32(self.settings["min_probability"])))
        u[~features.valid] = 0.0
        return u

    def refit(self, features: Features, labels: np.ndarray) -> ForestModel:
        """A trained model is kept fixed: itself."""
        return self

    def meta(self) -> dict[str, Any]:
        """The ``meta`` JSON of the model file (see the module docstring)."""
        return {"format": FOREST_FORMAT, "version": self.version,
                "features": list(self.feature_names),
                "classes": [{"id": int(i), "name": n} for i, n in zip(self.ids, self.names)],
                "settings": dict(self.settings), **self.extra}


def check_prior_settings(weight: Any, cap: Any, what: str = "") -> None:
    """Check a structure prior's weight and cap (:class:`ForestPrior`).

    Parameters
    ----------
    weight : float or None
        w, 0..100; None: not a structure prior (then ``cap`` must be None too).
    cap : float or None
        Nats, 0 < cap <= 1000; None: no cap.
    what : str
        Prefix of the error message (``"forest model "``, ...).

    Raises
    ------
    InputError
        Saying what was given and what is expected.
    """
    def number(v: Any) -> bool:
        return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)

    if weight is not None and not (number(weight) and 0 <= weight <= 100):
        raise InputError(f"{what}structure_prior_weight is {weight!r}; expected null (not a "
                         "structure prior) or 0 <= w <= 100")
    if cap is not None and not (number(cap) and 0 < cap <= 1000):
        raise InputError(f"{what}structure_prior_cap is {cap!r}; expected null (no cap) or "
                         "0 < cap <= 1000 nats")
    if cap is not None and weight is None:
        raise InputError(f"{what}structure_prior_cap is {cap!r} without a "
                         "structure_prior_weight; a cap needs a weight")


class ForestPrior:
    """A label model's unaries plus a forest's weighted class log-probabilities.

    A product of experts: the unary of label k at pixel s is

        U(s, k) = min(U_base(s, k), min_j U_base(s, j) + cap) + w * -log max(p_c(k)(s), p_min)

    with ``U_base`` the base model's unary (the untrained structure mode's geometry and
    colour), ``c(k)`` the class id of label k and ``p_c`` the forest's probability of that
    class (:meth:`ForestModel.probabilities`): every ``wall-N`` label of the structure
    mode gets the forest's ``wall`` probability, so the labels keep the structure mode's
    wall split. A label whose class the forest does not know pays ``-w log p_min``. The
    base model's layout evidence is strong on walls and floor; the forest adds what NYU
    calls ``other`` that geometry cannot see (pictures and doors flush with a wall).
    The base model's unaries are energies with hard bounds (the structure mode's
    ``max_cost`` for a ceiling that does not face down, 40 nats above ``other`` on NYU's
    filled-in ceilings), not log-probabilities: ``cap`` (None: no cap) bounds by how much
    the base model may rule a label out, so that the forest can overrule it there.

    With ``keep_pictures``, the prior is not added on the pixels where the base model's
    picture rule (:func:`pcseg.structure.model.add_picture_evidence`: pictures, boards
    and doors flush with a wall) raised the wall labels' cost: there the base model has
    region-level evidence that the forest, which sees each pixel alone and learned from
    frames with few pictures, does not, and adding it would turn the pictures back into
    wall (NYU 0009: 1309 of the 1414 ``other`` pixels that w = 1 turns into wall).

    The forest is fixed; :meth:`refit` re-estimates the base model (the structure mode's
    colour Gaussians), so the rounds of :func:`pcseg.pipeline.label_frame` run as they do
    without the prior. Other attributes (``walls``, ``gravity``, ``structure_class``) are
    the base model's; its ``track`` and ``for_frame`` (a sequence's next frame) return
    the carried base model with the same prior.

    Parameters
    ----------
    base : LabelModel
        For example a :class:`pcseg.structure.StructureModel`.
    forest : ForestModel
        Its class ids name the base model's classes (``structure`` label kind for the
        structure mode: 1 floor, 2 ceiling, 3 wall, 4 other).
    weight : float
        w >= 0 (0: the base model alone); default the forest's
        :attr:`ForestModel.structure_prior_weight`.
    cap : float, optional
        Nats, > 0; default the forest's ``settings["structure_prior_cap"]`` (None: none).
    keep_pictures : bool, optional
        Default the forest's ``settings["structure_prior_keep_pictures"]`` (False when
        absent: files written before it). Only for a base model with the structure
        mode's ``gravity``, ``walls`` and ``params``; ignored for others.

    Raises
    ------
    InputError
        A weight outside 0..100, or a forest that shares no class id with the base model.
    """

    def __init__(self, base: Any, forest: ForestModel, weight: float | None = None,
                 cap: float | None | str = "model", keep_pictures: bool | None = None,
                 _cache: dict | None = None) -> None:
        weight = forest.structure_prior_weight if weight is None else weight
        if weight is None:
            raise InputError("prior weight is None and the forest stores none; expected "
                             "0 <= w <= 100 (a forest trained as a structure prior stores "
                             "its own)")
        cap = forest.settings.get("structure_prior_cap") if cap == "model" else cap
        check_prior_settings(weight, cap, "prior ")
        self.cap = None if cap is None else float(cap)
        if keep_pictures is None:
            keep_pictures = forest.settings.get("structure_prior_keep_pictures", False)
        self.keep_pictures = bool(keep_pictures)
        ids = [int(i) for i in base.ids]
        if not set(ids) & set(forest.ids):
            raise InputError(f"forest classes {forest.ids} ({forest.names}) share no id with "
                             f"the labels {ids} ({list(base.names)}); expected a forest of "
                             "the same label kind (structure: 1 floor, 2 ceiling, 3 wall, "
                             "4 other)")
        self.base = base
        self.forest = forest
        self.weight = float(weight)
        # -1: the forest lacks the class (its probability is 0, so p_min)
        self._columns = np.array([forest.ids.index(i) if i in forest.ids else -1 for i in ids],
                                 np.int64)
        self._cache = {} if _cache is None else _cache

    def __getattr__(self, name: str) -> Any:
        if name == "base":  # not yet set (during construction or unpickling)
            raise AttributeError(name)
        attr = getattr(self.base, name)
        if name in ("track", "for_frame"):
            # A sequence carries the base model to the next frame: the prior goes along
            # (with a new cache, for the new frame's features).
            def carried(*args: Any, **kwargs: Any) -> ForestPrior:
                return ForestPrior(attr(*args, **kwargs), self.forest, self.weight, self.cap,
                                   self.keep_pictures)
            return carried
        return attr

    @property
    def n_labels(self) -> int:
        return self.base.n_labels

    @property
    def names(self) -> list[str]:
        return self.base.names

    @property
    def ids(self) -> list[int]:
        return self.base.ids

    @property
    def supervised(self) -> bool:
        return self.base.supervised

    def prior_costs(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 ``-log max(p_c(k), p_min)`` per base label (0 on invalid
        pixels), unweighted; computed once per features object (the rounds and the
        weights of one frame share it)."""
        hit = self._cache.get("prior")
        if hit is not None and hit[0] is features:
            return hit[1]
        p = self.forest.probabilities(features)
        p_min = np.float32(self.forest.settings["min_probability"])
        # One more column of 0 probability for the classes the forest lacks.
        p = np.concatenate([p, np.zeros(p.shape[:2] + (1,), np.float32)], axis=2)
        cost = -np.log(np.maximum(p[..., self._columns], p_min))
        cost[~features.valid] = 0.0
        self._cache["prior"] = (features, cost)
        return cost

    def picture_mask(self, features: Features) -> np.ndarray | None:
        """(H, W) bool: the pixels where the base model's picture rule raises the wall
        labels' cost, or None (no such pixel, or a base model without the rule); once
        per features object.

        On the frame the base model was fitted to, the mask its fit kept; on another (a
        sequence's tracked frame), the base model's geometric costs are computed again
        and the rule applied to them (the same functions its fit calls), so the mask
        follows the rule as it is."""
        hit = self._cache.get("pictures")
        if hit is not None and hit[0] is features:
            return hit[1]
        mask = None
        base = self.base
        # The frame the base model was fitted to: its fit kept the rule's pixels.
        fitted = getattr(base, "_cache", {}).get("pictures")
        if fitted is not None and fitted[0] is features:
            mask = fitted[1]
        elif all(hasattr(base, a) for a in ("gravity", "walls", "params")) and base.walls:
            from pcseg.structure.model import geometric_labeling
            mask = geometric_labeling(features, base.gravity, base.walls, base.params)[2]
        self._cache["pictures"] = (features, mask)
        return mask

    def with_weight(self, weight: float, cap: float | None | str = "same",
                    keep_pictures: bool | None = None) -> ForestPrior:
        """The same prior at another weight (and cap, picture handling; sharing the
        forest's per-frame costs)."""
        return ForestPrior(self.base, self.forest, weight, self.cap if cap == "same" else cap,
                           self.keep_pictures if keep_pictures is None else keep_pictures,
                           self._cache)

    def unaries(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 unaries ``U_base + w * prior_costs``."""
        return self.unaries_and_argmin(features)[0]

    def unaries_and_argmin(self, features: Features) -> tuple[np.ndarray, np.ndarray]:
        """The unaries and their per-pixel argmin ((H, W) int32, -1 where invalid)."""
        if hasattr(self.base, "unaries_and_argmin"):
            u = self.base.unaries_and_argmin(features)[0]
        else:
            u = self.base.unaries(features)
        if self.cap is not None:
            u = np.minimum(u, u.min(axis=2, keepdims=True) + np.float32(self.cap))
        if self.weight > 0:
            prior = np.float32(self.weight) * self.prior_costs(features)
            mask = self.picture_mask(features) if self.keep_pictures else None
            if mask is not None:
                prior = np.where(mask[..., None], np.float32(0), prior)
            u = u + prior
        best = np.where(features.valid, u.argmin(axis=2), -1).astype(np.int32)
        return u, best

    def refit(self, features: Features, labels: np.ndarray) -> ForestPrior:
        """The base model re-estimated from a labeling; the forest and weight kept."""
        return ForestPrior(self.base.refit(features, labels), self.forest, self.weight,
                           self.cap, self.keep_pictures, self._cache)


def _check_arrays(m: ForestModel, where: str) -> None:
    """Coerce and validate the tree arrays (shapes, bounds, child order, finite values)."""
    tn = np.asarray(m.tree_nodes)
    if tn.ndim != 1 or not 1 <= len(tn) <= MAX_TREES or not np.issubdtype(tn.dtype, np.integer):
        raise InputError(f"{where} has tree_nodes of shape {tn.shape}, dtype {tn.dtype}; "
                         f"expected 1..{MAX_TREES} integer node counts")
    if (tn < 1).any() or tn.sum() > MAX_NODES:
        raise InputError(f"{where} has {int(tn.sum())} nodes in {len(tn)} trees (smallest "
                         f"{int(tn.min())}); expected at least 1 per tree, {MAX_NODES} in all")
    n = int(tn.sum())
    value = np.asarray(m.value)
    if value.ndim != 2 or value.shape[0] != n or not 1 <= value.shape[1] <= MAX_CLASSES:
        raise InputError(f"{where} has value of shape {value.shape}; expected ({n}, K) with "
                         f"1 <= K <= {MAX_CLASSES}")
    for name in ("children_left", "children_right", "feature", "threshold"):
        arr = np.asarray(getattr(m, name))
        if arr.shape != (n,):
            raise InputError(f"{where} has {name} of shape {arr.shape}; expected ({n},)")
        if name != "threshold" and not np.issubdtype(arr.dtype, np.integer):
            raise InputError(f"{where} has {name} of dtype {arr.dtype}; expected integers")
    m.tree_nodes = tn.astype(np.int64)
    m.children_left = np.asarray(m.children_left).astype(np.int32)
    m.children_right = np.asarray(m.children_right).astype(np.int32)
    m.feature = np.asarray(m.feature).astype(np.int32)
    m.threshold = np.asarray(m.threshold, dtype=np.float64)
    value = value.astype(np.float32)
    if not (np.isfinite(value).all() and np.isfinite(m.threshold).all()):
        raise InputError(f"{where} has non-finite thresholds or values")
    if (value < 0).any():
        raise InputError(f"{where} has negative class fractions")
    local = np.arange(n) - np.repeat(np.concatenate([[0], np.cumsum(tn)[:-1]]), tn)
    size = np.repeat(tn, tn)
    left, right = m.children_left, m.children_right
    leaf = left < 0
    if ((right < 0) != leaf).any():
        raise InputError(f"{where} has nodes with one child; expected 0 or 2")
    # Children after their parent and inside their tree: every traversal ends at a leaf.
    bad = ~leaf & ((left <= local) | (right <= local) | (left >= size) | (right >= size))
    if bad.any():
        raise InputError(f"{where} has {int(bad.sum())} child indices outside their tree or "
                         "not after their parent")
    n_features = len(m.feature_names)
    if (~leaf & ((m.feature < 0) | (m.feature >= n_features))).any():
        raise InputError(f"{where} splits on features outside 0..{n_features - 1}")
    total = value.sum(axis=1, keepdims=True)
    if (total[leaf] <= 0).any():
        raise InputError(f"{where} has leaves without any class fraction")
    # Rows that already sum to 1 are kept as they are, so that a saved and reloaded model
    # has bit-identical fractions (dividing by a float32 sum of 1 +- 1 ulp changes them).
    off = np.abs(total - 1.0) > 1e-5
    m.value = np.where(off, value / np.maximum(total, 1e-12), value).astype(np.float32)


@kernel
def _forest_kernel(xs, nodes, threshold, value, roots, out):
    """Mean over trees of the leaf class fractions of each row of ``xs`` (N, F).

    Blocks of pixels pass through one tree at a time, so that the tree's nodes stay in
    cache (a pixel walking all trees in turn would touch the whole forest per pixel)."""
    n_px = xs.shape[0]
    k = value.shape[1]
    inv = np.float32(1.0 / roots.shape[0])
    block = 512
    for b0 in range(0, n_px, block):
        b1 = min(b0 + block, n_px)
        for i in range(b0, b1):
            for j in range(k):
                out[i, j] = 0.0
        for t in range(roots.shape[0]):
            root = roots[t]
            for i in range(b0, b1):
                n = root
                while nodes[n, 0] >= 0:
                    if xs[i, nodes[n, 2]] <= threshold[n]:
                        n = nodes[n, 0]
                    else:
                        n = nodes[n, 1]
                for j in range(k):
                    out[i, j] += value[n, j]
        for i in range(b0, b1):
            for j in range(k):
                out[i, j] *= inv


def _probabilities_numba(model: ForestModel, x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    xs = np.ascontiguousarray(np.asarray(x, dtype=np.float32)[valid])
    acc = np.empty((len(xs), model.n_labels), dtype=np.float32)
    _forest_kernel(xs, model._nodes, model._threshold32, model.value, model._roots, acc)
    out = np.zeros(valid.shape + (model.n_labels,), dtype=np.float32)
    out[valid] = acc
    return out


@dispatch(_probabilities_numba)
def forest_probabilities(model: ForestModel, x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Class probabilities: the mean over trees of the class fractions of each pixel's leaf.

    Parameters
    ----------
    model : ForestModel
    x : (H, W, F) float32
        The trees' inputs (:meth:`ForestModel.pixel_features`).
    valid : (H, W) bool

    Returns
    -------
    (H, W, K) float32
        0 on invalid pixels; equal to scikit-learn's ``predict_proba`` of the fitted forest.
    """
    xs = np.asarray(x, dtype=np.float32)[valid]
    acc = np.zeros((len(xs), model.n_labels), dtype=np.float64)
    rows = np.arange(len(xs))
    for root in model._roots:
        node = np.full(len(xs), root, dtype=np.int64)
        inner = model._left[node] >= 0
        while inner.any():
            nd = node[inner]
            go_left = xs[rows[inner], model.feature[nd]] <= model.threshold[nd]
            node[inner] = np.where(go_left, model._left[nd], model._right[nd])
            inner = model._left[node] >= 0
        acc += model.value[node]
    out = np.zeros(valid.shape + (model.n_labels,), dtype=np.float32)
    out[valid] = (acc / len(model._roots)).astype(np.float32)
    return out


def save_forest(path: str | PathLike, model: ForestModel) -> None:
    """Write a model file (``.npz`` of the tree arrays and the ``meta`` JSON) atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(model.meta())),
                        **{name: getattr(model, name) for name in _ARRAYS})
    write_bytes(path, buf.getvalue())


def is_forest_file(path: str | PathLike) -> bool:
    """Whether ``path`` is a zip archive (a forest model file) rather than JSON."""
    try:
        with open(path, "rb") as f:
            return f.read(4) == _ZIP_MAGIC
    except OSError:
        return False


def load_forest(path: str | PathLike) -> ForestModel:
    """Read and validate a forest model file, without pickle.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ForestModel

    Raises
    ------
    InputError
        For a missing or corrupt file, another format or version, or arrays outside the
        bounds (:data:`MAX_TREES`, :data:`MAX_NODES`, :data:`MAX_CLASSES`, finite values).
    """
    path = Path(path)
    where = f"model file {str(path)!r}"
    if not path.is_file():
        raise InputError(f"{where} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            size = sum(i.file_size for i in z.infolist())
        if size > _MAX_UNCOMPRESSED_BYTES:
            raise InputError(f"{where} unpacks to {size / 1e6:.0f} MB; expected at most "
                             f"{_MAX_UNCOMPRESSED_BYTES / 1e6:.0f} MB")
        with np.load(path, allow_pickle=False) as npz:
            missing = [k for k in ("meta", *_ARRAYS) if k not in npz.files]
            if missing:
                raise InputError(f"{where} lacks {', '.join(missing)}; expected a "
                                 f"{FOREST_FORMAT} archive")
            meta = json.loads(str(npz["meta"]))
            arrays = {k: npz[k] for k in _ARRAYS}
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{where} is not a readable forest model ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FOREST_FORMAT:
        raise InputError(f"{where} is not a pcseg forest model (expected \"format\": "
                         f"\"{FOREST_FORMAT}\")")
    version = meta.get("version")
    if isinstance(version, bool) or version not in FEATURE_SETS:
        raise InputError(f"{where} has version {version!r}; this pcseg reads versions "
                         f"{', '.join(map(str, FEATURE_SETS))}")
    features = meta.get("features")
    if features is None or not isinstance(features, list) or \
            tuple(features) != FEATURE_SETS[version]:
        raise InputError(f"{where} (version {version}) has features {features!r}; "
                         f"expected {list(FEATURE_SETS[version])}")
    classes = meta.get("classes")
    if not isinstance(classes, list) or not all(isinstance(c, dict) for c in classes):
        raise InputError(f"{where} has no class list; expected [{{\"id\", \"name\"}}, ...]")
    try:
        ids = [int(c["id"]) for c in classes]
        names = [str(c.get("name", f"class {c['id']}")) for c in classes]
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: every class needs an integer \"id\"") from None
    settings = meta.get("settings", {})
    if not isinstance(settings, dict):
        raise InputError(f"{where} has settings {settings!r}; expected an object")
    extra = {k: v for k, v in meta.items()
             if k not in ("format", "version", "features", "classes", "settings")}
    try:
        return ForestModel(**arrays, names=names, ids=ids,
                           feature_names=tuple(features), settings=settings,
                           extra=extra)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def load_label_model(path: str | PathLike) -> ForestModel | ClassModel:
    """Read a model file of either kind: a forest (``.npz``) or Gaussian classes (JSON).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ForestModel or pcseg.crf.models.ClassModel
    """
    if is_forest_file(path):
        return load_forest(path)
    from pcseg.crf.models import load_model
    return load_model(path)
