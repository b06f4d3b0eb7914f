"""Class models: one diagonal Gaussian per label over colour and one over normals.

The unary of label k at pixel s (eq. 9 of the paper) is

    D(s, k) = sum_c [ log(sqrt(2 pi) sigma_kc) + (f_sc - mu_kc)^2 / (2 sigma_kc^2) ]
            + sum_c [ log(sqrt(2 pi) tau_kc)   + (n_sc - nu_kc)^2 / (2 tau_kc^2) ]

with f_s the Lab colour and n_s the unit normal (camera frame).

Calibration. Labeling uses ``U(s, k) = D(s, k) / T`` with the unary temperature ``T``
(:attr:`pcseg.pipeline.config.LabelConfig.unary_temperature`). ``D`` is the negative
log-likelihood of six feature channels with narrow Gaussians (std floored at 2 Lab units
and 0.03 per normal component), so a pixel's best two labels are typically tens of units
apart, while one Potts edge costs at most ``beta`` (0.5): at ``T = 1`` (the paper's scale)
the pairwise terms are about 0.3 % of the energy and the CRF barely smooths. Dividing by
``T`` is a tempered likelihood, ``p(f | k)^(1/T)``: it keeps every pixel's ranking of the
labels and brings the margins to the scale of a few Potts edges. ``T`` applies to these
Gaussian class models only (not to the structure model's geometric unaries), and the
inter-scale tie of the multi-scale solve keeps its untempered strength
(:meth:`pcseg.pipeline.config.LabelConfig.inter_scale_weight`); the default ``T`` was chosen
on validation data (:mod:`pcseg.evaluation.ablation.quality`).

Models are unsupervised (k-means on standardised features, re-estimated from each
labeling) or loaded from a JSON model file:

.. code-block:: json

    {"format": "pcseg-class-model", "version": 1,
     "features": {"color": "lab", "normal": "camera-unit"},
     "classes": [{"id": 5, "name": "floor",
                  "color_mean": [L, a, b], "color_std": [.., .., ..],
                  "normal_mean": [x, y, z], "normal_std": [.., .., ..]}, ...]}

``id`` is the class id written to outputs (for example the NYU class number), the
position in ``classes`` the label index used by the solver.

The unaries and the per-label moments have a numba kernel beside their numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.cluster.vq import kmeans2

from pcseg.atomic import write_text
from pcseg.cloud.vectors import masked_rows
from pcseg.compiled import dispatch, kernel
from pcseg.crf.model_checks import check_model_data
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.crf.features import Features

MODEL_FORMAT = "pcseg-class-model"
MODEL_VERSION = 1
FEATURES = {"color": "lab", "normal": "camera-unit"}
# Lower bounds of the standard deviations: a perfectly uniform segment (saturated
# white, an exactly planar wall) must not get a zero-width Gaussian.
MIN_COLOR_STD = 2.0
MIN_NORMAL_STD = 0.03
_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


@dataclass
class ClassModel:
    """Per-label Gaussians.

    Attributes
    ----------
    color_mean, color_std : (K, 3) float
        Lab mean and standard deviation per label.
    normal_mean, normal_std : (K, 3) float
        Normal mean and standard deviation per label.
    names : list of str
    ids : list of int
        Class id of each label in outputs.
    supervised : bool
        True for a trained model (kept fixed while labeling), False for unsupervised
        segments (re-estimated from each labeling).
    """

    color_mean: np.ndarray
    color_std: np.ndarray
    normal_mean: np.ndarray
    normal_std: np.ndarray
    names: list = field(default_factory=list)
    ids: list = field(default_factory=list)
    supervised: bool = False

    def __post_init__(self) -> None:
        k = len(self.color_mean)
        for name in ("color_mean", "color_std", "normal_mean", "normal_std"):
            arr = np.asarray(getattr(self, name), dtype=np.float64)
            if arr.shape != (k, 3):
                raise InputError(f"class model {name} has shape {arr.shape}; expected ({k}, 3)")
            if not np.isfinite(arr).all():
                raise InputError(f"class model {name} has non-finite values")
            setattr(self, name, arr)
        if k < 1:
            raise InputError("class model has no classes; expected at least 1")
        if (self.color_std <= 0).any() or (self.normal_std <= 0).any():
            raise InputError("class model standard deviations must be positive")
        self.names = list(self.names) or [f"segment {i}" for i in range(k)]
        self.ids = [int(i) for i in self.ids] if len(self.ids) else list(range(k))
        if len(self.names) != k or len(self.ids) != k:
            raise InputError(f"class model has {k} classes but {len(self.names)} names and "
                             f"{len(self.ids)} ids")

    @property
    def n_labels(self) -> int:
        """Number of labels K."""
        return len(self.color_mean)

    def unaries(self, features: Features, temperature: float = 1.0) -> np.ndarray:
        """(H, W, K) float32 unaries of a frame's :class:`pcseg.crf.features.Features`,
        divided by the unary ``temperature`` (see the module docstring)."""
        return unaries(self, features.lab, features.normals, features.valid,
                       temperature=temperature)

    def unaries_and_argmin(self, features: Features,
                           temperature: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """The unaries (divided by ``temperature``) and their per-pixel argmin ((H, W)
        int32, -1 where invalid), which the unary kernel finds on the way (see
        :attr:`pcseg.crf.energy.EnergyTerms.best`)."""
        best = np.empty(features.valid.shape, np.int32)
        return unaries(self, features.lab, features.normals, features.valid, best,
                       temperature), best

    def refit(self, features: Features, labels: np.ndarray) -> ClassModel:
        """The model re-estimated from a labeling (unsupervised rounds, sequences)."""
        return fit(features.lab, features.normals, labels, self.n_labels, previous=self)

    def to_json(self) -> dict:
        """The model file contents (see the module docstring)."""
        classes = [{"id": int(self.ids[k]), "name": self.names[k],
                    "color_mean": self.color_mean[k].tolist(),
                    "color_std": self.color_std[k].tolist(),
                    "normal_mean": self.normal_mean[k].tolist(),
                    "normal_std": self.normal_std[k].tolist()} for k in range(self.n_labels)]
        return {"format": MODEL_FORMAT, "version": MODEL_VERSION, "features": dict(FEATURES),
                "classes": classes}


def _gaussian_constants(std: np.ndarray,
                        temperature: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """1 / (2 sigma^2) per channel and the log-normaliser per label, float32, both divided
    by ``temperature`` (so the kernel's tempered unaries cost nothing extra)."""
    inv = (1.0 / (2.0 * std ** 2 * temperature)).astype(np.float32)
    const = ((np.log(std).sum(axis=1) + std.shape[1] * _LOG_SQRT_2PI)
             / temperature).astype(np.float32)
    return inv, const


def check_temperature(temperature: float) -> float:
    """The unary temperature as a float; :class:`InputError` unless finite and > 0."""
    t = float(temperature)
    if not (math.isfinite(t) and t > 0):
        raise InputError(f"unary temperature is {temperature}; expected a finite number > 0")
    return t


def gaussian_cost(x: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Sum over channels of the negative Gaussian log-likelihood, per label.

    ``sum_c log(sqrt(2 pi) std_kc) + (x_sc - mean_kc)^2 / (2 std_kc^2)``

    Parameters
    ----------
    x : (H, W, C) float32
    mean, std : (K, C) float

    Returns
    -------
    (H, W, K) float32
    """
    h, w, c = x.shape
    k = mean.shape[0]
    inv, const = _gaussian_constants(std)
    out = np.empty((h, w, k), dtype=np.float32)
    for j in range(k):
        d = x - mean[j].astype(np.float32)
        out[:, :, j] = (d * d) @ inv[j] + const[j]
    return out


# LLVM level 3: about twice as fast as at KERNEL_OPT (1) for 0.1 s more of a first run's
# compile (7-Scenes frames, issue 14).
@kernel(opt=3)
def _gaussian_unaries_kernel(x, y, valid, mean, inv2var, const, out, best, z, row, least):
    """``out[s, k] = sum_c (z_sc - mean_kc)^2 * inv2var_kc + const_k`` on valid pixels,
    with z the 6 channels of x (H, W, 3) and y (H, W, 3); 0 elsewhere. ``out`` is the
    (H, W, K) result as its (H, W * K) view. ``best[s]`` receives the label of least unary
    (the first of equal ones; -1 on invalid pixels). Scratch ``z`` (6, W), ``row`` (K, W)
    and ``least`` (W,) float32."""
    h, w, _ = x.shape
    k = mean.shape[0]
    # Row by row through planar buffers: the loop over a row's pixels is then contiguous
    # and compiles to SIMD, which the interleaved (H, W, 3) layout prevents.
    for r in range(h):
        for q in range(w):
            z[0, q], z[1, q], z[2, q] = x[r, q, 0], x[r, q, 1], x[r, q, 2]
            z[3, q], z[4, q], z[5, q] = y[r, q, 0], y[r, q, 1], y[r, q, 2]
        for j in range(k):
            m0, m1, m2 = mean[j, 0], mean[j, 1], mean[j, 2]
            m3, m4, m5 = mean[j, 3], mean[j, 4], mean[j, 5]
            i0, i1, i2 = inv2var[j, 0], inv2var[j, 1], inv2var[j, 2]
            i3, i4, i5 = inv2var[j, 3], inv2var[j, 4], inv2var[j, 5]
            cj = const[j]
            # The running minimum over the labels along the row, in the same contiguous
            # loop: a per-pixel argmin over the (K, W) rows afterwards branches on every
            # label of every pixel and cost more than the unaries themselves.
            for q in range(w):
                d0, d1, d2 = z[0, q] - m0, z[1, q] - m1, z[2, q] - m2
                d3, d4, d5 = z[3, q] - m3, z[4, q] - m4, z[5, q] - m5
                v = (cj + d0 * d0 * i0 + d1 * d1 * i1 + d2 * d2 * i2 + d3 * d3 * i3
                     + d4 * d4 * i4 + d5 * d5 * i5)
                # Invalid pixels' unaries are 0: a select here, not a branch per pixel
                # and label when the row is copied out.
                row[j, q] = v if valid[r, q] else np.float32(0.0)
                if j == 0:
                    least[q] = v
                    best[r, q] = 0
                elif v < least[q]:
                    least[q] = v
                    best[r, q] = j
        # Interleaved into the output row label by label (a strided store, no branch),
        # rather than pixel by pixel with a short inner loop over the labels.
        for j in range(k):
            for q in range(w):
                out[r, q * k + j] = row[j, q]
        for q in range(w):
            if not valid[r, q]:
                best[r, q] = -1


def _unaries_numba(model: ClassModel, lab: np.ndarray, normals: np.ndarray,
                   valid: np.ndarray, best: np.ndarray | None = None,
                   temperature: float = 1.0) -> np.ndarray:
    h, w = valid.shape
    u = np.empty((h, w, model.n_labels), dtype=np.float32)
    std = np.concatenate([model.color_std, model.normal_std], axis=1)
    mean = np.concatenate([model.color_mean, model.normal_mean], axis=1)
    inv, const = _gaussian_constants(std, check_temperature(temperature))
    _gaussian_unaries_kernel(np.ascontiguousarray(lab, dtype=np.float32),
                             np.ascontiguousarray(normals, dtype=np.float32), valid,
                             mean.astype(np.float32), inv, const,
                             u.reshape(h, w * model.n_labels),
                             np.empty(valid.shape, np.int32) if best is None else best,
                             np.empty((6, valid.shape[1]), np.float32),
                             np.empty((model.n_labels, valid.shape[1]), np.float32),
                             np.empty(valid.shape[1], np.float32))
    return u


@dispatch(_unaries_numba)
def unaries(model: ClassModel, lab: np.ndarray, normals: np.ndarray, valid: np.ndarray,
            best: np.ndarray | None = None, temperature: float = 1.0) -> np.ndarray:
    """(D_color + D_normal) / T for every pixel and label (formulas in the module
    docstring).

    Parameters
    ----------
    model : ClassModel
    lab : (H, W, 3) float32
    normals : (H, W, 3) float32
    valid : (H, W) bool
    best : (H, W) int32, optional
        Receives the label of least unary (-1 on invalid pixels).
    temperature : float
        T > 0, the unary temperature (1: the plain negative log-likelihood).

    Returns
    -------
    (H, W, K) float32
        0 on invalid pixels.
    """
    t = check_temperature(temperature)
    u = gaussian_cost(lab, model.color_mean, model.color_std)
    u += gaussian_cost(normals, model.normal_mean, model.normal_std)
    if t != 1.0:
        u *= np.float32(1.0 / t)
    u[~valid] = 0.0
    if best is not None:
        best[...] = np.where(valid, u.argmin(axis=2), -1)
    return u


def _stack(lab: np.ndarray, normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    return np.concatenate([masked_rows(lab, valid), masked_rows(normals, valid)],
                          axis=1).astype(np.float64)


@kernel
def _label_moments_kernel(lab, normals, labels, counts, sums, sq):
    """Pixel count, sum and sum of squares of the 6 features (Lab, normal) per label.

    Labels come in long runs, so the sums of the current run's label are held in locals
    and written back when the label changes: each label's sums take the same additions
    in the same (raster) order as with one ``sums[k, d] += ...`` per pixel, bit for bit,
    without a load and a store per pixel and feature."""
    h, w = labels.shape
    n_labels = counts.shape[0]
    cur = -1
    n = 0
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    q0 = q1 = q2 = q3 = q4 = q5 = 0.0
    for r in range(h):
        for c in range(w):
            k = labels[r, c]
            if k < 0 or k >= n_labels:
                continue
            if k != cur:
                if cur >= 0:
                    counts[cur] = n
                    sums[cur, 0], sums[cur, 1], sums[cur, 2] = s0, s1, s2
                    sums[cur, 3], sums[cur, 4], sums[cur, 5] = s3, s4, s5
                    sq[cur, 0], sq[cur, 1], sq[cur, 2] = q0, q1, q2
                    sq[cur, 3], sq[cur, 4], sq[cur, 5] = q3, q4, q5
                cur = k
                n = counts[k]
                s0, s1, s2 = sums[k, 0], sums[k, 1], sums[k, 2]
                s3, s4, s5 = sums[k, 3], sums[k, 4], sums[k, 5]
                q0, q1, q2 = sq[k, 0], sq[k, 1], sq[k, 2]
                q3, q4, q5 = sq[k, 3], sq[k, 4], sq[k, 5]
            n += 1
            a0, a1, a2 = np.float64(lab[r, c, 0]), np.float64(lab[r, c, 1]), \
                np.float64(lab[r, c, 2])
            b0, b1, b2 = np.float64(normals[r, c, 0]), np.float64(normals[r, c, 1]), \
                np.float64(normals[r, c, 2])
            s0 += a0
            s1 += a1
            s2 += a2
            s3 += b0
            s4 += b1
            s5 += b2
            q0 += a0 * a0
            q1 += a1 * a1
            q2 += a2 * a2
            q3 += b0 * b0
            q4 += b1 * b1
            q5 += b2 * b2
    if cur >= 0:
        counts[cur] = n
        sums[cur, 0], sums[cur, 1], sums[cur, 2] = s0, s1, s2
        sums[cur, 3], sums[cur, 4], sums[cur, 5] = s3, s4, s5
        sq[cur, 0], sq[cur, 1], sq[cur, 2] = q0, q1, q2
        sq[cur, 3], sq[cur, 4], sq[cur, 5] = q3, q4, q5


def _moments_numba(lab: np.ndarray, normals: np.ndarray, labels: np.ndarray,
                   n_labels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    counts = np.zeros(n_labels, np.int64)
    sums, sq = np.zeros((n_labels, 6)), np.zeros((n_labels, 6))
    _label_moments_kernel(np.ascontiguousarray(lab, np.float32),
                          np.ascontiguousarray(normals, np.float32),
                          np.ascontiguousarray(labels, np.int32), counts, sums, sq)
    return counts, sums, sq


@dispatch(_moments_numba)
def _moments(lab: np.ndarray, normals: np.ndarray, labels: np.ndarray,
             n_labels: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-label pixel counts (K,), feature sums (K, 6) and sums of squares (K, 6)."""
    valid = (labels >= 0) & (labels < n_labels)
    x = _stack(lab, normals, valid)
    y = labels[valid]
    counts = np.bincount(y, minlength=n_labels)
    sums = np.stack([np.bincount(y, weights=x[:, c], minlength=n_labels) for c in range(6)], 1)
    sq = np.stack([np.bincount(y, weights=x[:, c] ** 2, minlength=n_labels) for c in range(6)], 1)
    return counts, sums, sq


def _pooled_moments(lab: np.ndarray, normals: np.ndarray,
                    mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Pixel count, mean (6,) and standard deviation (6,) of the (Lab, normal) features of
    the ``mask`` pixels, from the per-label moments kernel: no (N, 6) copy of the pixels
    (48 bytes a pixel in float64, the largest array of a big frame)."""
    counts, sums, sq = _moments(lab, normals, np.where(mask, np.int32(0), np.int32(-1)), 1)
    n = int(counts[0])
    mean = sums[0] / max(n, 1)
    return n, mean, np.sqrt(np.maximum(sq[0] / max(n, 1) - mean ** 2, 0.0))


def fit(lab: np.ndarray, normals: np.ndarray, labels: np.ndarray, n_labels: int,
        previous: ClassModel | None = None, names: list[str] | None = None,
        ids: list[int] | None = None) -> ClassModel:
    """Maximum-likelihood Gaussians of each label's pixels.

    Parameters
    ----------
    lab, normals : (H, W, 3) float32
    labels : (H, W) int
        -1 on pixels to leave out.
    n_labels : int
    previous : ClassModel, optional
        Labels with fewer than 10 pixels keep their previous parameters (otherwise they
        get the global statistics).

    Returns
    -------
    ClassModel
    """
    counts, sums, sq = _moments(lab, normals, labels, n_labels)
    n = np.maximum(counts, 1)[:, None]
    mean = sums / n
    std = np.sqrt(np.maximum(sq / n - mean ** 2, 0.0))
    small = counts < 10
    if small.any():
        if previous is not None:
            mean[small, :3] = previous.color_mean[small]
            std[small, :3] = previous.color_std[small]
            mean[small, 3:] = previous.normal_mean[small]
            std[small, 3:] = previous.normal_std[small]
        else:
            _, mean[small], std[small] = _pooled_moments(lab, normals, labels >= 0)
    std[:, :3] = np.maximum(std[:, :3], MIN_COLOR_STD)
    std[:, 3:] = np.maximum(std[:, 3:], MIN_NORMAL_STD)
    if previous is not None:
        names = names or previous.names
        ids = ids or previous.ids
    return ClassModel(mean[:, :3], std[:, :3], mean[:, 3:], std[:, 3:], names or [], ids or [],
                      supervised=previous is not None and previous.supervised)


def kmeans_init(lab: np.ndarray, normals: np.ndarray, valid: np.ndarray, n_labels: int,
                seed: int = 0, max_samples: int = 20000) -> tuple[ClassModel, np.ndarray]:
    """Unsupervised start: k-means on standardised (Lab, normal) features.

    Parameters
    ----------
    lab, normals : (H, W, 3) float32
    valid : (H, W) bool
    n_labels : int
    seed : int
    max_samples : int
        Pixels sampled for k-means (the Gaussians are then fitted on all pixels).

    Returns
    -------
    model : ClassModel
    labels : (H, W) int32
        Nearest-centre labels of every valid pixel, -1 elsewhere.
    """
    valid = np.asarray(valid, dtype=bool)
    # The features are never stacked into one (N, 6) float64 array (48 bytes a pixel, the
    # largest array of a 12 MP frame): the mean and deviation come from the moments
    # kernel, the sample is gathered by index and the nearest centres are found a block of
    # rows at a time, in raster order as before.
    n, mu, sd = _pooled_moments(lab, normals, valid)
    if n < n_labels:
        raise InputError(f"{n} valid pixels cannot make {n_labels} segments")
    sd = np.maximum(sd, 1e-6)
    rng = np.random.default_rng(seed)
    pick = rng.choice(n, size=min(max_samples, n), replace=False)
    where = np.flatnonzero(valid)[pick]
    sample = (np.concatenate([lab.reshape(-1, 3)[where], normals.reshape(-1, 3)[where]],
                             axis=1).astype(np.float64) - mu) / sd
    centres, _ = kmeans2(sample, n_labels, minit="++", seed=rng, iter=20)
    labels = np.full(valid.shape, -1, dtype=np.int32)
    # Blocks of about 16k pixels, one centre at a time (the (n, K, 6) differences of a
    # whole frame at once would be ~500 bytes a pixel); the same sums of six squares and
    # the first of equal distances, as argmin over the centres.
    step = max(1, (1 << 14) // max(valid.shape[1], 1))
    for r in range(0, valid.shape[0], step):
        m = valid[r:r + step]
        z = (_stack(lab[r:r + step], normals[r:r + step], m) - mu) / sd
        best = np.zeros(len(z), dtype=np.int32)
        least = ((z - centres[0]) ** 2).sum(axis=1)
        for j in range(1, n_labels):
            d = ((z - centres[j]) ** 2).sum(axis=1)
            closer = d < least
            best[closer] = j
            least = np.where(closer, d, least)
        labels[r:r + step][m] = best
    return fit(lab, normals, labels, n_labels), labels


def save_model(path: str | Path, model: ClassModel) -> None:
    """Write a model file atomically."""
    write_text(path, json.dumps(model.to_json(), indent=1) + "\n")


def load_model(path: str | Path, n_labels: int | None = None) -> ClassModel:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or Path
    n_labels : int, optional
        When given, the model must have exactly this many classes.

    Returns
    -------
    ClassModel
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"model file {str(path)!r} does not exist")
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise InputError(f"model file {str(path)!r} is not JSON: {exc}") from None
    where = f"model file {str(path)!r}"
    check_model_data(data, where)
    if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
        raise InputError(f"{where} is not a pcseg class model (expected \"format\": "
                         f"\"{MODEL_FORMAT}\")")
    if data.get("version") != MODEL_VERSION:
        raise InputError(f"{where} has version {data.get('version')!r}; this pcseg reads "
                         f"version {MODEL_VERSION}")
    if data.get("features") != FEATURES:
        raise InputError(f"{where} uses features {data.get('features')!r}; expected {FEATURES}")
    classes = data.get("classes")
    if not isinstance(classes, list) or not classes:
        raise InputError(f"{where} has no classes; expected a non-empty list")
    arrays = {}
    for key in ("color_mean", "color_std", "normal_mean", "normal_std"):
        try:
            arrays[key] = np.array([c[key] for c in classes], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{where}: every class needs a 3-element {key} ({exc})") from None
        if arrays[key].shape != (len(classes), 3):
            raise InputError(f"{where}: {key} has shape {arrays[key].shape}; "
                             f"expected ({len(classes)}, 3), one 3-vector per class")
    if n_labels is not None and len(classes) != n_labels:
        raise InputError(f"{where} has {len(classes)} classes but {n_labels} were asked for")
    names = [str(c.get("name", f"class {i}")) for i, c in enumerate(classes)]
    ids = [int(c.get("id", i)) for i, c in enumerate(classes)]
    return ClassModel(names=names, ids=ids, supervised=True, **arrays)
