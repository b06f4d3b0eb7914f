"""How a label is shown: its colour (a fixed palette) and its display name.

Label conventions: labels are int32 ids ``0 .. K-1`` and ``-1`` marks an invalid or
unlabeled pixel, drawn in :data:`INVALID_RGB` (dark grey).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from pcseg.errors import InputError
from pcseg.output.checks import check_labels

__all__ = ["INVALID_RGB", "colorize", "label_name", "label_palette", "palette_with_invalid"]

INVALID_RGB = (64, 64, 64)

# Sasha Trubetskoy's 20 distinct colours, with black in place of the near-white beige.
_PALETTE_RGB = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (67, 99, 216), (245, 130, 49),
    (145, 30, 180), (66, 212, 244), (240, 50, 230), (191, 239, 69), (250, 190, 212),
    (70, 153, 144), (220, 190, 255), (154, 99, 36), (0, 0, 0), (128, 0, 0),
    (170, 255, 195), (128, 128, 0), (255, 216, 177), (0, 0, 117), (169, 169, 169),
], dtype=np.uint8)


def label_palette(n_labels: int) -> np.ndarray:
    """Fixed, visually distinct colours for label ids ``0 .. n_labels-1``.

    Parameters
    ----------
    n_labels : int

    Returns
    -------
    palette : (n_labels, 3) uint8
        RGB. The first 20 are hand-picked; later ones step the hue by the golden ratio
        with alternating saturation and value, so the same id always gets the same colour.
    """
    if int(n_labels) != n_labels or n_labels < 0:
        raise InputError(f"n_labels is {n_labels}; expected a non-negative integer")
    n_labels = int(n_labels)
    if n_labels <= len(_PALETTE_RGB):
        return _PALETTE_RGB[:n_labels].copy()
    k = np.arange(len(_PALETTE_RGB), n_labels)
    hsv = np.stack([(k * 0.618033988749895 % 1.0) * 180,
                    np.where(k % 2, 255, 170), np.where(k % 3, 230, 160)], axis=-1)
    extra = cv2.cvtColor(hsv.astype(np.uint8)[None], cv2.COLOR_HSV2RGB)[0]
    return np.concatenate([_PALETTE_RGB, extra])


def palette_with_invalid(labels: np.ndarray) -> np.ndarray:
    """The palette of a checked label map, indexed by ``label + 1``.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid (already checked, :func:`check_labels`).

    Returns
    -------
    palette : (K + 1, 3) uint8
        Row 0 is :data:`INVALID_RGB`, row ``k + 1`` the colour of label ``k``, for the
        largest label ``K - 1`` in ``labels``.
    """
    n = int(labels.max()) + 1 if labels.size else 0
    return np.concatenate([np.array([INVALID_RGB], np.uint8), label_palette(max(n, 0))])


def colorize(labels: np.ndarray) -> np.ndarray:
    """Paint a label map with :func:`label_palette`.

    Parameters
    ----------
    labels : (H, W) int32
        Label ids, -1 where invalid.

    Returns
    -------
    rgb : (H, W, 3) uint8
        Palette colours; :data:`INVALID_RGB` where ``labels == -1``.
    """
    labels = check_labels(labels)
    return palette_with_invalid(labels)[labels + 1]


def label_name(names: Sequence[str] | Mapping[int, str] | None, label: int) -> str:
    """Display name of ``label``.

    Parameters
    ----------
    names : sequence or mapping of str, optional
        Label names by id.
    label : int

    Returns
    -------
    name : str
        ``"unlabeled"`` for a negative label, ``names[label]`` when there is one, else
        ``"label k"``.
    """
    if label < 0:
        return "unlabeled"
    try:
        return str(names[label])  # type: ignore[index]
    except (TypeError, IndexError, KeyError):
        return f"label {label}"
