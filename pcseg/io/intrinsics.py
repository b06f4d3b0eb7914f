"""Pinhole camera intrinsics: the :class:`Intrinsics` record and its Open3D JSON file.

Values are validated when an :class:`Intrinsics` is made: finite numbers, a positive
image size, a positive ``fx`` and a non-zero ``fy`` that give a field of view between
:data:`MIN_FOV_DEG` and :data:`MAX_FOV_DEG` degrees, a pixel aspect ``|fy| / fx`` within
:data:`MAX_ASPECT` of 1, and a principal point inside the image or at most
:data:`PRINCIPAL_MARGIN` of its size outside. A file's matrix must be a pinhole camera
matrix (bottom row ``0 0 1``). Every problem raises :class:`pcseg.errors.InputError`
naming the value and what was expected.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError

__all__ = ["Intrinsics", "read_intrinsics", "MIN_FOV_DEG", "MAX_FOV_DEG", "MAX_ASPECT",
           "PRINCIPAL_MARGIN"]

log = logging.getLogger(__name__)

#: Narrowest field of view accepted (degrees, per axis): a long telephoto lens.
MIN_FOV_DEG = 0.5
#: Widest field of view accepted (degrees, per axis): beyond it a pinhole model is no
#: longer what the camera did (a fisheye needs undistorting first).
MAX_FOV_DEG = 170.0
#: Largest ratio between the two focal lengths (non-square pixels).
MAX_ASPECT = 4.0
#: How far outside the image the principal point may be, as a fraction of its size.
PRINCIPAL_MARGIN = 0.25


def _fov_deg(focal_px: float, size_px: int) -> float:
    return math.degrees(2.0 * math.atan(size_px / (2.0 * abs(focal_px))))


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics in pixels.

    Attributes
    ----------
    width, height : int
        Image size the intrinsics belong to.
    fx, fy : float
        Focal lengths in pixels. ``fy`` may be negative (ICL-NUIM's flipped-y
        convention): the cloud's y axis then points up instead of down.
    cx, cy : float
        Principal point in pixels.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            v = getattr(self, name)
            number = isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
            try:
                f = float(v) if number else float("nan")
            except OverflowError:
                f = float("nan")
            if not np.isfinite(f):
                raise InputError(f"intrinsics {name} is {v!r}; expected a finite number")
            object.__setattr__(self, name, f)
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise InputError(f"intrinsics {name} is {v!r}; "
                                 "expected a whole number of pixels")
            object.__setattr__(self, name, int(v))
        if self.fx <= 0:
            raise InputError(f"intrinsics fx is {self.fx}; expected a positive focal length")
        if self.fy == 0:
            raise InputError("intrinsics fy is 0; expected a non-zero focal length")
        if self.width <= 0 or self.height <= 0:
            raise InputError(f"intrinsics size is {self.width}x{self.height}; "
                             "expected positive")
        for name, focal, size in (("fx", self.fx, self.width), ("fy", self.fy, self.height)):
            fov = _fov_deg(focal, size)
            if not MIN_FOV_DEG <= fov <= MAX_FOV_DEG:
                raise InputError(
                    f"intrinsics {name} is {focal:g} pixels for an image of {size} pixels: a "
                    f"field of view of {fov:.3g} degrees; expected {MIN_FOV_DEG:g} to "
                    f"{MAX_FOV_DEG:g} (|{name}| between "
                    f"{size / (2 * math.tan(math.radians(MAX_FOV_DEG / 2))):.3g} and "
                    f"{size / (2 * math.tan(math.radians(MIN_FOV_DEG / 2))):.3g})")
        aspect = abs(self.fy) / self.fx
        if not 1 / MAX_ASPECT <= aspect <= MAX_ASPECT:
            raise InputError(f"intrinsics |fy| / fx is {aspect:.3g} (fx {self.fx:g}, fy "
                             f"{self.fy:g}); expected between {1 / MAX_ASPECT:g} and "
                             f"{MAX_ASPECT:g}")
        for name, c, size in (("cx", self.cx, self.width), ("cy", self.cy, self.height)):
            margin = PRINCIPAL_MARGIN * size
            if not -margin <= c <= size + margin:
                raise InputError(f"intrinsics {name} is {c:g}; expected a principal point in "
                                 f"the image (0..{size} pixels, at most {margin:g} outside)")

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) float64 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """Intrinsics for the same camera at another image size.

        Parameters
        ----------
        width, height : int
            The new image size in pixels.

        Returns
        -------
        Intrinsics
            Focal lengths scaled by the size ratio; the principal point maps pixel
            centres (``(c + 0.5) * s - 0.5``).
        """
        sx, sy = width / self.width, height / self.height
        return Intrinsics(width, height, self.fx * sx, self.fy * sy,
                          (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)

    def to_json(self) -> dict[str, Any]:
        """Open3D PinholeCameraIntrinsic JSON (column-major ``intrinsic_matrix``)."""
        return {"width": self.width, "height": self.height,
                "intrinsic_matrix": [self.fx, 0.0, 0.0, 0.0, self.fy, 0.0,
                                     self.cx, self.cy, 1.0]}


def read_intrinsics(path: str | Path) -> Intrinsics:
    """Read Open3D PinholeCameraIntrinsic JSON.

    Parameters
    ----------
    path : str or Path
        JSON with ``width``, ``height`` and a column-major 9-element ``intrinsic_matrix``.

    Returns
    -------
    Intrinsics

    Raises
    ------
    InputError
        A missing or unreadable file, a matrix that is not a pinhole camera matrix
        (bottom row ``0 0 1``, no ``K[1][0]``), or implausible values (see the module).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"intrinsics file {str(path)!r} does not exist")
    if not path.is_file():
        raise InputError(f"intrinsics {str(path)!r} is not a regular file")
    try:
        data = json.loads(path.read_text())
        matrix = data["intrinsic_matrix"]
        if not isinstance(matrix, list) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in matrix):
            raise ValueError("intrinsic_matrix must be a list of numbers")
        m = [float(v) for v in matrix]
        if not all(isinstance(data[k], int) and not isinstance(data[k], bool)
                   for k in ("width", "height")):
            raise ValueError("width and height must be whole numbers")
        width, height = data["width"], data["height"]
    except (ValueError, KeyError, TypeError, OverflowError, RecursionError) as exc:
        raise InputError(f"intrinsics file {str(path)!r} is not Open3D PinholeCameraIntrinsic "
                         "JSON (expected width, height and a 9-element column-major "
                         f"intrinsic_matrix): {exc}") from None
    if len(m) != 9:
        raise InputError(f"intrinsics file {str(path)!r} has an intrinsic_matrix of {len(m)} "
                         "elements; expected 9")
    # Column-major: m[2], m[5], m[8] are the bottom row K[2][0], K[2][1], K[2][2].
    if not (m[8] == 1.0 and m[2] == 0.0 and m[5] == 0.0 and m[1] == 0.0):
        raise InputError(f"intrinsics file {str(path)!r}: intrinsic_matrix is not a pinhole "
                         "camera matrix (column-major [fx, 0, 0, s, fy, 0, cx, cy, 1]); its "
                         f"bottom row is {m[2]:g} {m[5]:g} {m[8]:g}, expected 0 0 1, and K[1][0] "
                         f"is {m[1]:g}, expected 0")
    if m[3] != 0.0:
        log.warning("intrinsics file %r has a skew of %g; it is ignored", str(path), m[3])
    try:
        return Intrinsics(width, height, m[0], m[4], m[6], m[7])
    except InputError as exc:
        raise InputError(f"intrinsics file {str(path)!r}: {exc}") from None
