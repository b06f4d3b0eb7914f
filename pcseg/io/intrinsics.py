"""Pinhole camera intrinsics: the :class:`Intrinsics` record and its Open3D JSON file.

Values are validated when an :class:`Intrinsics` is made (finite numbers, a positive
``fx``, a non-zero ``fy``, a positive image size); every problem raises
:class:`pcseg.errors.InputError` naming the value and what was expected.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pcseg.errors import InputError

__all__ = ["Intrinsics", "read_intrinsics"]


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
    return Intrinsics(width, height, m[0], m[4], m[6], m[7])
