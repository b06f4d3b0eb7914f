"""Per-pixel features and edge regions (Hamedani & Harati 2014, section IV).

- Lab colour and camera-frame normals feed the Gaussian unaries.
- 8-neighbour LBP codes measure texture similarity between adjacent pixels (D_LBP).
- Edges: Canny on the colour image, and the normal-angle edge strength (mean of
  ``1 - cos`` of the angle to the 4 neighbours, in [0, 2]) thresholded by Otsu.
- Edge regions: connected components of the non-edge pixels; edge pixels then join the
  nearest region, so every valid pixel has a region id.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pcseg import kernels
from pcseg.errors import check_choice

EDGE_MODES = ("both", "color", "normal", "none")

# popcount of every byte, for Hamming distances between LBP codes.
POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


@dataclass
class Features:
    """Everything the energy needs from one frame.

    Attributes
    ----------
    lab : (H, W, 3) float32
        CIE Lab (L in [0, 100]).
    points : (H, W, 3) float32, metres
        Camera-frame points (0 where invalid).
    normals : (H, W, 3) float32
        Unit normals, camera frame.
    valid : (H, W) bool
    lbp : (H, W) uint8
        8-neighbour LBP codes of the grey image.
    normal_strength : (H, W) float32
        Normal-angle edge strength in [0, 2].
    edges : (H, W) bool
        Union of the selected edge maps.
    regions : (H, W) int32
        Edge-region id per pixel, -1 where invalid.
    """

    lab: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    lbp: np.ndarray
    normal_strength: np.ndarray
    edges: np.ndarray
    regions: np.ndarray

    @property
    def n_regions(self):
        return int(self.regions.max()) + 1 if self.regions.size else 0


def lab_color(color):
    """RGB uint8 -> CIE Lab float32.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB

    Returns
    -------
    lab : (H, W, 3) float32
        L in [0, 100], a and b roughly in [-127, 127].
    """
    # One pass into float32 (astype then / makes two (H, W, 3) temporaries; this is the
    # same float32 division), converted in place (Lab is per pixel): one (H, W, 3)
    # buffer instead of three.
    scaled = np.divide(color, np.float32(255.0), dtype=np.float32)
    return cv2.cvtColor(scaled, cv2.COLOR_RGB2Lab, dst=scaled)


def lbp_codes(gray):
    """8-neighbour local binary pattern codes.

    Bit ``i`` is set where the ``i``-th neighbour (clockwise from the top-left) is at least
    as bright as the centre. Border pixels compare against their replicated edge.

    Parameters
    ----------
    gray : (H, W) uint8 or float

    Returns
    -------
    codes : (H, W) uint8
    """
    if kernels.AVAILABLE:
        gray = np.asarray(gray)
        # uint8 compares as it is; anything else as float32, like the numpy path.
        gray = np.ascontiguousarray(gray, dtype=np.uint8 if gray.dtype == np.uint8
                                    else np.float32)
        codes = np.empty(gray.shape, dtype=np.uint8)
        kernels.lbp_codes(gray, codes)
        return codes
    g = np.pad(np.asarray(gray, dtype=np.float32), 1, mode="edge")
    h, w = gray.shape
    centre = g[1:-1, 1:-1]
    codes = np.zeros((h, w), dtype=np.uint8)
    offsets = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
    for bit, (dy, dx) in enumerate(offsets):
        codes |= (g[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] >= centre).astype(np.uint8) << bit
    return codes


def lbp_distance(codes):
    """Normalised Hamming distance of adjacent pixels' LBP codes, D_LBP in [0, 1].

    Parameters
    ----------
    codes : (H, W) uint8

    Returns
    -------
    d_right : (H, W-1) float32
        Between (r, c) and (r, c+1).
    d_down : (H-1, W) float32
        Between (r, c) and (r+1, c).
    """
    d_right = POPCOUNT[codes[:, :-1] ^ codes[:, 1:]].astype(np.float32) / 8.0
    d_down = POPCOUNT[codes[:-1, :] ^ codes[1:, :]].astype(np.float32) / 8.0
    return d_right, d_down


def normal_edge_strength(normals, valid):
    """Mean ``1 - cos(angle)`` between a pixel's normal and its valid 4-neighbours' normals.

    Parameters
    ----------
    normals : (H, W, 3) float32, unit
    valid : (H, W) bool

    Returns
    -------
    strength : (H, W) float32
        In [0, 2]: 0 on a flat surface, 1 across a right-angle crease, 2 for opposite
        normals. 0 where the pixel or all its neighbours are invalid.
    """
    if kernels.AVAILABLE:
        out = np.empty(valid.shape, dtype=np.float32)
        kernels.normal_edge_strength(np.ascontiguousarray(normals, np.float32),
                                     np.ascontiguousarray(valid, dtype=bool), out)
        return out
    h, w = valid.shape
    total = np.zeros((h, w), dtype=np.float32)
    count = np.zeros((h, w), dtype=np.float32)
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(None, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        cos = np.einsum("hwc,hwc->hw", normals[a], normals[b])
        both = valid[a] & valid[b]
        d = np.where(both, 1.0 - cos, 0.0).astype(np.float32)
        total[a] += d
        total[b] += d
        count[a] += both
        count[b] += both
    return np.clip(total / np.maximum(count, 1.0), 0.0, 2.0)


def otsu_threshold(values):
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


def masked_otsu_threshold(values, mask):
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
    # The kernel reads float32 (the edge strength); other types take the numpy path.
    if kernels.AVAILABLE and values.dtype == np.float32:
        return float(kernels.otsu_valid(np.ascontiguousarray(values),
                                        np.ascontiguousarray(mask, dtype=bool)))
    return otsu_threshold(values[mask])


def median_u8(image):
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


def color_edges(color, low=None, high=None):
    """Canny edges of the colour image's grey level.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB
    low, high : float, optional
        Hysteresis thresholds; by default 0.66 and 1.33 times the median grey level
        (clipped to [10, 250]), a usual automatic choice.

    Returns
    -------
    edges : (H, W) bool
    """
    return _gray_edges(cv2.cvtColor(color, cv2.COLOR_RGB2GRAY), low, high)


def _gray_edges(gray, low=None, high=None):
    """:func:`color_edges` from the grey image, (H, W) uint8."""
    gray = cv2.GaussianBlur(gray, (5, 5), 1.0)
    med = median_u8(gray)
    low = float(np.clip(0.66 * med, 10, 250)) if low is None else low
    high = float(np.clip(1.33 * med, 20, 250)) if high is None else high
    return cv2.Canny(gray, low, high) > 0


def edge_regions(edges, valid):
    """Connected components of the non-edge valid pixels; edge pixels join the nearest one.

    Parameters
    ----------
    edges : (H, W) bool
    valid : (H, W) bool

    Returns
    -------
    regions : (H, W) int32
        Region ids 0..R-1 (by decreasing size), -1 where invalid.
    """
    valid = np.ascontiguousarray(valid, dtype=bool)
    inner = valid & ~np.asarray(edges, dtype=bool)
    # Views, not copies: a bool array is already 0/1 bytes.
    n, comp = cv2.connectedComponents(inner.view(np.uint8), connectivity=4, ltype=cv2.CV_32S)
    if n <= 1:
        return np.where(valid, 0, -1).astype(np.int32)
    # Edge pixels take the id of the nearest non-edge pixel (1-pixel-wide edge lines
    # would otherwise be regions of their own and cut every smoothing clique). With
    # DIST_LABEL_PIXEL every zero pixel of the source gets its own label, numbered in
    # raster order, and every other pixel the label of its nearest zero pixel.
    _, nearest = cv2.distanceTransformWithLabels((~inner).view(np.uint8), cv2.DIST_L2, 3,
                                                 labelType=cv2.DIST_LABEL_PIXEL)
    if kernels.AVAILABLE:
        regions = np.empty(valid.shape, dtype=np.int32)
        sizes = np.zeros(n - 1, dtype=np.int64)
        kernels.nearest_region(comp, nearest, valid, regions, sizes)
        order = np.argsort(-sizes, kind="stable")
        rank = np.empty(order.size, dtype=np.int32)
        rank[order] = np.arange(order.size, dtype=np.int32)
        kernels.remap_labels(regions, rank)
        return regions
    regions = (comp[inner] - 1)[nearest - 1]
    sizes = np.bincount(regions[valid], minlength=n - 1)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.where(valid, rank[regions], -1).astype(np.int32)


def compute_features(color, cloud, edge_mode="both"):
    """All features of one frame.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB
    cloud : pcseg.geometry.OrganizedCloud
    edge_mode : {"both", "color", "normal", "none"}
        Which edge maps bound the regions ("none": one region, the plain LBP-weighted Potts).

    Returns
    -------
    Features
    """
    check_choice("edge mode", edge_mode, EDGE_MODES)
    valid = cloud.valid
    lab = lab_color(color)
    gray = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY)
    strength = normal_edge_strength(cloud.normals, valid)
    edges = np.zeros(valid.shape, dtype=bool)
    if edge_mode in ("both", "normal"):
        edges |= valid & (strength > masked_otsu_threshold(strength, valid))
    if edge_mode in ("both", "color"):
        edges |= _gray_edges(gray)
    regions = edge_regions(edges, valid)
    return Features(lab, cloud.points, cloud.normals, valid, lbp_codes(gray), strength, edges, regions)
