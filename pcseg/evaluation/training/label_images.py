"""Ground-truth label images: PNGs of class ids, checked against a label kind."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError
from pcseg.evaluation.training.kinds import label_kind

__all__ = ["check_label_ids", "read_label_image"]


def check_label_ids(labels: np.ndarray, kind: str, what: str = "labels") -> np.ndarray:
    """Validate class ids against a label kind.

    Parameters
    ----------
    labels : (H, W) int
        Class ids.
    kind : str
        Label kind (:data:`~pcseg.evaluation.training.kinds.LABEL_KINDS`).
    what : str
        Name of the input for messages.

    Returns
    -------
    (H, W) int32
    """
    names = label_kind(kind)
    labels = np.asarray(labels)
    if labels.ndim != 2 or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(f"{what} have shape {labels.shape} and dtype {labels.dtype}; expected "
                         "(H, W) integer class ids")
    if labels.size:
        lo, hi = int(labels.min()), int(labels.max())
        if lo < 0 or hi >= len(names):
            bad = np.unique(labels[(labels < 0) | (labels >= len(names))])
            raise InputError(f"{what} hold class ids {', '.join(map(str, bad[:8]))} outside "
                             f"{kind}'s 0..{len(names) - 1}; expected {kind} ids (or give "
                             "another --labels-kind)")
    return labels.astype(np.int32)


def read_label_image(path: str | PathLike, kind: str | None = None,
                     what: str = "label image") -> np.ndarray:
    """Read a ground-truth label PNG of class ids (0 = unlabeled).

    Parameters
    ----------
    path : str or Path
        8- or 16-bit single-channel PNG (three equal channels are accepted).
    kind : str, optional
        Label kind to validate the ids against.
    what : str
        Name of the input for messages.

    Returns
    -------
    (H, W) int32
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r} does not exist")
    data = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise InputError(f"{what} {str(path)!r} could not be decoded as an image")
    if img.ndim == 3:
        if img.shape[2] >= 3 and all(np.array_equal(img[:, :, 0], img[:, :, c])
                                     for c in range(1, img.shape[2]) if c < 3):
            img = img[:, :, 0]
        else:
            raise InputError(f"{what} {str(path)!r} has {img.shape[2]} different channels; "
                             "expected a single-channel image of class ids")
    if img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{what} {str(path)!r} has dtype {img.dtype}; expected 8- or 16-bit ids")
    labels = img.astype(np.int32)
    return check_label_ids(labels, kind, f"{what} {str(path)!r}") if kind else labels
