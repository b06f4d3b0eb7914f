"""The structure label model: floor, ceiling, one label per wall direction, and other.

:class:`StructureModel` is a label model for :func:`pcseg.pipeline.frame.label_frame` (it
has ``n_labels``, ``names``, ``ids``, ``supervised``, ``unaries(features)`` and
``refit(features, labels)``). Its unary for label k at pixel s is

    U(s, k) = G(s, k) + color_weight * D_color(s, k)

where ``D_color`` is the paper's Lab Gaussian of label k (re-estimated by ``refit`` from
each labeling, :func:`fit_colors`) and ``G`` (:func:`geometric_unaries`) a geometric cost
from the pixel's normal and 3D point relative to gravity and to the frame's structure
planes (:func:`pcseg.structure.walls.find_walls`), each term in units of its noise:

floor
    ``a^2/2 + (e/sigma(z))^2/2``: ``a`` is the angle between the normal and the floor
    plane's normal in units of ``sigma_n(z)``, ``e`` the distance to the floor plane.
ceiling
    The angle to down (in units of ``ceiling_sigma_factor * sigma_n(z)``), plus a
    one-sided cost for points less than ``ceiling_min_height_m`` above the camera: any
    downward-facing surface well above eye level is ceiling, including the underside of
    a soffit below the main ceiling (so no ceiling plane is needed). A surface more than
    ``ceiling_max_tilt_deg`` from facing down (a mirror, a picture, a soffit's front)
    pays ``max_cost``.
wall-j
    The angle to, and the distance from, the wall planes of direction j, which
    :func:`pcseg.structure.walls.find_walls` decides per plane from the room's layout:
    the reference plane (the room's boundary) penalises points more than
    ``wall_front_margin_m`` in front of it or ``wall_back_margin_m`` behind it; nearer
    wall planes (a soffit, a stretch of wall standing proud) penalise both sides. This
    plane-level decision is the region evidence of the unary: a cupboard front parallel
    to a wall, in front of it, pays as far as it stands out; the CRF's colour terms and
    smoothing then make the labels follow the image. At the foot of a wall (less than
    ``skirting_m`` above the floor: a skirting board, a shadow) the walls' colour cost is
    bounded like the floor's (``floor_color_cap``) and by other's. On pictures, boards
    and doors flush with the wall (:func:`add_picture_evidence`) the wall labels pay
    ``picture_cost`` more.
other
    A constant ``other_cost``: what a pixel pays when no structure explains it. Its
    colour Gaussian is at least as broad as the colours of the whole frame.

``sigma_n(z) = normal_sigma_deg + normal_sigma_per_m * z`` and
``sigma(z) = plane_sigma_m + plane_sigma_per_m2 * z^2`` follow Kinect's noise (z the
depth). A label whose plane was not found in the frame (no floor visible, say) costs
``absent_cost`` everywhere. The label order and class ids are those of
:mod:`pcseg.structure.params`.

The per-pixel work (``G``, the capped colour costs, their sum and argmin, and the colour
refit's sums) is :mod:`pcseg.structure.unaries`: one compiled pass each, with the numpy
reference beside it.

Limits: from one frame, a large piece of furniture with no wall visible behind it or
beside it (a row of kitchen cabinets, a wardrobe filling the view) looks like a wall and
is labeled as one; pictures, boards and doors flush with a wall are `other` only where
:mod:`pcseg.structure.pictures` finds them by colour (``picture_cost``; NYU labels them
other), blinds and radiators of the wall's colour stay wall; NYU's filled-in depth (large
holes inpainted, often the ceiling and the image borders) carries no usable normals, so
such regions follow colour and smoothing.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.cloud.gravity import GravityEstimate, estimate_gravity
from pcseg.cloud.planes import angle_deg
from pcseg.crf.models import MIN_COLOR_STD
from pcseg.errors import InputError
from pcseg.structure.params import CLASS_IDS, FIRST_WALL, OTHER, StructureParams
from pcseg.structure.pictures import PictureTests, picture_block
from pcseg.structure.unaries import geometric_costs, lab_moments, structure_unaries
from pcseg.structure.walls import Wall, find_walls, horizontal_basis

if TYPE_CHECKING:
    from pcseg.crf.features import Features

log = logging.getLogger(__name__)


@dataclass
class StructureModel:
    """Label model for floor / ceiling / other / wall-1..n (see the module docstring).

    Attributes
    ----------
    gravity : pcseg.cloud.gravity.GravityEstimate
    walls : list of pcseg.structure.walls.Wall
    color_mean, color_std : (K, 3) float64
        Lab Gaussians per label (label order: floor, ceiling, other, walls).
    params : pcseg.structure.params.StructureParams
    supervised : bool
        Always False: ``label_frame`` re-estimates the colour Gaussians between rounds.
    max_walls : int
        Most wall labels this model (and the models a sequence carries it to) may hold.

    Raises
    ------
    InputError
        Colour Gaussians that are not (K, 3) finite values, K = 3 + the number of walls.
    """

    gravity: GravityEstimate
    walls: list[Wall]
    color_mean: np.ndarray
    color_std: np.ndarray
    params: StructureParams = field(default_factory=StructureParams)
    supervised: bool = False
    max_walls: int = 8
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        k = FIRST_WALL + len(self.walls)
        for name in ("color_mean", "color_std"):
            arr = np.asarray(getattr(self, name), np.float64)
            if arr.shape != (k, 3) or not np.isfinite(arr).all():
                raise InputError(f"structure model {name} has shape {arr.shape}; expected "
                                 f"({k}, 3) finite values")
            setattr(self, name, arr)

    @property
    def n_labels(self) -> int:
        """Number of labels, 3 + the number of walls."""
        return FIRST_WALL + len(self.walls)

    @property
    def names(self) -> list[str]:
        """Label names by index: floor, ceiling, other, wall-1 ..."""
        return ["floor", "ceiling", "other"] + [w.name for w in self.walls]

    @property
    def ids(self) -> list[int]:
        """Class id (:data:`pcseg.structure.params.CLASS_IDS`) of each label."""
        return [CLASS_IDS["floor"], CLASS_IDS["ceiling"], CLASS_IDS["other"]] + \
            [CLASS_IDS["wall"]] * len(self.walls)

    @property
    def wall_labels(self) -> list[int]:
        """Label indices of the walls."""
        return list(range(FIRST_WALL, self.n_labels))

    def structure_class(self, labels: np.ndarray) -> np.ndarray:
        """Label indices -> class ids (1 floor, 2 ceiling, 3 wall, 4 other, 0 invalid).

        Parameters
        ----------
        labels : (H, W) int
            Label indices, -1 where invalid.

        Returns
        -------
        (H, W) uint8
        """
        lut = np.array([0] + self.ids, dtype=np.uint8)
        return lut[np.asarray(labels) + 1]

    def class_prediction(self, labels: np.ndarray) -> np.ndarray:
        """Label indices -> class ids as the scorers take them (:mod:`pcseg.evaluation`).

        Parameters
        ----------
        labels : (H, W) int
            Label indices, -1 where invalid.

        Returns
        -------
        (H, W) int32
            :meth:`structure_class`, -1 where unlabeled.
        """
        pred = self.structure_class(labels).astype(np.int32)
        pred[np.asarray(labels) < 0] = -1
        return pred

    def geometric_unaries(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 geometric costs G(s, k) (cached per features object: a
        sequence computes them once per frame, in :meth:`for_frame` or ``track``)."""
        # The features object itself is the key (not its id, which a later object may
        # reuse once this one is freed).
        hit = self._cache.get("geom")
        if hit is not None and hit[0] is features:
            return hit[1]
        u = geometric_unaries(features, self.gravity, self.walls, self.params)
        self._cache["geom"] = (features, u)
        return u

    def unaries(self, features: Features) -> np.ndarray:
        """(H, W, K) float32 unaries of a frame's :class:`pcseg.crf.features.Features`."""
        return self.unaries_and_argmin(features)[0]

    def unaries_and_argmin(self, features: Features) -> tuple[np.ndarray, np.ndarray]:
        """The unaries and their per-pixel argmin ((H, W) int32, -1 where invalid), found
        in the same pass (see :attr:`pcseg.crf.energy.EnergyTerms.best`).

        The geometric costs are read from the cache when this frame's are there (the
        first frame's, from the model's fit); otherwise they are computed in the same
        compiled pass as the colour costs and the skirting rule, and not stored.
        """
        best = np.empty(features.valid.shape, np.int32)
        hit = self._cache.get("geom")
        geom = hit[1] if hit is not None and hit[0] is features else None
        u = structure_unaries(features, self.gravity, self.walls, self.color_mean,
                              self.color_std, self.params, geom, best)
        return u, best

    def refit(self, features: Features, labels: np.ndarray) -> StructureModel:
        """The colour Gaussians re-estimated from a labeling ((H, W) int); geometry kept."""
        mean, std = fit_colors(features.lab, labels, self.n_labels, self.color_mean,
                               self.color_std)
        return replace(self, color_mean=mean, color_std=std, _cache=self._cache)

    def for_frame(self, features: Features, gravity: GravityEstimate | None = None,
                  max_walls: int | None = None, max_match_deg: float = 25.0,
                  **options: Any) -> StructureModel:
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
        features : pcseg.crf.features.Features
            Of the new frame.
        gravity : pcseg.cloud.gravity.GravityEstimate, optional
        max_walls : int, optional
            Most wall labels after this frame; default the model's own ``max_walls`` (the
            ``--max-walls`` the sequence started with).
        max_match_deg : float
        **options
            Passed to :func:`pcseg.structure.walls.find_walls`.

        Returns
        -------
        StructureModel
            Labels of this model keep their indices in the new one.
        """
        from scipy.optimize import linear_sum_assignment

        if max_walls is None:
            max_walls = self.max_walls
        if gravity is None:
            gravity = estimate_gravity(features, prior=self.gravity.up)
        found = find_walls(features, gravity, max_walls=max_walls, **options)
        rot = _rotation_between(self.gravity.up, gravity.up)
        old = [rot @ w.direction for w in self.walls]
        up = gravity.up
        e1, e2 = horizontal_basis(up)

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
            for w in walls:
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
        geom, labels, pictures = geometric_labeling(features, gravity, walls, self.params)
        if len(walls) > n_old:
            fit_mean, fit_std = fit_colors(features.lab, labels, len(mean), mean, std)
            new = slice(FIRST_WALL + n_old, None)
            mean[new], std[new] = fit_mean[new], fit_std[new]
        model = StructureModel(gravity, walls, mean, std, self.params, max_walls=self.max_walls)
        model._cache["geom"] = (features, geom)
        model._cache["pictures"] = (features, pictures)
        return model

    def to_json(self) -> dict[str, Any]:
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
    """``v`` turned by ``angle_rad`` about ``axis`` (Rodrigues' formula)."""
    axis = axis / np.linalg.norm(axis)
    return (v * math.cos(angle_rad) + np.cross(axis, v) * math.sin(angle_rad)
            + axis * (axis @ v) * (1 - math.cos(angle_rad)))


#: G(s, k) for the labels floor, ceiling, other, walls (formulas in the module docstring):
#: :func:`pcseg.structure.unaries.geometric_costs`, under the name it had before it was
#: compiled.
geometric_unaries = geometric_costs


def add_picture_evidence(features: Features, gravity: GravityEstimate, walls: Sequence[Wall],
                         params: StructureParams, geom: np.ndarray,
                         labels: np.ndarray, found_out: np.ndarray | None = None) -> int:
    """Add ``params.picture_cost`` to the wall labels' geometric cost, in place, on the
    pictures, boards and doors flush with a wall
    (:func:`pcseg.structure.pictures.picture_mask`), and relabel those pixels by the
    new least cost.

    Parameters
    ----------
    features : pcseg.crf.features.Features
    gravity : pcseg.cloud.gravity.GravityEstimate
    walls : sequence of pcseg.structure.walls.Wall
    params : pcseg.structure.params.StructureParams
    geom : (H, W, K) float32
        Geometric costs; changed in place.
    labels : (H, W) int32
        Their argmin (-1 where invalid); changed in place.
    found_out : (H, W) bool, optional
        False on entry; set True on the pixels whose wall costs were raised.

    Returns
    -------
    int
        Number of pixels changed (0 when the rule is off or nothing is found).
    """
    if params.picture_cost <= 0 or not walls:
        return 0
    block = picture_block(features, labels, list(walls), gravity.up,
                          PictureTests(spread_factor=params.picture_spread))
    if block is None:
        return 0
    rows, cols, found = block
    # On the block of the frame that holds the pictures only (adding 0 elsewhere in it
    # changes no cost), with no gather of the found pixels' costs.
    g, lbl = geom[rows, cols], labels[rows, cols]
    g[..., FIRST_WALL:] += np.where(found, np.float32(params.picture_cost),
                                    np.float32(0))[..., None]
    lbl[found] = g.argmin(axis=2)[found]
    if found_out is not None:
        found_out[rows, cols] = found
    return int(np.count_nonzero(found))


def geometric_labeling(features: Features, gravity: GravityEstimate, walls: Sequence[Wall],
                       params: StructureParams
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The geometric costs of a frame with the picture rule applied, their labeling, and
    the pixels the rule raised.

    Parameters
    ----------
    features, gravity, walls, params
        As :func:`add_picture_evidence`.

    Returns
    -------
    geom : (H, W, K) float32
        :func:`pcseg.structure.unaries.geometric_costs`, plus ``params.picture_cost`` on
        the wall labels of the pictures' pixels.
    labels : (H, W) int32
        Their argmin, -1 where invalid.
    pictures : (H, W) bool or None
        The pixels the rule raised (None when it raised none).
    """
    labels = np.empty(features.valid.shape, np.int32)
    geom = geometric_costs(features, gravity, walls, params, labels)
    pictures = np.zeros(features.valid.shape, bool)
    found = add_picture_evidence(features, gravity, walls, params, geom, labels, pictures)
    return geom, labels, pictures if found else None


def fit_colors(lab: np.ndarray, labels: np.ndarray, n_labels: int,
               previous_mean: np.ndarray | None = None,
               previous_std: np.ndarray | None = None, min_pixels: int = 20,
               broad: Sequence[int] = (OTHER,)) -> tuple[np.ndarray, np.ndarray]:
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
        The standard deviation is at least ``pcseg.crf.models.MIN_COLOR_STD``.

    Raises
    ------
    InputError
        ``labels`` not of the image's shape, or no labeled pixel.
    """
    labels = np.asarray(labels)
    if labels.shape != lab.shape[:2]:
        raise InputError(f"labels have shape {labels.shape}; expected {lab.shape[:2]}")
    # One pass of sums over the image (compiled), no copy of the labeled pixels.
    counts, sums, sq = lab_moments(lab, labels, n_labels)
    total = int(counts.sum())
    if not total:
        raise InputError("no labeled pixel to fit colours to")
    n = np.maximum(counts, 1)[:, None]
    mean = sums / n
    std = np.sqrt(np.maximum(sq / n - mean ** 2, 0.0))
    all_mean = sums.sum(axis=0) / total
    all_std = np.sqrt(np.maximum(sq.sum(axis=0) / total - all_mean ** 2, 0.0))
    small = counts < min_pixels
    if small.any():
        if previous_mean is not None:
            mean[small], std[small] = previous_mean[small], previous_std[small]
        else:
            mean[small], std[small] = all_mean, all_std
    for k in broad:
        if 0 <= k < n_labels:
            std[k] = np.maximum(std[k], all_std)
    return mean, np.maximum(std, MIN_COLOR_STD)


def structure_model(features: Features, gravity: GravityEstimate, max_walls: int = 4,
                    params: StructureParams | None = None, **options: Any) -> StructureModel:
    """Build the structure model of one frame.

    Finds the wall directions (:func:`pcseg.structure.walls.find_walls`), labels every
    pixel by its geometric cost alone, and fits the colour Gaussians to that labeling.

    Parameters
    ----------
    features : pcseg.crf.features.Features
    gravity : pcseg.cloud.gravity.GravityEstimate
        From :func:`pcseg.cloud.gravity.estimate_gravity`.
    max_walls : int
        At most this many wall directions (labels ``wall-1`` ... ``wall-n``).
    params : pcseg.structure.params.StructureParams, optional
    **options
        Passed to :func:`pcseg.structure.walls.find_walls`.

    Returns
    -------
    StructureModel

    Raises
    ------
    InputError
        ``gravity`` not a GravityEstimate, or ``max_walls`` not an integer from 1 to 16.
    """
    if not isinstance(gravity, GravityEstimate):
        raise InputError(f"gravity is a {type(gravity).__name__}; expected a GravityEstimate "
                         "from pcseg.cloud.gravity.estimate_gravity")
    if int(max_walls) != max_walls or not 1 <= max_walls <= 16:
        raise InputError(f"max_walls is {max_walls}; expected an integer from 1 to 16")
    params = params or StructureParams()
    walls = find_walls(features, gravity, max_walls=int(max_walls), **options)
    geom, labels, pictures = geometric_labeling(features, gravity, walls, params)
    k = FIRST_WALL + len(walls)
    mean, std = fit_colors(features.lab, labels, k)
    model = StructureModel(gravity, walls, mean, std, params, max_walls=int(max_walls))
    model._cache["geom"] = (features, geom)
    # The pixels the picture rule raised, for a prior left off them (ForestPrior).
    model._cache["pictures"] = (features, pictures)
    log.info("structure: %d wall direction(s) %s; floor %s, ceiling %s", len(walls),
             [round(w.area_m2, 2) for w in walls],
             "found" if gravity.floor_plane is not None else "not found",
             "plane" if gravity.ceiling_plane is not None else "no plane")
    return model

