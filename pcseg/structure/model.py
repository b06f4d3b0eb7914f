"""Structure labels: floor, ceiling, one label per wall direction, and other.

:class:`StructureModel` is a label model for :func:`pcseg.pipeline.label_frame` (it has
``n_labels``, ``names``, ``ids``, ``supervised``, ``unaries(features)`` and
``refit(features, labels)``). Its unary for label k at pixel s is

    U(s, k) = G(s, k) + color_weight * D_color(s, k)

where ``D_color`` is the paper's Lab Gaussian of label k (re-estimated by ``refit`` from
each labeling) and ``G`` a geometric cost from the pixel's normal and 3D point relative
to gravity and to the frame's structure planes, each term in units of its noise:

floor
    ``a^2/2 + (e/sigma(z))^2/2``: ``a`` is the angle between the normal and the floor
    plane's normal in units of ``sigma_n(z)``, ``e`` the distance to the floor plane.
ceiling
    The angle to down (in units of ``ceiling_sigma_factor * sigma_n(z)``), plus a
    one-sided cost for points less than ``ceiling_min_height_m`` above the camera: any
    downward-facing surface well above eye level is ceiling, including the underside of
    a soffit below the main ceiling (so no ceiling plane is needed).
wall-j
    The angle to, and the distance from, the wall planes of direction j: the reference
    plane (the room's boundary) penalises only points in front of it by more than
    ``wall_front_margin_m`` (a window recess or a doorway behind it is still wall);
    a nearer plane reaching the ceiling (a soffit) penalises both sides.
other
    A constant ``other_cost``: what a pixel pays when no structure explains it. Its
    colour Gaussian is at least as broad as the colours of the whole frame.

``sigma_n(z) = normal_sigma_deg + normal_sigma_per_m * z`` and
``sigma(z) = plane_sigma_m + plane_sigma_per_m2 * z^2`` follow Kinect's noise (z the
depth). A label whose plane was not found in the frame (no floor visible, say) costs
``absent_cost`` everywhere.

Label order is ``floor, ceiling, other, wall-1, ..., wall-n``: "other" comes before the
walls so that a sequence can add wall directions without renumbering existing labels
(:meth:`StructureModel.for_frame`). Class ids (``ids``) are 1 floor, 2 ceiling, 3 wall
(every wall label), 4 other, as in :mod:`pcseg.synth`.

Wall directions (:func:`find_walls`) are peaks of the azimuth of the horizontal normals,
weighted by the surface area each pixel covers, at least ``min_wall_separation_deg``
apart: walls at right angles, and opposite walls facing each other, get separate labels.
Along each direction, planes are extracted by RANSAC; the reference wall is the farthest
one with a good share of the area (the room's boundary), and nearer planes that reach up
to the ceiling (a soffit) are walls too; parallel planes in front (cupboard fronts, a
sofa back) are left to "other". A reference plane with floor visible behind it is
furniture standing in the room and is dropped.

Limits: from one frame, a large piece of furniture with no wall visible behind it (a
row of kitchen cabinets, a wardrobe filling the view) looks like a wall and is labeled
as one; pictures, doors and windows flush with a wall are labeled wall unless their
colour sets them apart; NYU's filled-in depth (large holes inpainted, often the ceiling
and the image borders) carries no usable normals, so such regions follow colour and
smoothing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.cloud.gravity import GravityEstimate, angle_deg, fit_plane
from pcseg.crf.models import MIN_COLOR_STD, gaussian_cost

log = logging.getLogger(__name__)

FLOOR, CEILING, OTHER = 0, 1, 2
FIRST_WALL = 3
CLASS_IDS = {"floor": 1, "ceiling": 2, "wall": 3, "other": 4}
"""Class id of each structure class (the same numbering as :data:`pcseg.synth.CLASS_NAMES`)."""


@dataclass
class StructureParams:
    """Weights and noise levels of the structure unaries.

    Attributes
    ----------
    normal_sigma_deg, normal_sigma_per_m : float
        Normal noise ``normal_sigma_deg + normal_sigma_per_m * z`` (degrees, z the depth
        in metres): an angle of this size to the label's plane normal costs 0.5. Kinect
        normals of a wall 3 m away scatter by 10-15 degrees even after smoothing.
    ceiling_sigma_factor : float
        The ceiling's normal noise relative to the others: ceilings are seen at grazing
        angles, often through filled-in depth.
    plane_sigma_m, plane_sigma_per_m2 : float
        Distance noise ``sigma(z) = plane_sigma_m + plane_sigma_per_m2 * z^2`` (metres,
        z the depth).
    wall_front_margin_m : float
        Points up to this far in front of a wall direction's reference (farthest) plane
        are on it; points behind it (window recesses, doorways) are not penalised.
    other_cost : float
        Constant geometric cost of "other".
    absent_cost : float
        Cost of a label whose plane is not in the frame.
    color_weight : float
        Weight of the Lab Gaussian term.
    color_cap : float
        Upper bound of the colour term (so that a badly lit patch of wall is not pushed
        to "other" by colour alone).
    ceiling_min_height_m : float
        Downward-facing surfaces at least this far above the camera count as ceiling.
    max_cost : float
        Upper bound of each geometric term.
    """

    normal_sigma_deg: float = 6.0
    normal_sigma_per_m: float = 3.0
    ceiling_sigma_factor: float = 2.0
    plane_sigma_m: float = 0.03
    plane_sigma_per_m2: float = 0.003
    wall_front_margin_m: float = 0.1
    other_cost: float = 4.5
    absent_cost: float = 40.0
    color_weight: float = 1.0
    color_cap: float = 12.0
    ceiling_min_height_m: float = 0.3
    max_cost: float = 50.0

    def __post_init__(self):
        for name, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"structure parameter {name} is {v}; expected a number >= 0")
        if self.normal_sigma_deg <= 0 or self.plane_sigma_m <= 0:
            raise InputError("structure normal_sigma_deg and plane_sigma_m must be positive")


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
    def seen(self):
        return len(self.planes) > 0

    def to_json(self):
        return {"name": self.name, "direction": [float(v) for v in self.direction],
                "planes": [[float(v) for v in p] for p in self.planes],
                "area_m2": float(self.area_m2)}


# ---------------------------------------------------------------------------------------
# Geometry helpers


def _focal_inverse(points, valid):
    """1/fx and 1/fy from an organized cloud: x/z and y/z grow by 1/f per pixel."""
    z = np.where(valid, points[..., 2], np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        xz, yz = points[..., 0] / z, points[..., 1] / z
    dx = (xz[:, 1:] - xz[:, :-1])[valid[:, 1:] & valid[:, :-1]]
    dy = (yz[1:] - yz[:-1])[valid[1:] & valid[:-1]]
    if dx.size < 10 or dy.size < 10:
        raise InputError("too few neighbouring valid pixels to measure the pixel size; "
                         "expected an organized cloud with valid neighbours")
    return float(np.median(dx)), float(np.median(dy))


def pixel_area_m2(points, normals, valid):
    """Surface area each pixel covers, ``z^3 / (fx fy |n . p|)`` (grazing angles clipped).

    Parameters
    ----------
    points, normals : (H, W, 3) float32
    valid : (H, W) bool

    Returns
    -------
    (H, W) float32
        Square metres, 0 where invalid.
    """
    fxi, fyi = _focal_inverse(points, valid)
    z = points[..., 2]
    r = np.linalg.norm(points, axis=2)
    cos = np.abs(np.einsum("hwc,hwc->hw", normals, points)) / np.maximum(r, 1e-6)
    area = z ** 3 * abs(fxi * fyi) / np.maximum(r * np.maximum(cos, 0.2), 1e-9)
    return np.where(valid, area, 0.0).astype(np.float32)


def _horizontal_basis(up):
    """Two horizontal unit vectors: the camera's forward axis levelled, and up x it."""
    e1 = np.array([0.0, 0.0, 1.0]) - up[2] * up
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.array([1.0, 0.0, 0.0]) - up[0] * up
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def _circular_peaks(angles_deg, weights, bin_deg=2.0, smooth_deg=4.0):
    n = int(round(360 / bin_deg))
    idx = (np.floor(angles_deg % 360 / bin_deg).astype(np.int64)) % n
    hist = np.bincount(idx, weights=weights, minlength=n)
    k = np.arange(-3 * int(smooth_deg / bin_deg + 1), 3 * int(smooth_deg / bin_deg + 1) + 1)
    kernel = np.exp(-0.5 * (k * bin_deg / smooth_deg) ** 2)
    padded = np.concatenate([hist[-len(k):], hist, hist[:len(k)]])
    smooth = np.convolve(padded, kernel / kernel.sum(), mode="same")[len(k):-len(k)]
    return smooth, bin_deg


def _structure_arrays(features):
    try:
        return (np.asarray(features.points), np.asarray(features.normals),
                np.asarray(features.valid, bool))
    except AttributeError:
        raise InputError(f"expected pcseg.features.Features; got a "
                         f"{type(features).__name__}") from None


def find_walls(features, gravity, max_walls=4, min_wall_separation_deg=25.0,
               max_tilt_deg=15.0, min_support=0.04, min_area_m2=0.15, max_planes=3):
    """Wall directions and their planes in one frame.

    Parameters
    ----------
    features : pcseg.features.Features
        (or anything with ``points``, ``normals``, ``valid``).
    gravity : GravityEstimate
    max_walls : int
        At most this many directions (the best supported).
    min_wall_separation_deg : float
        Peaks of the normal azimuth closer than this are one direction.
    max_tilt_deg : float
        Normals within this of the horizontal plane are candidates.
    min_support : float
        Smallest direction, as a share of the area of all vertical surfaces.
    min_area_m2 : float
        Smallest direction (and wall plane), in square metres.
    max_planes : int
        Planes examined per direction.

    Returns
    -------
    list of Wall
        Named ``wall-1`` ... by decreasing area.
    """
    points, normals, valid = _structure_arrays(features)
    up = np.asarray(gravity.up, np.float64)
    area = pixel_area_m2(points, normals, valid)
    c = normals @ up.astype(np.float32)
    vertical = valid & (np.abs(c) < np.sin(np.radians(max_tilt_deg)))
    if vertical.sum() < 50:
        return []
    nv = normals[vertical].astype(np.float64)
    av = area[vertical].astype(np.float64)
    hv = nv - np.outer(nv @ up, up)
    hv /= np.linalg.norm(hv, axis=1, keepdims=True)
    e1, e2 = _horizontal_basis(up)
    az = np.degrees(np.arctan2(hv @ e2, hv @ e1)) % 360
    smooth, bin_deg = _circular_peaks(az, av)
    total = av.sum()
    pa, na = points[valid].astype(np.float64), normals[valid].astype(np.float64)
    aa = area[valid].astype(np.float64)
    ha = gravity.height_m(pa)
    floor_points = None
    if gravity.floor_plane is not None:
        on_floor = (np.abs(ha) < 0.05) & (na @ up > np.cos(np.radians(20.0)))
        floor_points = pa[on_floor]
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
        if smooth[lo].max() > smooth[i]:
            continue  # the shoulder of a stronger direction, not a peak of its own
        centre = (i + 0.5) * bin_deg
        d_az = (az - centre + 180) % 360 - 180
        near = np.abs(d_az) < min(12.0, min_wall_separation_deg / 2)
        if av[near].sum() < max(min_support * total, min_area_m2):
            continue
        direction = (hv[near] * av[near, None]).sum(axis=0)
        direction -= (direction @ up) * up
        direction /= np.linalg.norm(direction)
        planes, plane_area = _wall_planes(pa, na, aa, ha, direction, up, ceiling_h,
                                          min_area_m2, max_planes, floor_points)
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
    walls.sort(key=lambda w: -w.area_m2)
    for k, w in enumerate(walls):
        w.name = f"wall-{k + 1}"
    return walls


def _wall_planes(pv, nv, av, heights, direction, up, ceiling_h, min_area_m2, max_planes,
                 floor_points=None, max_floor_behind=0.1, max_angle_deg=25.0, inlier_m=0.04):
    """Planes of one wall direction.

    Planes are extracted one after the other by RANSAC from the points whose normals are
    within ``max_angle_deg`` of the direction. The reference wall is the farthest plane
    with at least a third of the best-supported plane's area (a window recess or a
    doorway behind the wall plane is smaller); nearer planes that reach up to the ceiling
    (a soffit) are walls too. A reference plane with more than ``max_floor_behind`` of
    the ``floor_points`` more than 15 cm behind it is furniture, not a wall, and the
    direction gets no plane.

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
    p, a, h = pv[facing], av[facing], heights[facing]
    total = float(a.sum())
    left = np.ones(len(p), bool)
    found = []  # (plane, area, inlier mask)
    for attempt in range(max_planes + 2):
        if left.sum() < 30 or len(found) >= max_planes:
            break
        idx = np.flatnonzero(left)
        plane, inliers, _ = fit_plane(p[idx], inlier_m, 300, seed=attempt)
        mask = np.zeros(len(p), bool)
        mask[idx[inliers]] = True
        left &= ~mask
        area = float(a[mask].sum())
        if area < max(0.1 * total, min_area_m2) or mask.sum() < 30:
            continue
        if plane[:3] @ direction < 0:
            plane = -plane
        if angle_deg(plane[:3], direction) > max_angle_deg:
            continue
        found.append((plane, area, mask))
    if not found:
        return np.zeros((0, 4)), 0.0
    best = max(f[1] for f in found)
    supported = [f for f in found if f[1] >= best / 3.0]
    reference = max(supported, key=lambda f: f[0][3])  # farthest: largest offset d
    if floor_points is not None and len(floor_points) >= 50:
        # A wall bounds the room: no floor is seen behind it. A large piece of furniture
        # with nothing visible behind it has floor going on past its side. (Parallel
        # nearer planes would have even more floor behind them.)
        behind = float((floor_points @ reference[0][:3] + reference[0][3] < -0.15).mean())
        if behind > max_floor_behind:
            log.debug("plane %s rejected as a wall: %.0f%% of the floor lies behind it",
                      np.round(reference[0], 2).tolist(), 100 * behind)
            return np.zeros((0, 4)), 0.0
    planes = [reference[0]]
    if ceiling_h is not None:
        for plane, area, mask in found:
            if plane[3] < reference[0][3] and np.percentile(h[mask], 98) > ceiling_h - 0.3:
                planes.append(plane)
    return np.array(planes), total


# ---------------------------------------------------------------------------------------
# The model


def _angle_deg_map(normals, n):
    c = np.clip(normals @ np.asarray(n, np.float32), -1.0, 1.0)
    return np.degrees(np.arccos(c))


@dataclass
class StructureModel:
    """Label model for floor / ceiling / other / wall-1..n (see the module docstring).

    Attributes
    ----------
    gravity : GravityEstimate
    walls : list of Wall
    color_mean, color_std : (K, 3) float64
        Lab Gaussians per label (label order: floor, ceiling, other, walls).
    params : StructureParams
    supervised : bool
        Always False: ``label_frame`` re-estimates the colour Gaussians between rounds.
    """

    gravity: GravityEstimate
    walls: list
    color_mean: np.ndarray
    color_std: np.ndarray
    params: StructureParams = field(default_factory=StructureParams)
    supervised: bool = False
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        k = FIRST_WALL + len(self.walls)
        for name in ("color_mean", "color_std"):
            arr = np.asarray(getattr(self, name), np.float64)
            if arr.shape != (k, 3) or not np.isfinite(arr).all():
                raise InputError(f"structure model {name} has shape {arr.shape}; expected "
                                 f"({k}, 3) finite values")
            setattr(self, name, arr)

    @property
    def n_labels(self):
        return FIRST_WALL + len(self.walls)

    @property
    def names(self):
        return ["floor", "ceiling", "other"] + [w.name for w in self.walls]

    @property
    def ids(self):
        return [CLASS_IDS["floor"], CLASS_IDS["ceiling"], CLASS_IDS["other"]] + \
            [CLASS_IDS["wall"]] * len(self.walls)

    @property
    def wall_labels(self):
        """Label indices of the walls."""
        return list(range(FIRST_WALL, self.n_labels))

    def structure_class(self, labels):
        """Label indices -> class ids (1 floor, 2 ceiling, 3 wall, 4 other, 0 invalid)."""
        lut = np.array([0] + self.ids, dtype=np.uint8)
        return lut[np.asarray(labels) + 1]

    def geometric_unaries(self, features):
        """(H, W, K) float32 geometric costs G(s, k) (cached per features object)."""
        # The features object itself is the key (not its id, which a later object may
        # reuse once this one is freed).
        hit = self._cache.get("geom")
        if hit is not None and hit[0] is features:
            return hit[1]
        u = geometric_unaries(features, self.gravity, self.walls, self.params)
        self._cache["geom"] = (features, u)
        return u

    def color_unaries(self, features):
        """(H, W, K) float32 Lab Gaussian costs, capped at ``params.color_cap`` above
        each pixel's best label."""
        u = gaussian_cost(features.lab, self.color_mean, self.color_std)
        best = u.min(axis=2, keepdims=True)
        return np.minimum(u, best + self.params.color_cap)

    def unaries(self, features):
        """(H, W, K) float32 unaries of a frame's :class:`pcseg.features.Features`."""
        u = self.geometric_unaries(features) + \
            np.float32(self.params.color_weight) * self.color_unaries(features)
        u[~features.valid] = 0.0
        return u.astype(np.float32, copy=False)

    def refit(self, features, labels):
        """The colour Gaussians re-estimated from a labeling; geometry kept."""
        mean, std = fit_colors(features.lab, labels, self.n_labels, self.color_mean,
                               self.color_std)
        return replace(self, color_mean=mean, color_std=std, _cache=self._cache)

    def for_frame(self, features, gravity=None, max_walls=8, max_match_deg=25.0, **options):
        """This model carried to the next frame of a sequence.

        Gravity is re-estimated with this frame's up as the prior (unless given), the
        frame's wall directions are found and matched to this model's by angle (after
        aligning the two up vectors): a matched wall keeps its name and label index, a
        new direction is appended as a new wall (while there are fewer than
        ``max_walls``), and a wall not seen in this frame keeps its label, turned by the
        matched walls' mean change of heading, with no plane (so it costs
        ``absent_cost`` until it is seen again). Colour Gaussians are kept; a new wall's
        is fitted to the pixels its geometry explains best.

        Parameters
        ----------
        features : pcseg.features.Features
            Of the new frame.
        gravity : GravityEstimate, optional
        max_walls : int
        max_match_deg : float
        **options
            Passed to :func:`find_walls`.

        Returns
        -------
        StructureModel
            Labels of this model keep their indices in the new one.
        """
        from scipy.optimize import linear_sum_assignment

        from pcseg.cloud.gravity import estimate_gravity

        if gravity is None:
            gravity = estimate_gravity(features, prior=self.gravity.up)
        found = find_walls(features, gravity, max_walls=max_walls, **options)
        rot = _rotation_between(self.gravity.up, gravity.up)
        old = [rot @ w.direction for w in self.walls]
        up = gravity.up
        e1, e2 = _horizontal_basis(up)

        def heading(v):
            return math.degrees(math.atan2(v @ e2, v @ e1))

        walls = [Wall(w.name, d - (d @ up) * up, np.zeros((0, 4)), 0.0)
                 for w, d in zip(self.walls, old)]
        for w in walls:
            w.direction /= max(np.linalg.norm(w.direction), 1e-12)
        matched_new = set()
        shifts = []
        if old and found:
            cost = np.array([[angle_deg(o, f.direction) for f in found] for o in old])
            # Gate before assigning: an impossible pair must not buy a cheaper total.
            rows, cols = linear_sum_assignment(np.where(cost <= max_match_deg, cost, 1e6))
            for r, c in zip(rows, cols):
                if cost[r, c] <= max_match_deg:
                    walls[r] = Wall(walls[r].name, found[c].direction, found[c].planes,
                                    found[c].area_m2)
                    matched_new.add(c)
                    shifts.append((heading(found[c].direction) - heading(old[r]) + 180) % 360 - 180)
        if shifts:
            turn = math.radians(float(np.mean(shifts)))
            for k, w in enumerate(walls):
                if not w.seen:
                    w.direction = _rotate_about(w.direction, up, turn)
        numbers = [int(w.name.split("-")[-1]) for w in walls if w.name.split("-")[-1].isdigit()]
        next_number = max(numbers, default=0) + 1
        n_old = len(walls)
        for c, f in enumerate(found):
            if c in matched_new or len(walls) >= max_walls:
                continue
            walls.append(Wall(f"wall-{next_number}", f.direction, f.planes, f.area_m2))
            next_number += 1
        # Existing labels keep their colours; a new wall's colour is fitted to the pixels
        # its geometry explains best in this frame.
        mean = np.concatenate([self.color_mean, np.repeat(self.color_mean[OTHER:OTHER + 1],
                                                          len(walls) - n_old, axis=0)])
        std = np.concatenate([self.color_std, np.repeat(self.color_std[OTHER:OTHER + 1],
                                                        len(walls) - n_old, axis=0)])
        geom = geometric_unaries(features, gravity, walls, self.params)
        if len(walls) > n_old:
            labels = np.where(features.valid, geom.argmin(axis=2), -1)
            fit_mean, fit_std = fit_colors(features.lab, labels, len(mean), mean, std)
            new = slice(FIRST_WALL + n_old, None)
            mean[new], std[new] = fit_mean[new], fit_std[new]
        model = StructureModel(gravity, walls, mean, std, self.params)
        model._cache["geom"] = (features, geom)
        return model

    def to_json(self):
        """Gravity, walls, colour Gaussians and parameters as a JSON-ready dict."""
        return {"format": "pcseg-structure-model", "version": 1,
                "names": self.names, "ids": self.ids, "gravity": self.gravity.to_json(),
                "walls": [w.to_json() for w in self.walls],
                "color_mean": self.color_mean.tolist(), "color_std": self.color_std.tolist(),
                "params": dict(self.params.__dict__)}


def _rotation_between(a, b):
    """Smallest rotation taking unit vector a to unit vector b."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    v, c = np.cross(a, b), float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def _rotate_about(v, axis, angle_rad):
    axis = axis / np.linalg.norm(axis)
    return (v * math.cos(angle_rad) + np.cross(axis, v) * math.sin(angle_rad)
            + axis * (axis @ v) * (1 - math.cos(angle_rad)))


def geometric_unaries(features, gravity, walls, params=None):
    """G(s, k) for the labels floor, ceiling, other, walls (see the module docstring).

    Parameters
    ----------
    features : pcseg.features.Features
    gravity : GravityEstimate
    walls : list of Wall
    params : StructureParams, optional

    Returns
    -------
    (H, W, 3 + len(walls)) float32
    """
    params = params or StructureParams()
    points, normals, valid = _structure_arrays(features)
    h, w = valid.shape
    k = FIRST_WALL + len(walls)
    u = np.empty((h, w, k), np.float32)
    z = points[..., 2]
    sig_n = np.float32(params.normal_sigma_deg) + np.float32(params.normal_sigma_per_m) * z
    sig_d = np.float32(params.plane_sigma_m) + np.float32(params.plane_sigma_per_m2) * z * z
    cap = np.float32(params.max_cost)

    def plane_cost(plane, one_sided=False):
        n = plane[:3].astype(np.float32)
        dist = points @ n + np.float32(plane[3])  # > 0 on the room side
        if one_sided:
            dist = np.maximum(dist - np.float32(params.wall_front_margin_m), 0.0)
        a = _angle_deg_map(normals, n) / sig_n
        return np.minimum(0.5 * a * a, cap) + np.minimum(0.5 * (dist / sig_d) ** 2, cap)

    up = np.asarray(gravity.up, np.float32)
    if gravity.floor_plane is not None:
        u[..., FLOOR] = plane_cost(gravity.floor_plane)
    else:
        u[..., FLOOR] = params.absent_cost
    a = _angle_deg_map(normals, -up) / (np.float32(params.ceiling_sigma_factor) * sig_n)
    ceiling_cost = np.minimum(0.5 * a * a, cap)
    h_cam = points @ up  # height above the camera
    low = np.float32(params.ceiling_min_height_m)
    below = np.maximum(low - h_cam, 0.0) / sig_d
    u[..., CEILING] = ceiling_cost + np.minimum(0.5 * below ** 2, cap)
    u[..., OTHER] = params.other_cost
    for j, wall in enumerate(walls):
        if not wall.seen:
            u[..., FIRST_WALL + j] = params.absent_cost
            continue
        costs = [plane_cost(wall.planes[0], one_sided=True)]
        costs += [plane_cost(p) for p in wall.planes[1:]]
        u[..., FIRST_WALL + j] = np.min(np.stack(costs), axis=0)
    u[~valid] = 0.0
    return u


def fit_colors(lab, labels, n_labels, previous_mean=None, previous_std=None, min_pixels=20,
               broad=(OTHER,)):
    """Lab mean and standard deviation per label.

    Parameters
    ----------
    lab : (H, W, 3) float32
    labels : (H, W) int
        -1 where not labeled.
    n_labels : int
    previous_mean, previous_std : (K, 3) float, optional
        Kept for labels with fewer than ``min_pixels`` pixels (otherwise these get the
        statistics of all labeled pixels).
    min_pixels : int
    broad : sequence of int
        Labels whose standard deviation is at least that of all labeled pixels: "other"
        is the catch-all class, and a colour it has not seen yet must not make a pixel
        fit a wall or the floor better.

    Returns
    -------
    mean, std : (K, 3) float64
    """
    labels = np.asarray(labels)
    if labels.shape != lab.shape[:2]:
        raise InputError(f"labels have shape {labels.shape}; expected {lab.shape[:2]}")
    sel = (labels >= 0) & (labels < n_labels)
    x = lab[sel].astype(np.float64)
    y = labels[sel]
    if not len(x):
        raise InputError("no labeled pixel to fit colours to")
    counts = np.bincount(y, minlength=n_labels)
    sums = np.zeros((n_labels, 3))
    sq = np.zeros((n_labels, 3))
    np.add.at(sums, y, x)
    np.add.at(sq, y, x * x)
    n = np.maximum(counts, 1)[:, None]
    mean = sums / n
    std = np.sqrt(np.maximum(sq / n - mean ** 2, 0.0))
    small = counts < min_pixels
    if small.any():
        if previous_mean is not None:
            mean[small], std[small] = previous_mean[small], previous_std[small]
        else:
            mean[small], std[small] = x.mean(axis=0), x.std(axis=0)
    for k in broad:
        if 0 <= k < n_labels:
            std[k] = np.maximum(std[k], x.std(axis=0))
    return mean, np.maximum(std, MIN_COLOR_STD)


def structure_model(features, gravity, max_walls=4, params=None, **options):
    """Build the structure model of one frame.

    Finds the wall directions (:func:`find_walls`), labels every pixel by its geometric
    cost alone, and fits the colour Gaussians to that labeling.

    Parameters
    ----------
    features : pcseg.features.Features
    gravity : GravityEstimate
        From :func:`pcseg.gravity.estimate_gravity`.
    max_walls : int
        At most this many wall directions (labels ``wall-1`` ... ``wall-n``).
    params : StructureParams, optional
    **options
        Passed to :func:`find_walls`.

    Returns
    -------
    StructureModel
    """
    if not isinstance(gravity, GravityEstimate):
        raise InputError(f"gravity is a {type(gravity).__name__}; expected a GravityEstimate "
                         "from pcseg.gravity.estimate_gravity")
    if int(max_walls) != max_walls or not 1 <= max_walls <= 16:
        raise InputError(f"max_walls is {max_walls}; expected an integer from 1 to 16")
    params = params or StructureParams()
    walls = find_walls(features, gravity, max_walls=int(max_walls), **options)
    geom = geometric_unaries(features, gravity, walls, params)
    labels = np.where(features.valid, geom.argmin(axis=2), -1)
    k = FIRST_WALL + len(walls)
    mean, std = fit_colors(features.lab, labels, k)
    model = StructureModel(gravity, walls, mean, std, params)
    model._cache["geom"] = (features, geom)
    log.info("structure: %d wall direction(s) %s; floor %s, ceiling %s", len(walls),
             [round(w.area_m2, 2) for w in walls],
             "found" if gravity.floor_plane is not None else "not found",
             "plane" if gravity.ceiling_plane is not None else "no plane")
    return model


def frame_features(frame, config=None):
    """The cloud and features :func:`pcseg.pipeline.label_frame` computes for ``frame``.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : pcseg.pipeline.LabelConfig, optional

    Returns
    -------
    cloud : pcseg.geometry.OrganizedCloud
    features : pcseg.features.Features
    """
    from pcseg.pipeline.frame import frame_inputs

    cloud, features, _ = frame_inputs(frame, config)
    return cloud, features


def prepare_structure(frame, config=None, max_walls=4, prior=None, params=None, inputs=None):
    """Gravity and the :class:`StructureModel` of one frame, ready for ``label_frame``.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : pcseg.pipeline.LabelConfig, optional
        Its cloud and feature parameters are used, so that the features match those
        ``label_frame`` computes.
    max_walls : int
    prior : (3,) float or GravityEstimate, optional
        Up of the previous frame.
    params : StructureParams, optional
    inputs : tuple, optional
        ``pcseg.pipeline.frame_inputs(frame, config)``, when already computed.

    Returns
    -------
    model : StructureModel
    gravity : GravityEstimate
    """
    from pcseg.cloud.gravity import estimate_gravity
    from pcseg.pipeline.frame import frame_inputs

    _, features, _ = inputs if inputs is not None else frame_inputs(frame, config)
    gravity = estimate_gravity(features, prior=prior)
    return structure_model(features, gravity, max_walls=max_walls, params=params), gravity


def label_structure(frame, config=None, max_walls=4, prior=None, params=None):
    """Label one frame with floor / ceiling / other / walls.

    Estimates gravity, builds the :class:`StructureModel` and passes it to
    :func:`pcseg.pipeline.label_frame`.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : pcseg.pipeline.LabelConfig, optional
        ``rounds`` solve / colour re-estimation rounds are run.
    max_walls : int
    prior : (3,) float or GravityEstimate, optional
        Up of the previous frame.
    params : StructureParams, optional

    Returns
    -------
    result : pcseg.pipeline.FrameResult
        ``result.model`` is the final StructureModel.
    gravity : GravityEstimate
    """
    from pcseg.pipeline.frame import label_frame

    from pcseg.pipeline.frame import frame_inputs

    inputs = frame_inputs(frame, config)
    model, gravity = prepare_structure(frame, config, max_walls, prior, params, inputs)
    return label_frame(frame, config, model=model, inputs=inputs), gravity


# ---------------------------------------------------------------------------------------
# Checks


CHECK_THRESHOLDS = {"max_floor_tilt_deg": 5.0, "wall_floor_angle_deg": [80.0, 100.0],
                    "floor_distance_m": 0.03, "min_floor_within_fraction": 0.8,
                    "max_mixed_fraction": 0.1, "mixed_angle_deg": 30.0, "min_points": 50}
"""Default thresholds of :func:`wall_floor_check`."""


def _label_indices(names, kind):
    names = [str(n) for n in names]
    if kind == "floor":
        return [k for k, n in enumerate(names) if n == "floor"]
    return [k for k, n in enumerate(names) if n == "wall" or n.startswith("wall-")]


def wall_floor_check(labels, names, cloud, gravity, **thresholds):
    """Check that floor and walls are labeled as separate, level and upright planes.

    The floor label's points get a RANSAC plane (``floor_distance_m`` inlier distance):
    its normal must be within ``max_floor_tilt_deg`` of up and at least
    ``min_floor_within_fraction`` of the floor points within ``floor_distance_m`` of it.
    Each wall label's plane must be at ``wall_floor_angle_deg`` (an interval) to the floor
    plane. A label that mixes floor and wall fails: more than ``max_mixed_fraction`` of
    the floor points with normals within ``mixed_angle_deg`` of horizontal, or of a wall's
    points with normals within ``mixed_angle_deg`` of up. No floor label (or fewer than
    ``min_points`` floor points) fails.

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
        Label names by index; ``"floor"`` is the floor, ``"wall"`` or ``"wall-N"`` walls.
    cloud : pcseg.geometry.OrganizedCloud or pcseg.features.Features
    gravity : GravityEstimate or (3,) float
        Up direction.
    **thresholds
        Override entries of :data:`CHECK_THRESHOLDS`.

    Returns
    -------
    dict
        ``pass`` (bool), ``failures`` (list of str), ``thresholds``, ``floor`` (plane
        normal, offset, tilt from up, fraction of floor points within the distance, mixed
        fraction; or None) and ``walls`` (per wall label: normal, angle to the floor,
        mixed fraction, pass).
    """
    unknown = sorted(set(thresholds) - set(CHECK_THRESHOLDS))
    if unknown:
        raise InputError(f"unknown check thresholds {unknown}; valid choices: "
                         f"{', '.join(CHECK_THRESHOLDS)}")
    t = {**CHECK_THRESHOLDS, **thresholds}
    labels = np.asarray(labels)
    points, normals, valid = _structure_arrays(cloud)
    if labels.shape != valid.shape:
        raise InputError(f"labels have shape {labels.shape}; expected {valid.shape} like the cloud")
    up = np.asarray(gravity.up if isinstance(gravity, GravityEstimate) else gravity, np.float64)
    up = up / np.linalg.norm(up)
    sin_mixed = np.sin(np.radians(t["mixed_angle_deg"]))
    cos_mixed = np.cos(np.radians(t["mixed_angle_deg"]))
    failures = []
    out = {"pass": False, "failures": failures, "thresholds": t, "floor": None, "walls": []}
    floors = _label_indices(names, "floor")
    sel = valid & np.isin(labels, floors) if floors else np.zeros(valid.shape, bool)
    floor_normal = None
    if not floors:
        failures.append("no floor label")
    elif sel.sum() < t["min_points"]:
        failures.append(f"the floor label has {int(sel.sum())} points; expected at least "
                        f"{t['min_points']}")
    else:
        p, n = points[sel].astype(np.float64), normals[sel].astype(np.float64)
        plane, _, _ = fit_plane(p, t["floor_distance_m"], 300)
        if plane[:3] @ up < 0:
            plane = -plane
        floor_normal = plane[:3]
        within = float((np.abs(p @ plane[:3] + plane[3]) <= t["floor_distance_m"]).mean())
        tilt = angle_deg(plane[:3], up)
        mixed = float((np.abs(n @ up) < sin_mixed).mean())
        out["floor"] = {"label": int(floors[0]), "n_points": int(sel.sum()),
                        "normal": plane[:3].tolist(), "offset_m": float(plane[3]),
                        "tilt_from_up_deg": tilt, "within_distance_fraction": within,
                        "vertical_normal_fraction": mixed}
        if tilt > t["max_floor_tilt_deg"]:
            failures.append(f"floor plane is {tilt:.1f} deg from up; expected at most "
                            f"{t['max_floor_tilt_deg']}")
        if within < t["min_floor_within_fraction"]:
            failures.append(f"{100 * within:.0f}% of the floor points are within "
                            f"{100 * t['floor_distance_m']:.0f} cm of the floor plane; expected "
                            f"at least {100 * t['min_floor_within_fraction']:.0f}%")
        if mixed > t["max_mixed_fraction"]:
            failures.append(f"{100 * mixed:.0f}% of the floor points have vertical-surface "
                            "normals: floor and wall are merged into one label")
    lo, hi = t["wall_floor_angle_deg"]
    reference = floor_normal if floor_normal is not None else up
    for k in _label_indices(names, "wall"):
        sel = valid & (labels == k)
        if sel.sum() < t["min_points"]:
            continue
        p, n = points[sel].astype(np.float64), normals[sel].astype(np.float64)
        plane, _, _ = fit_plane(p, 0.03, 300)
        angle = angle_deg(plane[:3], reference)
        mixed = float((n @ up > cos_mixed).mean())
        ok = lo <= angle <= hi and mixed <= t["max_mixed_fraction"]
        out["walls"].append({"label": int(k), "name": str(names[k]), "n_points": int(sel.sum()),
                             "normal": plane[:3].tolist(), "angle_to_floor_deg": angle,
                             "upward_normal_fraction": mixed, "pass": bool(ok)})
        if not lo <= angle <= hi:
            failures.append(f"{names[k]} is at {angle:.1f} deg to the "
                            f"{'floor' if floor_normal is not None else 'horizontal'}; "
                            f"expected {lo:g}..{hi:g}")
        if mixed > t["max_mixed_fraction"]:
            failures.append(f"{100 * mixed:.0f}% of the points of {names[k]} face up: floor "
                            "and wall are merged into one label")
    out["pass"] = not failures
    return out


# ---------------------------------------------------------------------------------------
# Inspection views


def cutaway_mask(labels, names, cloud, view, gravity, max_angle_deg=45.0):
    """Points left in a cutaway ``top`` or ``side`` view, so that the room can be seen.

    ``top`` is a plan section: only points below the camera (below the eye-level cut of
    an architectural floor plan) are kept, and no ceiling. ``side`` drops the ceiling
    and wall labels whose mean normal is within ``max_angle_deg`` of the viewing
    direction (the near wall, whose back faces the viewer).

    Parameters
    ----------
    labels : (H, W) int
    names : sequence of str
    cloud : pcseg.geometry.OrganizedCloud
    view : {"top", "side"}
    gravity : GravityEstimate

    Returns
    -------
    (H, W) bool
    """
    from pcseg.output.render import view_axes

    check_choice("cutaway view", view, ("top", "side"))
    labels = np.asarray(labels)
    keep = cloud.valid & (labels >= 0)
    up = np.asarray(gravity.up, np.float32)
    if view == "top":
        keep &= cloud.points @ up < 0
        for k, name in enumerate(names):
            if name == "ceiling":
                keep &= labels != k
        return keep
    forward, _ = view_axes(view, gravity.up)
    cos = np.cos(np.radians(max_angle_deg))
    for k, name in enumerate(names):
        if name != "ceiling" and not str(name).startswith("wall"):
            continue
        sel = keep & (labels == k)
        if not sel.any():
            continue
        mean = cloud.normals[sel].astype(np.float64).mean(axis=0)
        if np.linalg.norm(mean) > 1e-6 and mean @ forward / np.linalg.norm(mean) > cos:
            keep &= ~sel
    return keep


def render_views(labels, names, cloud, gravity, intrinsics=None, size=(640, 480),
                 renderer=None):
    """Camera, top and side views of the labeled cloud in label colours, one renderer.

    Parameters
    ----------
    labels : (H, W) int
    names : sequence of str
    cloud : pcseg.geometry.OrganizedCloud
    gravity : GravityEstimate
    intrinsics : pcseg.io.Intrinsics, optional
        Of the frame, so that the camera view lines up with the photo.
    size : (int, int)
        Width and height of each view.
    renderer : pcseg.render.CloudRenderer, optional
        Reused if given (its size wins); otherwise one is created and closed here.

    Returns
    -------
    dict of str to (h, w, 3) uint8
        ``camera``; ``top``: looking down the gravity axis at the points below the
        camera (a plan section); ``side``: from the camera's right, near walls cut away
        (see :func:`cutaway_mask`).
    """
    from pcseg.output import render
    from pcseg.output.export import label_palette

    labels = np.asarray(labels)
    valid = cloud.valid & (labels >= 0)
    if not valid.any():
        raise InputError("no labeled point to render")
    palette = label_palette(len(names))
    own = renderer is None
    renderer = renderer or render.CloudRenderer(*size)
    try:
        images = {}
        for view in ("camera", "top", "side"):
            keep = valid if view == "camera" else cutaway_mask(labels, names, cloud, view,
                                                               gravity)
            if not keep.any():
                keep = valid
            images[view] = renderer.render(cloud.points[keep], palette[labels[keep]], view,
                                           intrinsics=intrinsics if view == "camera" else None,
                                           up=gravity.up)
        return images
    finally:
        if own:
            renderer.close()


def write_views(path, labels, names, cloud, gravity, intrinsics=None, size=(640, 480),
                renderer=None, camera_path=None):
    """views.png: :func:`render_views` side by side with a legend strip, atomically.

    Parameters
    ----------
    path : str or Path
    labels, names, cloud, gravity, intrinsics, size, renderer
        As for :func:`render_views`.
    camera_path : str or Path, optional
        Also write the camera view alone, with the legend (``render.png``).

    Returns
    -------
    (H, W, 3) uint8
        The picture written.
    """
    from pcseg.output import render
    from pcseg.output.export import label_palette

    images = render_views(labels, names, cloud, gravity, intrinsics, size, renderer)
    labels = np.asarray(labels)
    counts = np.bincount(labels[labels >= 0], minlength=len(names))
    total = max(int(counts.sum()), 1)
    texts = [f"{n} {100.0 * c / total:.1f}%" for n, c in zip(names, counts)]
    palette = label_palette(len(names))
    if camera_path is not None:
        render.write_render(camera_path, {"camera": images["camera"]}, legend=(names, palette))
    return render.write_render(path, images, legend=(texts, palette))


def legend(names, ids=None, labels=None):
    """The ``legend.json`` side-car: label names, class ids, colours and pixel counts.

    Returns
    -------
    dict
    """
    from pcseg.output.export import INVALID_RGB, label_palette

    palette = label_palette(len(names))
    counts = None
    if labels is not None:
        labels = np.asarray(labels)
        counts = np.bincount(labels[labels >= 0], minlength=len(names))
    entries = []
    for k, name in enumerate(names):
        e = {"label": k, "name": str(name), "color_rgb": palette[k].tolist()}
        if ids is not None:
            e["id"] = int(ids[k])
        if counts is not None:
            e["pixels"] = int(counts[k])
        entries.append(e)
    return {"format": "pcseg-legend", "version": 1,
            "labels_png": "label index + 1 (0 = no label)",
            "invalid_rgb": list(INVALID_RGB), "labels": entries,
            "classes": {str(v): k for k, v in CLASS_IDS.items()}}


# ---------------------------------------------------------------------------------------
# All structure outputs of one frame


def write_structure_outputs(out, frame, result, gravity, render=True, view_size=(640, 480),
                            renderer=None):
    """views.png, structure.glb, structure.ply and legend.json of a structure labeling.

    Parameters
    ----------
    out : str or Path
        Output folder (created if missing).
    frame : pcseg.io.Frame
    result : pcseg.pipeline.FrameResult
        From :func:`label_structure` (or ``label_frame`` with a StructureModel).
    gravity : GravityEstimate
    render : bool
        Write views.png and render.png (the camera view alone), with one renderer (needs
        offscreen rendering).
    view_size : (int, int)
    renderer : pcseg.render.CloudRenderer, optional
        Reused for the views (one renderer per process is best).

    Returns
    -------
    outputs : dict
        File names written (``views`` is None when not rendered; ``structure_glb`` is None
        when there is no structure patch).
    summary : dict
        ``gravity``, ``walls``, ``planes`` (one per connected structure region),
        ``wall_floor_check``, ``world_from_camera`` (the glb frame) and, if rendering
        failed, ``render_error``.
    """
    import json
    from pathlib import Path

    from pcseg.structure import planes as planes_mod
    from pcseg.output.atomic import write_text

    out = Path(out)
    model = result.model
    names, labels, cloud = list(result.names), result.labels, result.cloud
    fits = planes_mod.region_planes(labels, names, cloud, gravity)
    check = wall_floor_check(labels, names, cloud, gravity)
    (log.info if check["pass"] else log.warning)(
        "wall/floor check %s%s", "passed" if check["pass"] else "FAILED: ",
        "" if check["pass"] else "; ".join(check["failures"]))
    outputs = {}
    write_text(out / "legend.json", json.dumps(legend(names, getattr(model, "ids", None), labels),
                                               indent=1) + "\n")
    outputs["legend"] = "legend.json"
    n_faces = planes_mod.write_structure_ply(out / "structure.ply", fits, len(names))
    outputs["structure_ply"] = "structure.ply"
    n_glb = planes_mod.write_structure_glb(out / "structure.glb", fits, len(names), gravity)
    outputs["structure_glb"] = "structure.glb" if n_glb else None
    summary = {"gravity": gravity.to_json(),
               "walls": [w.to_json() for w in getattr(model, "walls", [])],
               "planes": [f.to_json() for f in fits], "patch_faces": n_faces,
               "wall_floor_check": check,
               "world_from_camera": planes_mod.gravity_frame(gravity).tolist()}
    outputs["views"] = None
    if render:
        try:
            intrinsics = frame.intrinsics if frame.intrinsics.fy > 0 else None
            write_views(out / "views.png", labels, names, cloud, gravity, intrinsics,
                        view_size, renderer, camera_path=out / "render.png")
            outputs["views"], outputs["render"] = "views.png", "render.png"
        except RuntimeError as exc:  # RenderError: no offscreen rendering here
            log.error("views.png and render.png not written: %s", exc)
            summary["render_error"] = str(exc)
    return outputs, summary
