"""Wall directions of one frame and the wall planes along each.

Wall directions (:func:`find_walls`) are peaks of the azimuth of the horizontal normals,
weighted by the surface area each pixel covers (:func:`pixel_area_m2`), at least
``min_wall_separation_deg`` apart: walls at right angles, and opposite walls facing each
other, get separate labels. Walls are decided per plane, from the room's layout: along
each direction, planes are extracted by RANSAC; the reference wall is the outermost one
(the farthest with some area: the room's boundary), unless it is a recess in a nearer,
larger plane just in front of it (a window with its blinds, a niche: that plane is the
wall). Nearer planes that reach up to the ceiling (a soffit) or are cut off by the top of
the view with no floor behind them (a chimney breast, a wall jog) are walls too; parallel
planes in front that show their top edge (cupboard fronts, bookcases, a sofa back) are
left to "other". A reference plane with floor visible behind it is furniture standing in
the room and is dropped, and so is one that another direction's wall passes through (seen
on both sides of it: a wardrobe filling the view, with the wall it stands against beside
it).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.cloud.gravity import GravityEstimate, far_outliers
from pcseg.cloud.organized import cloud_arrays
from pcseg.cloud.planes import angle_deg, fit_plane
from pcseg.cloud.vectors import masked_rows, norms
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.crf.features import Features

log = logging.getLogger(__name__)


@dataclass
class Wall:
    """One wall direction and its planes.

    Attributes
    ----------
    name : str
        ``"wall-1"``, ``"wall-2"``, ...
    direction : (3,) float64
        Horizontal unit normal in camera coordinates, pointing into the room.
    planes : (P, 4) float64
        Wall planes ``(n, d)`` of this direction (``n . p + d = 0``, ``n`` into the room),
        fitted in this frame; empty when the direction is not seen in this frame.
    area_m2 : float
        Surface area of the direction's wall pixels in this frame.
    """

    name: str
    direction: np.ndarray
    planes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    area_m2: float = 0.0

    @property
    def seen(self) -> bool:
        """True when the direction has a plane in this frame."""
        return len(self.planes) > 0

    def to_json(self) -> dict[str, Any]:
        """Name, direction, planes and area as a JSON-ready dict."""
        return {"name": self.name, "direction": [float(v) for v in self.direction],
                "planes": [[float(v) for v in p] for p in self.planes],
                "area_m2": float(self.area_m2)}


# ---------------------------------------------------------------------------------------
# Geometry helpers


def _focal_inverse(points, valid):
    """1/fx and 1/fy from an organized cloud: x/z and y/z grow by 1/f per pixel."""
    # On a large frame every 4th row for 1/fx and every 4th column for 1/fy: the steps are
    # 1/f to float32 rounding (7-Scenes: the 1st to 99th percentile within 1e-4 of it), so
    # the median of a quarter of them is the same, at a quarter of the cost.
    step = 4 if valid.size >= 64_000 else 1
    fxi = _focal_inverse_rows(points[::step], valid[::step], 1)
    fyi = _focal_inverse_rows(points[:, ::step], valid[:, ::step], 0)
    if step > 1 and (fxi is None or fyi is None):
        fxi = _focal_inverse_rows(points, valid, 1)
        fyi = _focal_inverse_rows(points, valid, 0)
    if fxi is None or fyi is None:
        raise InputError("too few neighbouring valid pixels to measure the pixel size; "
                         "expected an organized cloud with valid neighbours")
    return fxi, fyi


def _focal_inverse_rows(points, valid, axis):
    """Median step of x/z along the rows (axis 1) or of y/z along the columns (axis 0),
    or None with fewer than 10 neighbouring valid pixels."""
    with np.errstate(divide="ignore", invalid="ignore"):
        q = points[..., 1 - axis] / np.where(valid, points[..., 2], np.nan)
    if axis == 1:
        d = (q[:, 1:] - q[:, :-1])[valid[:, 1:] & valid[:, :-1]]
    else:
        d = (q[1:] - q[:-1])[valid[1:] & valid[:-1]]
    return float(np.median(d)) if d.size >= 10 else None


def pixel_area_m2(points: np.ndarray, normals: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Surface area each pixel covers, ``z^3 / (fx fy |n . p|)`` (grazing angles clipped).

    Parameters
    ----------
    points, normals : (H, W, 3) float32
    valid : (H, W) bool

    Returns
    -------
    (H, W) float32
        Square metres, 0 where invalid.

    Raises
    ------
    InputError
        Too few neighbouring valid pixels to measure the pixel size.
    """
    fxi, fyi = _focal_inverse(points, valid)
    z = points[..., 2]
    r = norms(points)
    cos = np.abs(np.einsum("hwc,hwc->hw", normals, points)) / np.maximum(r, 1e-6)
    area = z ** 3 * abs(fxi * fyi) / np.maximum(r * np.maximum(cos, 0.2), 1e-9)
    return np.where(valid, area, 0.0).astype(np.float32)


def horizontal_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two horizontal unit vectors: the camera's forward axis levelled, and up x it.

    Parameters
    ----------
    up : (3,) float64
        Unit up vector, camera frame.

    Returns
    -------
    e1, e2 : (3,) float64
        Azimuths of horizontal directions are measured from ``e1`` towards ``e2``.
    """
    e1 = np.array([0.0, 0.0, 1.0]) - up[2] * up
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.array([1.0, 0.0, 0.0]) - up[0] * up
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def _shoulder(smooth, i, sep_bins, dip):
    """True when bin ``i`` of the circular histogram ``smooth`` is the flank of a stronger
    bin within ``sep_bins``: the histogram does not fall below ``dip`` times ``smooth[i]``
    anywhere between them. Two walls whose normals are separated by a valley (a wall at
    30 degrees to the next in a polygonal room) are two directions, however close the
    stronger one's flank comes."""
    n = len(smooth)
    for step in (1, -1):
        lowest = smooth[i]
        for k in range(1, sep_bins + 1):
            v = smooth[(i + step * k) % n]
            lowest = min(lowest, v)
            if v > smooth[i] and lowest >= dip * smooth[i]:
                return True
    return False


def _circular_peaks(angles_deg, weights, bin_deg=2.0, smooth_deg=4.0):
    """Weighted histogram of angles on the circle, Gaussian-smoothed, and its bin size."""
    n = int(round(360 / bin_deg))
    idx = (np.floor(angles_deg % 360 / bin_deg).astype(np.int64)) % n
    hist = np.bincount(idx, weights=weights, minlength=n)
    k = np.arange(-3 * int(smooth_deg / bin_deg + 1), 3 * int(smooth_deg / bin_deg + 1) + 1)
    kernel = np.exp(-0.5 * (k * bin_deg / smooth_deg) ** 2)
    padded = np.concatenate([hist[-len(k):], hist, hist[:len(k)]])
    smooth = np.convolve(padded, kernel / kernel.sum(), mode="same")[len(k):-len(k)]
    return smooth, bin_deg


# ---------------------------------------------------------------------------------------
# Wall directions and planes


def find_walls(features: Features | OrganizedCloud, gravity: GravityEstimate,
               max_walls: int = 4, min_wall_separation_deg: float = 25.0,
               max_tilt_deg: float = 15.0, min_support: float = 0.04,
               min_area_m2: float = 0.15, max_planes: int = 3,
               reference_share: float = 0.05, min_plane_share: float = 0.05,
               recess_max_m: float = 0.3, top_share: float = 0.04,
               top_min_share: float = 0.03, crossing_share: float = 0.05,
               furniture_top_m: float = 1.0, behind_min_area_m2: float = 0.05,
               peak_dip: float = 0.5) -> list[Wall]:
    """Wall directions and their planes in one frame.

    Parameters
    ----------
    features : pcseg.crf.features.Features
        (or anything with ``points``, ``normals``, ``valid``).
    gravity : pcseg.cloud.gravity.GravityEstimate
    max_walls : int
        At most this many directions (the best supported).
    min_wall_separation_deg : float
        Peaks of the normal azimuth closer than this are one direction.
    peak_dip : float
        A weaker peak within ``min_wall_separation_deg`` or so of a stronger one is a
        direction of its own when the histogram falls below this share of its height
        between them (a valley: two walls), else it is the stronger one's flank. 0
        treats every weaker peak near a stronger one as its flank (the behaviour
        before); 0.3-0.9 give the same walls on the synthetic design rooms.
    max_tilt_deg : float
        Normals within this of the horizontal plane are candidates.
    min_support : float
        Smallest direction, as a share of the area of all vertical surfaces.
    min_area_m2 : float
        Smallest direction (and wall plane), in square metres.
    behind_min_area_m2 : float
        Smallest plane, in square metres, that lies behind every plane of its direction
        of at least ``min_area_m2`` (and is then the reference, when it has
        ``reference_share``): what is seen past the side of a wardrobe or a cupboard
        front standing in the room is the wall it stands against or more of the room,
        however little of it shows (a strip beside the wardrobe, over its top). A small
        plane in front of a larger one stays out (a box, a drawer front). It also
        waives ``min_plane_share`` for such a plane; 1 (or any value above both
        thresholds) disables the rule. 0.05 m^2 is a strip 10 cm wide and 0.5 m high.
    max_planes : int
        Planes examined per direction (large ones: up to two more attempts look for a
        small plane behind them, ``behind_min_area_m2``).
    reference_share : float
        The reference (room boundary) plane of a direction is the farthest plane with at
        least this share of the area of the direction's best-supported plane: a window
        recess with its blinds or a niche behind the wall is smaller.
    min_plane_share : float
        Smallest plane considered, as a share of the direction's facing area.
    recess_max_m : float
        A reference plane at most this far behind a nearer plane of the direction with
        more area is a recess in that wall (a window with its blinds, a niche): the nearer
        plane is the wall. Window recesses are 10-30 cm deep; cupboards standing against
        a wall are deeper (30-60 cm).
    top_share, top_min_share : float
        A nearer plane of the direction at most ``recess_max_m`` in front of the
        reference, with no floor behind it and at least ``top_min_share`` of its points in
        the top ``top_share`` of the image rows is a wall too (a chimney breast or a wall
        jog cut off by the view); furniture shows its top edge, with the wall above it.
        1 disables the rule.
    crossing_share : float
        A reference plane that another direction's reference wall crosses (more than
        this share of that wall's area more than 15 cm behind the plane, and as much
        more than 15 cm in front of it) is the front of something standing in the room,
        not its boundary (a wardrobe filling the view, with the wall it stands against
        seen beside it), and its direction is dropped; a wall wholly behind it (a room
        seen through an opening) does not count. Real walls of the synthetic validation
        rooms show 0.00, furniture fronts 0.33 and more. 1 disables the rule.
    furniture_top_m : float
        A reference plane whose top edge is in view (fewer than ``top_min_share`` of its
        points in the top rows) and lower than this above the floor is the side or front
        of a low piece of furniture (a chest, a counter, a desk: 0.7-0.9 m), not a wall:
        a wall seen over its whole visible height goes on up. The lowest such real wall
        tops in the validation rooms and NYU frames are 1.24-1.33 m; 0 disables the rule.

    Returns
    -------
    list of Wall
        Named ``wall-1`` ... by decreasing area.
    """
    points, normals, valid = cloud_arrays(features)
    # Far outliers (invalid-depth sentinels read as depths) would weigh z^3 in the areas.
    valid = valid & ~far_outliers(points, valid)
    up = np.asarray(gravity.up, np.float64)
    area = pixel_area_m2(points, normals, valid)
    c = normals @ up.astype(np.float32)
    vertical = valid & (np.abs(c) < np.sin(np.radians(max_tilt_deg)))
    if vertical.sum() < 50:
        return []
    nv = masked_rows(normals, vertical).astype(np.float64)
    av = area[vertical].astype(np.float64)
    hv = nv - np.outer(nv @ up, up)
    hv /= norms(hv)[:, None]
    e1, e2 = horizontal_basis(up)
    az = np.degrees(np.arctan2(hv @ e2, hv @ e1)) % 360
    smooth, bin_deg = _circular_peaks(az, av)
    total = av.sum()
    pa = masked_rows(points, valid).astype(np.float64)
    na = masked_rows(normals, valid).astype(np.float64)
    aa = area[valid].astype(np.float64)
    # Which points are seen at the top edge of the image (a surface cut off by the view).
    top_rows = max(2, int(round(top_share * valid.shape[0])))
    at_top = np.zeros(valid.shape, bool)
    at_top[:top_rows] = True
    at_top = at_top[valid]
    ha = gravity.height_m(pa)
    floor_points = None
    if gravity.floor_plane is not None:
        on_floor = (np.abs(ha) < 0.05) & (na @ up > np.cos(np.radians(20.0)))
        floor_points = masked_rows(pa, on_floor)
    ceiling_h = None
    if gravity.ceiling_plane is not None:
        ceiling_h = float(gravity.height_m(-gravity.ceiling_plane[3] * gravity.ceiling_plane[:3]))
    walls = []
    taken = np.zeros(len(smooth), bool)
    n_bins = len(smooth)
    sep_bins = int(math.ceil(min_wall_separation_deg / bin_deg))
    while len(walls) < max_walls:
        s = np.where(taken, -1.0, smooth)
        i = int(np.argmax(s))
        if s[i] <= 0:
            break
        lo = np.arange(i - sep_bins, i + sep_bins + 1) % n_bins
        taken[lo] = True
        if _shoulder(smooth, i, sep_bins, peak_dip):
            continue  # the shoulder of a stronger direction, not a peak of its own
        centre = (i + 0.5) * bin_deg
        d_az = (az - centre + 180) % 360 - 180
        near = np.abs(d_az) < min(12.0, min_wall_separation_deg / 2)
        if av[near].sum() < max(min_support * total, min_area_m2):
            continue
        direction = (masked_rows(hv, near) * av[near, None]).sum(axis=0)
        direction -= (direction @ up) * up
        direction /= np.linalg.norm(direction)
        planes, plane_area = _wall_planes(pa, na, aa, ha, direction, up, ceiling_h,
                                          min_area_m2, max_planes, floor_points,
                                          reference_share=reference_share,
                                          min_plane_share=min_plane_share,
                                          recess_max_m=recess_max_m, at_top=at_top,
                                          top_min_share=top_min_share,
                                          furniture_top_m=furniture_top_m,
                                          behind_min_area_m2=behind_min_area_m2)
        if not len(planes):
            continue
        # The reference plane's normal, levelled, is the better direction: the azimuth
        # histogram of noisy far normals is broad and skewed.
        refined = planes[0][:3] - (planes[0][:3] @ up) * up
        if np.linalg.norm(refined) > 0.5:
            direction = refined / np.linalg.norm(refined)
        if any(angle_deg(direction, w.direction) < min_wall_separation_deg for w in walls):
            continue
        walls.append(Wall("", direction, planes, plane_area))
    if crossing_share < 1.0 and len(walls) > 1:
        walls = _drop_furniture_fronts(walls, pa, na, aa, crossing_share)
    walls.sort(key=lambda w: -w.area_m2)
    for k, w in enumerate(walls):
        w.name = f"wall-{k + 1}"
    return walls


def _drop_furniture_fronts(walls, pv, nv, av, share, inlier_m=0.04, max_angle_deg=25.0,
                           margin_m=0.15):
    """Walls whose reference plane no other direction's reference wall passes through.

    Wall B's reference plane crosses wall A's when more than ``share`` of B's inlier
    area lies more than ``margin_m`` behind A's plane and more than ``share`` in front of
    it: B is seen on both sides of A, so it goes on behind A, and A is the front of
    something standing in the room (a wardrobe filling the view, with the wall it stands
    against seen beside it). A wall B wholly behind A (another room seen through an
    opening past A's end) does not cross it. A is dropped unless it crosses B as much
    (two walls seen from both sides, a jog).
    """
    cos = np.cos(np.radians(max_angle_deg))
    refs = [w.planes[0] for w in walls]
    inl = [(np.abs(pv @ r[:3] + r[3]) < inlier_m) & (nv @ r[:3] > cos) for r in refs]

    def crossing(a, b):  # how much of b lies on both sides of a's plane
        w = av[inl[b]]
        if not len(w):
            return 0.0
        d = pv[inl[b]] @ refs[a][:3] + refs[a][3]
        total = max(float(w.sum()), 1e-12)
        return min(float(w[d < -margin_m].sum()), float(w[d > margin_m].sum())) / total

    keep = []
    for a, wall in enumerate(walls):
        pairs = [(crossing(a, b), crossing(b, a)) for b in range(len(walls)) if b != a]
        if any(ab > share and ab > ba for ab, ba in pairs):
            log.debug("wall plane %s dropped: another wall goes on behind it %s",
                      np.round(refs[a], 2).tolist(), np.round(pairs, 2).tolist())
            continue
        keep.append(wall)
    return keep


def _wall_planes(pv, nv, av, heights, direction, up, ceiling_h, min_area_m2, max_planes,
                 floor_points=None, max_floor_behind=0.1, max_angle_deg=25.0, inlier_m=0.04,
                 reference_share=0.05, min_plane_share=0.05, recess_max_m=0.3,
                 parallel_max_deg=10.0, at_top=None, top_min_share=0.03,
                 furniture_top_m=0.0, behind_min_area_m2=None):
    """Planes of one wall direction.

    Planes are extracted one after the other by RANSAC from the points whose normals are
    within ``max_angle_deg`` of the direction. The reference wall is the farthest plane
    with at least ``reference_share`` of the best-supported plane's area, or, while a
    nearer plane with more area lies at most ``recess_max_m`` in front of it, that plane
    (the farther one is a recess in it). Nearer planes that reach up to the ceiling (a
    soffit), or that are within ``parallel_max_deg`` of the reference and at most
    ``recess_max_m`` in front of it, have no floor behind them and ``top_min_share`` of
    their points in the top rows ``at_top`` (cut off by the view), are walls too. A
    reference plane with more than ``max_floor_behind`` of the ``floor_points`` more than
    15 cm behind it is furniture, not a wall, and the direction gets no plane; so is a
    reference plane whose top edge is in view below ``furniture_top_m`` above the floor.
    A plane under ``min_area_m2`` (or ``min_plane_share`` of the facing area) but of at
    least ``behind_min_area_m2`` is kept when it lies behind every larger plane (a strip
    of wall seen past a wardrobe); at most ``max_planes`` large planes are kept, and the
    attempts left after them look for such small planes only.

    Returns
    -------
    planes : (P, 4) float64
        Reference plane first.
    area_m2 : float
        Area of the direction's facing points.
    """
    facing = (nv @ direction) > np.cos(np.radians(max_angle_deg))
    if facing.sum() < 30:
        return np.zeros((0, 4)), 0.0
    p, a, h = masked_rows(pv, facing), av[facing], heights[facing]
    top = at_top[facing] if at_top is not None else np.zeros(len(p), bool)
    total = float(a.sum())
    left = np.ones(len(p), bool)
    found = []  # (plane, area, inlier mask, small)
    least = max(min_plane_share * total, min_area_m2)
    small_least = least if behind_min_area_m2 is None else min(least, behind_min_area_m2)
    for attempt in range(max_planes + 2):
        n_large = sum(not f[3] for f in found)
        # With max_planes large planes the attempts left look for small planes only
        # (the strip of wall behind a wardrobe's side, a chest and a shelf).
        if n_large >= max_planes:
            if small_least >= least:
                break
            # Only what lies behind every large plane can still count.
            far = max((f for f in found if not f[3]), key=lambda f: f[0][3])[0]
            left &= p @ far[:3] + far[3] < -inlier_m
        if left.sum() < 30:
            break
        idx = np.flatnonzero(left)
        plane, inliers, _ = fit_plane(masked_rows(p, left), inlier_m, 300, seed=attempt)
        mask = np.zeros(len(p), bool)
        mask[idx[inliers]] = True
        left &= ~mask
        area = float(a[mask].sum())
        if area < small_least or mask.sum() < 30 or (n_large >= max_planes and area >= least):
            continue
        if plane[:3] @ direction < 0:
            plane = -plane
        if angle_deg(plane[:3], direction) > max_angle_deg:
            continue
        found.append((plane, area, mask, area < least))
    large = [f for f in found if not f[3]]
    if not large:
        return np.zeros((0, 4)), 0.0
    # A small plane counts only behind all the large ones: past a furniture front, what
    # is seen is the room's boundary (a strip of wall beside a wardrobe); in front of a
    # wall or among the large planes it is a box, a drawer, a shelf's end.
    farthest = max(f[0][3] for f in large)
    found = [f[:3] for f in found if not f[3] or f[0][3] > farthest + inlier_m]
    best = max(f[1] for f in found)
    supported = [f for f in found if f[1] >= best * reference_share]
    reference = max(supported, key=lambda f: f[0][3])  # farthest: largest offset d
    while True:
        # A recess: a nearer plane just in front, with more area, is the wall around it.
        front = [f for f in found
                 if 0 < reference[0][3] - f[0][3] <= recess_max_m and f[1] > reference[1]]
        if not front:
            break
        reference = max(front, key=lambda f: f[1])
    if floor_points is not None and len(floor_points) >= 50:
        # A wall bounds the room: no floor is seen behind it. A large piece of furniture
        # with nothing visible behind it has floor going on past its side. (Parallel
        # nearer planes would have even more floor behind them.)
        behind = float((floor_points @ reference[0][:3] + reference[0][3] < -0.15).mean())
        if behind > max_floor_behind:
            log.debug("plane %s rejected as a wall: %.0f%% of the floor lies behind it",
                      np.round(reference[0], 2).tolist(), 100 * behind)
            return np.zeros((0, 4)), 0.0
        ref_mask = reference[2]
        top_m = float(np.percentile(h[ref_mask], 98))
        if top_m < furniture_top_m and float(top[ref_mask].mean()) < top_min_share:
            log.debug("plane %s rejected as a wall: its top edge is in view %.2f m above "
                      "the floor", np.round(reference[0], 2).tolist(), top_m)
            return np.zeros((0, 4)), 0.0
    planes = [reference[0]]
    ref_n, ref_d = reference[0][:3], reference[0][3]
    for plane, _, mask in found:
        if plane[3] >= ref_d:
            continue
        soffit = ceiling_h is not None and np.percentile(h[mask], 98) > ceiling_h - 0.3
        # A stretch of wall standing proud of the reference (a chimney breast, a jog) is
        # cut off by the top of the view like the wall; furniture in front of a wall
        # shows its top edge with the wall above it.
        no_floor = floor_points is None or len(floor_points) < 50 or float(
            (floor_points @ plane[:3] + plane[3] < -0.15).mean()) <= max_floor_behind
        jog = no_floor and angle_deg(plane[:3], ref_n) <= parallel_max_deg and \
            ref_d - plane[3] <= recess_max_m and float(top[mask].mean()) >= top_min_share
        if soffit or jog:
            planes.append(plane)
    return np.array(planes), total

