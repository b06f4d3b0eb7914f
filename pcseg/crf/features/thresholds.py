"""Automatic thresholds of the edge maps: Otsu's threshold (of a set of values, or of an
image under a mask) and the median of a grey image.

The masked Otsu threshold has a numba kernel beside its numpy reference;
:mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

import cv2
import numpy as np

from pcseg.compiled import dispatch, kernel


def otsu_threshold(values: np.ndarray) -> float:
    """Otsu's threshold of a set of values (computed on a 256-bin histogram).

    Parameters
    ----------
    values : (N,) float

    Returns
    -------
    float
    """
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size == 0 or values.max() <= values.min():
        return float(values.max()) if values.size else 0.0
    lo, hi = values.min(), values.max()
    scaled = np.round((values - lo) / (hi - lo) * 255.0).astype(np.uint8)
    t, _ = cv2.threshold(scaled.reshape(1, -1), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return float(lo + t / 255.0 * (hi - lo))


@kernel
def _otsu_kernel(values, valid, lo, span, hist4, bins):
    """The bin of Otsu's threshold of ``values[valid]``, as :func:`otsu_threshold`
    computes it: the values rescaled to 0..255 by ``(v - lo) / span`` and rounded (half to
    even), then OpenCV's ``THRESH_OTSU`` arithmetic on their histogram.

    ``values`` (H, W) float32, finite where valid; ``valid`` (H, W) bool, some pixel valid;
    ``lo``, ``span`` the least valid value and the range (> 0), float64; ``hist4``
    (4, 257) int64 zeros and ``bins`` (W,) int64 scratch.

    Scratch comes from the caller and the kernel calls no numpy function and no
    ``min``/``max``: each of those is compiled separately on a first run, which
    cost more than the loops themselves (issue 14).
    """
    h, w = valid.shape
    # Bins first (vectorised; invalid pixels go to a spare bin 256), then the counts
    # into four interleaved histograms: most values share a few bins, and a single
    # histogram would chain every increment on the previous one.
    # Arrays are indexed, not taken a row at a time: a row view is lowered as an array
    # of its own (issue 14). hist4[0] ends up holding the histogram.
    for r in range(h):
        for c in range(w):
            b = np.rint(np.divide(np.float64(values[r, c]) - lo, span) * 255.0)
            bins[c] = np.int64(b) if valid[r, c] else 256
        for c in range(w):
            hist4[c & 3, bins[c]] += 1
    for i in range(256):
        hist4[0, i] += hist4[1, i] + hist4[2, i] + hist4[3, i]
    count = 0
    for i in range(256):
        count += hist4[0, i]
    # OpenCV's getThreshVal_Otsu_8u, operation for operation (ties keep the first bin).
    scale = np.divide(1.0, count)
    mu = 0.0
    for i in range(256):
        mu += i * np.float64(hist4[0, i])
    mu *= scale
    mu1 = 0.0
    q1 = 0.0
    max_sigma = 0.0
    max_val = 0.0
    flt_epsilon = 1.1920928955078125e-07
    for i in range(256):
        p_i = hist4[0, i] * scale
        mu1 *= q1
        q1 += p_i
        q2 = 1.0 - q1
        smaller, larger = (q1, q2) if q1 < q2 else (q2, q1)
        if smaller < flt_epsilon or larger > 1.0 - flt_epsilon:
            continue
        mu1 = np.divide(mu1 + i * p_i, q1)
        mu2 = np.divide(mu - q1 * mu1, q2)
        sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2)
        if sigma > max_sigma:
            max_sigma = sigma
            max_val = np.float64(i)
    return max_val


def _masked_otsu_threshold_numba(values: np.ndarray, mask: np.ndarray) -> float:
    values = np.asarray(values)
    # The kernel reads float32 (the edge strength); other types take the numpy path.
    if values.dtype != np.float32 or values.ndim != 2:
        return otsu_threshold(values[mask])
    values = np.ascontiguousarray(values)
    mask = np.ascontiguousarray(mask, dtype=bool)
    # OpenCV's masked min and max are exact and as fast as a compiled loop; with no
    # pixel masked they are both 0, which is also what an empty mask gives below.
    lo, hi, _, _ = cv2.minMaxLoc(values, mask.view(np.uint8))
    if hi <= lo:
        return float(hi)
    span = hi - lo
    top = _otsu_kernel(values, mask, lo, span, np.zeros((4, 257), np.int64),
                       np.empty(values.shape[1], np.int64))
    return float(lo + top / 255.0 * span)


@dispatch(_masked_otsu_threshold_numba)
def masked_otsu_threshold(values: np.ndarray, mask: np.ndarray) -> float:
    """``otsu_threshold(values[mask])``, without gathering the masked values.

    Parameters
    ----------
    values : (H, W) float
        Finite where masked.
    mask : (H, W) bool

    Returns
    -------
    float
    """
    values = np.asarray(values)
    return otsu_threshold(values[mask])


def median_u8(image: np.ndarray) -> float:
    """``np.median`` of a uint8 image, read off its histogram instead of sorting.

    Parameters
    ----------
    image : (H, W) uint8

    Returns
    -------
    float
        The middle value, or the mean of the two middle values for an even count.
    """
    n = image.size
    # calcHist counts in float32, exact below 2**24.
    if n == 0 or n >= 2 ** 24:
        return float(np.median(image))
    hist = cv2.calcHist([np.ascontiguousarray(image)], [0], None, [256], [0, 256])
    cum = np.cumsum(hist.ravel().astype(np.int64))
    # The k-th smallest (0-based) value is the first bin whose cumulative count exceeds k.
    low = int(np.searchsorted(cum, (n - 1) // 2, side="right"))
    high = int(np.searchsorted(cum, n // 2, side="right"))
    return (low + high) / 2.0
