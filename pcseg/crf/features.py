"""Per-pixel features and edge regions (Hamedani & Harati 2014, section IV).

- Lab colour and camera-frame normals feed the Gaussian unaries.
- 8-neighbour LBP codes measure texture similarity between adjacent pixels (D_LBP).
- Edges: Canny on the colour image, and the normal-angle edge strength (mean of
  ``1 - cos`` of the angle to the 4 neighbours, in [0, 2]) thresholded by Otsu.
- Edge regions: connected components of the non-edge pixels; edge pixels then join the
  nearest region, so every valid pixel has a region id.

LBP codes, the edge strength, the Otsu threshold over a mask and the region mapping have
a numba kernel beside their numpy reference; :mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from pcseg.compiled import dispatch, kernel
from pcseg.errors import check_choice

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud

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
    def n_regions(self) -> int:
        return int(self.regions.max()) + 1 if self.regions.size else 0


def lab_color(color: np.ndarray) -> np.ndarray:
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


@kernel
def _lbp_kernel(gray, out):
    """8-neighbour LBP codes of ``gray`` (H, W), bit i set where the i-th neighbour
    (clockwise from the top-left) is >= the centre, borders against their replicated
    edge; ``out`` (H, W) uint8."""
    h, w = gray.shape
    one, two, three, four = np.uint8(1), np.uint8(2), np.uint8(3), np.uint8(4)
    five, six, seven = np.uint8(5), np.uint8(6), np.uint8(7)
    for r in range(h):
        up, mid, down = gray[max(r - 1, 0)], gray[r], gray[min(r + 1, h - 1)]
        o = out[r]
        for c in (0, w - 1):
            cm, cp = max(c - 1, 0), min(c + 1, w - 1)
            g = mid[c]
            o[c] = (np.uint8(up[cm] >= g) | (np.uint8(up[c] >= g) << one)
                    | (np.uint8(up[cp] >= g) << two) | (np.uint8(mid[cp] >= g) << three)
                    | (np.uint8(down[cp] >= g) << four) | (np.uint8(down[c] >= g) << five)
                    | (np.uint8(down[cm] >= g) << six) | (np.uint8(mid[cm] >= g) << seven))
        # Interior columns through shifted views: no clamping, so the loop vectorises.
        ul, uc, ur = up[:w - 2], up[1:w - 1], up[2:]
        ml, mc, mr = mid[:w - 2], mid[1:w - 1], mid[2:]
        dl, dc, dr = down[:w - 2], down[1:w - 1], down[2:]
        oc = o[1:w - 1]
        for c in range(w - 2):
            g = mc[c]
            oc[c] = (np.uint8(ul[c] >= g) | (np.uint8(uc[c] >= g) << one)
                     | (np.uint8(ur[c] >= g) << two) | (np.uint8(mr[c] >= g) << three)
                     | (np.uint8(dr[c] >= g) << four) | (np.uint8(dc[c] >= g) << five)
                     | (np.uint8(dl[c] >= g) << six) | (np.uint8(ml[c] >= g) << seven))


def _lbp_codes_numba(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    # uint8 compares as it is; anything else as float32, like the numpy path.
    gray = np.ascontiguousarray(gray, dtype=np.uint8 if gray.dtype == np.uint8
                                else np.float32)
    codes = np.empty(gray.shape, dtype=np.uint8)
    _lbp_kernel(gray, codes)
    return codes


@dispatch(_lbp_codes_numba)
def lbp_codes(gray: np.ndarray) -> np.ndarray:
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
    g = np.pad(np.asarray(gray, dtype=np.float32), 1, mode="edge")
    h, w = gray.shape
    centre = g[1:-1, 1:-1]
    codes = np.zeros((h, w), dtype=np.uint8)
    offsets = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
    for bit, (dy, dx) in enumerate(offsets):
        codes |= (g[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] >= centre).astype(np.uint8) << bit
    return codes


def lbp_distance(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


@kernel
def _edge_strength_kernel(normals, valid, out):
    """Mean ``1 - n_s . n_q`` over the valid 4-neighbours q of each valid pixel s.

    ``normals`` is (H, W, 3) float32 C-contiguous. Summed in float64 in the order left,
    right, up, down.
    """
    h, w, _ = normals.shape
    nf = normals.reshape(h, 3 * w)
    # Rows are split into x, y, z planes once (a strided load would be a gather in every
    # loop below). Each neighbour pair's term is computed once for both pixels (the
    # products commute, so it is bit-identical either way). A missing or invalid
    # neighbour adds +0.0 and no count, which leaves the sum bit-identical to skipping
    # it and keeps the loops free of branches, so that they vectorise.
    planes = np.empty((2, 3, w), dtype=np.float32)
    horiz = np.zeros(w + 1)
    horiz_n = np.zeros(w + 1)
    vert = np.zeros((2, w))
    vert_n = np.zeros((2, w))
    left, right, pair = horiz[:w], horiz[1:], horiz[1:w]
    left_n, right_n, pair_n = horiz_n[:w], horiz_n[1:], horiz_n[1:w]
    for r in range(h):
        # planes[r % 2] holds row r, the other one row r + 1.
        cur, below = planes[r % 2], planes[(r + 1) % 2]
        if r == 0:
            row = nf[0]
            for c in range(w):
                cur[0, c], cur[1, c], cur[2, c] = row[3 * c], row[3 * c + 1], row[3 * c + 2]
        if r < h - 1:
            row = nf[r + 1]
            for c in range(w):
                below[0, c], below[1, c], below[2, c] = (row[3 * c], row[3 * c + 1],
                                                         row[3 * c + 2])
        ax, ay, az = cur[0], cur[1], cur[2]
        bx, by, bz = cur[0][1:], cur[1][1:], cur[2][1:]
        va, vb = valid[r], valid[r][1:]
        for c in range(w - 1):
            ok = va[c] & vb[c]
            pair[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
            pair_n[c] = 1.0 if ok else 0.0
        # vert[r % 2] pairs row r with row r + 1; the other one, row r - 1 with row r.
        up, up_n = vert[(r + 1) % 2], vert_n[(r + 1) % 2]
        down, down_n = vert[r % 2], vert_n[r % 2]
        if r == 0:
            up[:] = 0.0
            up_n[:] = 0.0
        if r < h - 1:
            bx, by, bz = below[0], below[1], below[2]
            vb = valid[r + 1]
            for c in range(w):
                ok = va[c] & vb[c]
                down[c] = (1.0 - (ax[c] * bx[c] + ay[c] * by[c] + az[c] * bz[c])) if ok else 0.0
                down_n[c] = 1.0 if ok else 0.0
        else:
            down[:] = 0.0
            down_n[:] = 0.0
        o = out[r]
        for c in range(w):
            acc = left[c] + right[c] + up[c] + down[c]
            n = left_n[c] + right_n[c] + up_n[c] + down_n[c]
            # np.divide: `/` would add numba's zero-divisor branch. No neighbour: 0 / 1.
            mean = np.divide(acc, max(n, 1.0))
            # Clamped as min(max(mean, 0), 2) would, NaN included.
            mean = 0.0 if 0.0 > mean else mean
            o[c] = 2.0 if mean > 2.0 else mean


def _normal_edge_strength_numba(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    out = np.empty(valid.shape, dtype=np.float32)
    _edge_strength_kernel(np.ascontiguousarray(normals, np.float32),
                          np.ascontiguousarray(valid, dtype=bool), out)
    return out


@dispatch(_normal_edge_strength_numba)
def normal_edge_strength(normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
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
def _otsu_kernel(values, valid):
    """Otsu threshold of ``values[valid]``, as :func:`otsu_threshold`
    computes it: the values rescaled to 0..255 and rounded (half to even), then OpenCV's
    ``THRESH_OTSU`` arithmetic on their histogram.

    ``values`` (H, W) float32, finite where valid; ``valid`` (H, W) bool.
    """
    h, w = valid.shape
    # Min and max over integer keys that sort like the (finite) float32 values: integer
    # reductions vectorise, floating-point ones (NaN order) do not.
    bits = values.view(np.int32)
    sign_free = np.int32(0x7fffffff)
    top, bottom = np.int32(0x7fffffff), np.int32(-0x80000000)
    count = 0
    lo_key, hi_key = top, bottom
    for r in range(h):
        br, mr = bits[r], valid[r]
        for c in range(w):
            b = br[c]
            key = b ^ ((b >> 31) & sign_free)
            ok = mr[c]
            lo_key = min(lo_key, key if ok else top)
            hi_key = max(hi_key, key if ok else bottom)
            count += ok
    if count == 0:
        return 0.0
    # The key map is its own inverse.
    ends = np.array([lo_key, hi_key], dtype=np.int32)
    ends ^= (ends >> 31) & sign_free
    lo = np.float64(ends.view(np.float32)[0])
    hi = np.float64(ends.view(np.float32)[1])
    if hi <= lo:
        return hi
    span = hi - lo
    # Bins first (vectorised; invalid pixels go to a spare bin 256), then the counts
    # into four interleaved histograms: most values share a few bins, and a single
    # histogram would chain every increment on the previous one.
    hist4 = np.zeros((4, 257), dtype=np.int64)
    bins = np.empty(w, dtype=np.int64)
    for r in range(h):
        vr, mr = values[r], valid[r]
        for c in range(w):
            b = np.rint(np.divide(np.float64(vr[c]) - lo, span) * 255.0)
            bins[c] = np.int64(b) if mr[c] else 256
        for c in range(w):
            hist4[c & 3, bins[c]] += 1
    hist = hist4[0, :256] + hist4[1, :256] + hist4[2, :256] + hist4[3, :256]
    # OpenCV's getThreshVal_Otsu_8u, operation for operation (ties keep the first bin).
    scale = np.divide(1.0, count)
    mu = 0.0
    for i in range(256):
        mu += i * np.float64(hist[i])
    mu *= scale
    mu1 = 0.0
    q1 = 0.0
    max_sigma = 0.0
    max_val = 0.0
    flt_epsilon = 1.1920928955078125e-07
    for i in range(256):
        p_i = hist[i] * scale
        mu1 *= q1
        q1 += p_i
        q2 = 1.0 - q1
        if min(q1, q2) < flt_epsilon or max(q1, q2) > 1.0 - flt_epsilon:
            continue
        mu1 = np.divide(mu1 + i * p_i, q1)
        mu2 = np.divide(mu - q1 * mu1, q2)
        sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2)
        if sigma > max_sigma:
            max_sigma = sigma
            max_val = np.float64(i)
    return lo + max_val / 255.0 * span


def _masked_otsu_threshold_numba(values: np.ndarray, mask: np.ndarray) -> float:
    values = np.asarray(values)
    # The kernel reads float32 (the edge strength); other types take the numpy path.
    if values.dtype != np.float32:
        return otsu_threshold(values[mask])
    return float(_otsu_kernel(np.ascontiguousarray(values),
                              np.ascontiguousarray(mask, dtype=bool)))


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


def color_edges(color: np.ndarray, low: float | None = None,
                high: float | None = None) -> np.ndarray:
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


def _gray_edges(gray: np.ndarray, low: float | None = None,
                high: float | None = None) -> np.ndarray:
    """:func:`color_edges` from the grey image, (H, W) uint8."""
    gray = cv2.GaussianBlur(gray, (5, 5), 1.0)
    med = median_u8(gray)
    low = float(np.clip(0.66 * med, 10, 250)) if low is None else low
    high = float(np.clip(1.33 * med, 20, 250)) if high is None else high
    return cv2.Canny(gray, low, high) > 0


@kernel
def _nearest_region_kernel(comp, nearest, valid, out, sizes):
    """Region of every valid pixel from its nearest inner pixel, and region sizes.

    ``comp`` (H, W) int32: component ids (1..R) of the inner pixels, 0 elsewhere.
    ``nearest`` (H, W) int32: 1-based index, in raster order, of each pixel's nearest
    inner pixel (``cv2.distanceTransformWithLabels`` with ``DIST_LABEL_PIXEL`` on the
    non-inner mask). ``out`` (H, W) int32 receives ``comp - 1`` of that pixel, -1 where
    not valid; ``sizes`` (R,) int64 is incremented by the valid pixels of each region.
    """
    h, w = comp.shape
    # ids[k] = component of the k-th inner pixel. Written for every pixel and advanced
    # only past inner ones: no branch.
    ids = np.empty(h * w + 1, dtype=np.int32)
    k = 0
    for r in range(h):
        cr = comp[r]
        for c in range(w):
            ids[k] = cr[c] - 1
            k += cr[c] > 0
    if w == 0:
        return
    for r in range(h):
        nr, vr, o = nearest[r], valid[r], out[r]
        for c in range(w):
            o[c] = ids[nr[c] - 1] if vr[c] else -1
        # Sizes by runs: regions are contiguous, and one increment per pixel would chain
        # on the same counter.
        prev = o[0]
        run = 0
        for c in range(w):
            j = o[c]
            if j != prev:
                if prev >= 0:
                    sizes[prev] += run
                prev = j
                run = 0
            run += 1
        if prev >= 0:
            sizes[prev] += run


@kernel
def _remap_kernel(labels, table):
    """``labels = table[labels]`` in place where ``labels >= 0``; ``labels`` (H, W)."""
    h, w = labels.shape
    for r in range(h):
        lr = labels[r]
        for c in range(w):
            k = lr[c]
            lr[c] = table[k] if k >= 0 else k


def _nearest_regions_numba(comp: np.ndarray, inner: np.ndarray, nearest: np.ndarray,
                           valid: np.ndarray, n: int) -> np.ndarray:
    regions = np.empty(valid.shape, dtype=np.int32)
    sizes = np.zeros(n - 1, dtype=np.int64)
    _nearest_region_kernel(comp, nearest, valid, regions, sizes)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty(order.size, dtype=np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    _remap_kernel(regions, rank)
    return regions


@dispatch(_nearest_regions_numba)
def _nearest_regions(comp: np.ndarray, inner: np.ndarray, nearest: np.ndarray,
                     valid: np.ndarray, n: int) -> np.ndarray:
    """Every valid pixel's region from its nearest inner pixel, ids by decreasing size.

    ``comp`` (H, W) int32 holds the component ids 1..n-1 of the ``inner`` pixels (H, W)
    bool, ``nearest`` (H, W) int32 the 1-based raster index of each pixel's nearest
    inner pixel; returns (H, W) int32 region ids 0..n-2, -1 where not ``valid``.
    """
    regions = (comp[inner] - 1)[nearest - 1]
    sizes = np.bincount(regions[valid], minlength=n - 1)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.where(valid, rank[regions], -1).astype(np.int32)


def edge_regions(edges: np.ndarray, valid: np.ndarray) -> np.ndarray:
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
    return _nearest_regions(comp, inner, nearest, valid, n)


def compute_features(color: np.ndarray, cloud: OrganizedCloud,
                     edge_mode: str = "both") -> Features:
    """All features of one frame.

    Parameters
    ----------
    color : (H, W, 3) uint8, RGB
    cloud : pcseg.cloud.organized.OrganizedCloud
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
    return Features(lab, cloud.points, cloud.normals, valid, lbp_codes(gray), strength, edges,
                    regions)
