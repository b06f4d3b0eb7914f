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
        alone must not take it off the wall plane. 0 disables. Chosen on synthetic rooms
        8-23 (0.10, 0.15 and 0.20 m within 0.0003 of each other; NYU unchanged).
    ceiling_min_height_m : float
        Downward-facing surfaces at least this far above the camera count as ceiling.
    max_cost : float
        Upper bound of each geometric term.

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

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"structure parameter {name} is {v}; expected a number >= 0")
        if self.normal_sigma_deg <= 0 or self.plane_sigma_m <= 0:
            raise InputError("structure normal_sigma_deg and plane_sigma_m must be positive")
