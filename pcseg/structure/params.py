"""Label layout and parameters of the structure model.

Label order is ``floor, ceiling, other, wall-1, ..., wall-n``: "other" comes before the
walls so that a sequence can add wall directions without renumbering existing labels
(:meth:`pcseg.structure.model.StructureModel.for_frame`). Class ids (:data:`CLASS_IDS`)
are 1 floor, 2 ceiling, 3 wall (every wall label), 4 other, as in :mod:`pcseg.synth`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcseg.errors import InputError

FLOOR, CEILING, OTHER = 0, 1, 2
"""Label indices of floor, ceiling and other."""
FIRST_WALL = 3
"""Label index of ``wall-1``; wall ``j`` (from 0) is label ``FIRST_WALL + j``."""
CLASS_IDS = {"floor": 1, "ceiling": 2, "wall": 3, "other": 4}
"""Class id of each structure class (the same numbering as :data:`pcseg.synth.CLASS_NAMES`)."""


@dataclass
class StructureParams:
    """Weights and noise levels of the structure unaries.

    The defaults were chosen on synthetic rooms and by leave-one-frame-out over the
    labeled NYU frames (``benchmarks/structure_accuracy.py --loo``).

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
        are on it.
    wall_back_margin_m : float
        Points up to this far behind the reference plane are on it too; farther behind
        (a window recess with its blinds, a niche) they pay like points in front.
    ceiling_max_tilt_deg : float
        Surfaces whose normal is more than this from straight down are not ceiling
        (vertical mirrors and pictures high up, the front of a soffit), whatever the
        normal noise.
    other_cost : float
        Constant geometric cost of "other".
    absent_cost : float
        Cost of a label whose plane is not in the frame.
    color_weight : float
        Weight of the Lab Gaussian term.
    color_cap : float
        Upper bound of the colour term (so that a badly lit patch of wall is not pushed
        to "other" by colour alone).
    floor_color_cap : float
        The same bound for the floor label: times ``color_weight`` it stays below
        ``other_cost``, so colour alone does not take a pixel on the floor plane off
        the floor.
    skirting_m : float
        Pixels less than this far above the floor plane have their wall labels' colour
        term bounded by ``floor_color_cap`` too: the foot of a wall (a skirting board,
        sockets, a shadow at the floor) differs in colour from the paint, and colour
        alone must not take it off the wall plane; nor more than the "other" label's
        colour term there (when few pixels are "other", its Gaussian takes a dark
        board's colour). 0 disables. Chosen on synthetic rooms 8-23 (0.10, 0.15 and
        0.20 m within 0.0003 of each other; NYU unchanged).
    ceiling_min_height_m : float
        Downward-facing surfaces at least this far above the camera count as ceiling.
    max_cost : float
        Upper bound of each geometric term.
    picture_cost : float
        Added to the wall labels' geometric cost on pictures, boards and doors flush with
        a wall (regions on a wall plane whose colour lies outside the wall's spread,
        enclosed by it, of picture to door size: :func:`pcseg.structure.pictures.picture_mask`).
        0 disables. Chosen on synthetic rooms 8-23 and 24 rooms with six pictures each
        (seeds 100-123): 12, 18 and 24 within 0.0001 on 8-23, 18 best on the others.
    picture_spread : float
        A wall pixel's Lab distance to its wall's median, in units of the wall's robust
        spread, above which it may be part of such a region (2.5, 3 and 4 within 0.0002
        of each other on the same rooms).

    Raises
    ------
    InputError
        A parameter that is negative or not finite, or a zero ``normal_sigma_deg`` or
        ``plane_sigma_m``.
    """

    normal_sigma_deg: float = 6.0
    normal_sigma_per_m: float = 3.0
    ceiling_sigma_factor: float = 2.0
    plane_sigma_m: float = 0.03
    plane_sigma_per_m2: float = 0.001
    wall_front_margin_m: float = 0.1
    wall_back_margin_m: float = 0.05
    ceiling_max_tilt_deg: float = 60.0
    other_cost: float = 6.0
    absent_cost: float = 40.0
    color_weight: float = 2.0
    color_cap: float = 12.0
    floor_color_cap: float = 2.0
    skirting_m: float = 0.1
    ceiling_min_height_m: float = 0.3
    max_cost: float = 50.0
    picture_cost: float = 18.0
    picture_spread: float = 3.0

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"structure parameter {name} is {v}; expected a number >= 0")
        if self.normal_sigma_deg <= 0 or self.plane_sigma_m <= 0:
            raise InputError("structure normal_sigma_deg and plane_sigma_m must be positive")
