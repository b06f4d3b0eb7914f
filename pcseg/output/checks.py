"""Argument checks shared by the output writers: shapes and dtypes of arrays, label maps.

Each raises :class:`pcseg.errors.InputError` naming what was observed and what was
expected, so a bad array fails before any file is written.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from pcseg.errors import InputError

__all__ = ["BOOL", "FLOAT", "INT", "UINT8", "check_array", "check_labels"]

# dtype kind letters or dtype names accepted by check_array
INT, UINT8, FLOAT, BOOL = ("i", "u"), ("uint8",), ("f",), ("b",)


def check_array(name: str, arr: object, shape: Sequence[int | str], dtypes: Collection[str],
                what: str) -> np.ndarray:
    """Return ``arr`` as an array after checking its shape and dtype.

    Parameters
    ----------
    name : str
        What the array is, as the caller knows it (``"colors"``).
    arr : array_like
    shape : sequence of int or str
        Ints must match; strings allow any size and are printed as is (``("H", "W", 3)``).
    dtypes : collection of str
        Accepted numpy dtype kind letters (``"f"``) or dtype names (``"uint8"``).
    what : str
        The expected dtype as the message names it (``"uint8 RGB"``).

    Returns
    -------
    arr : ndarray
        ``np.asarray(arr)``, not copied.
    """
    arr = np.asarray(arr)
    ok = (arr.ndim == len(shape)
          and (arr.dtype.kind in dtypes or arr.dtype.name in dtypes)
          and all(isinstance(e, str) or e == o for e, o in zip(shape, arr.shape)))
    if not ok:
        expected = "(" + ", ".join(map(str, shape)) + ")"
        raise InputError(f"{name} has shape {arr.shape} and dtype {arr.dtype}; "
                         f"expected {expected} {what}")
    return arr


def check_labels(labels: object, name: str = "labels") -> np.ndarray:
    """A label map as int32, after checking its shape and range.

    Parameters
    ----------
    labels : (H, W) int
        Label ids ``>= 0``, -1 for an invalid or unlabeled pixel.
    name : str
        What the map is, for the message.

    Returns
    -------
    labels : (H, W) int32
        Not copied when already int32.
    """
    labels = check_array(name, labels, ("H", "W"), INT, "integer")
    if labels.size and (labels.min() < -1 or labels.max() > np.iinfo(np.int32).max):
        raise InputError(f"{name} range from {labels.min()} to {labels.max()}; expected label "
                         "ids >= 0 and -1 for invalid pixels")
    return labels.astype(np.int32, copy=False)
