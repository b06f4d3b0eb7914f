"""Argument checks shared by the camera, rendering and sequence modules of pcseg.synth.

Each raises :class:`pcseg.InputError` with a message naming the argument and what was
expected, so that the commands report bad input without a traceback.
"""

from __future__ import annotations

import numpy as np

from pcseg.errors import InputError
from pcseg.synth.room import Room


def check_room(room: object) -> None:
    """Raise InputError unless ``room`` is a :class:`pcseg.synth.Room`."""
    if not isinstance(room, Room):
        raise InputError(f"room is a {type(room).__name__}; expected a pcseg.synth.Room "
                         "(see make_room)")


def check_count(n: object, name: str) -> int:
    """``n`` as an int; InputError unless it is a positive integer (not a bool)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"{name} is {n!r}; expected a positive integer")
    return int(n)


def check_pose(pose: object) -> np.ndarray:
    """``pose`` as a (4, 4) float64 rigid camera-to-world transform, or InputError."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InputError(f"pose has shape {pose.shape}; expected (4, 4) camera-to-world")
    if not np.all(np.isfinite(pose)):
        raise InputError("pose contains non-finite values; expected a finite rigid transform")
    if not np.allclose(pose[3], [0, 0, 0, 1], atol=1e-9):
        raise InputError(f"pose last row is {pose[3].tolist()}; expected [0, 0, 0, 1]")
    r = pose[:3, :3]
    err = np.abs(r.T @ r - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(r) < 0:
        raise InputError(f"pose rotation is not a proper rotation (|R^T R - I| = {err:.2g}, "
                         f"det = {np.linalg.det(r):.3g}); expected a rigid transform")
    return pose
