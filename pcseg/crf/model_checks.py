"""Bounds on a class-model file's contents, checked before a model is built from it.

A model file is user input: :func:`check_model_data` refuses, with one
:class:`pcseg.errors.InputError`, more than :data:`MAX_CLASSES` classes, class ids that are
not whole numbers in ``0..MAX_CLASS_ID`` (the 16-bit label PNG stores ``id + 1``), means and
standard deviations that are not three finite real numbers (``true`` is not a number here),
and standard deviations outside :data:`COLOR_STD_RANGE` / :data:`NORMAL_STD_RANGE` (a
sigma of 1e-300 makes every unary infinite). :func:`pcseg.crf.models.load_model` calls it
on the parsed JSON.
"""

from __future__ import annotations

import math
from typing import Any

from pcseg.errors import InputError

__all__ = ["MAX_CLASSES", "MAX_CLASS_ID", "MAX_NAME_CHARS", "COLOR_MEAN_RANGE",
           "NORMAL_MEAN_RANGE", "COLOR_STD_RANGE", "NORMAL_STD_RANGE", "check_model_data"]

#: Most classes a model file may declare (NYU's 894 raw classes map to 40 or 13).
MAX_CLASSES = 256
#: Largest class id: outputs store ``id + 1`` in 16-bit label PNGs.
MAX_CLASS_ID = 65534
#: Longest class name.
MAX_NAME_CHARS = 200
#: Valid (inclusive) ranges of the Gaussians' parameters. Lab colour is L 0..100 and a, b
#: about -128..127; normals are unit vectors, so their means lie in -1..1 (rounding aside).
COLOR_MEAN_RANGE = (-1000.0, 1000.0)
NORMAL_MEAN_RANGE = (-2.0, 2.0)
COLOR_STD_RANGE = (1e-3, 1e4)
NORMAL_STD_RANGE = (1e-4, 1e2)

_RANGES = {"color_mean": COLOR_MEAN_RANGE, "color_std": COLOR_STD_RANGE,
           "normal_mean": NORMAL_MEAN_RANGE, "normal_std": NORMAL_STD_RANGE}


def _real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_model_data(data: Any, where: str = "model file") -> None:
    """Refuse a parsed class-model file whose classes are out of bounds.

    Parameters
    ----------
    data : object
        The parsed JSON. Only ``classes`` is checked here (its presence and the other
        keys are the loader's); keys a class does not have are left to the loader too.
    where : str
        The file, as messages name it (``"model file 'm.json'"``).

    Raises
    ------
    InputError
        Naming the class (by position) and the value.
    """
    classes = data.get("classes") if isinstance(data, dict) else None
    if not isinstance(classes, list):
        return
    if len(classes) > MAX_CLASSES:
        raise InputError(f"{where} declares {len(classes)} classes; expected at most "
                         f"{MAX_CLASSES}")
    for i, c in enumerate(classes):
        what = f"{where}: class {i}"
        if not isinstance(c, dict):
            raise InputError(f"{what} is {type(c).__name__}; expected an object with id, name "
                             "and the Gaussians")
        if "id" in c:
            cid = c["id"]
            if isinstance(cid, bool) or not isinstance(cid, int) or \
                    not 0 <= cid <= MAX_CLASS_ID:
                raise InputError(f"{what} has id {cid!r}; expected a whole number in "
                                 f"0..{MAX_CLASS_ID}")
        if "name" in c and (not isinstance(c["name"], str) or len(c["name"]) > MAX_NAME_CHARS):
            raise InputError(f"{what} has name {str(c['name'])[:40]!r}; expected text of at "
                             f"most {MAX_NAME_CHARS} characters")
        for key, (low, high) in _RANGES.items():
            if key not in c:
                continue
            v = c[key]
            if not (isinstance(v, list) and len(v) == 3 and all(_real(x) for x in v)):
                raise InputError(f"{what} has {key} {str(v)[:60]}; expected 3 numbers")
            try:
                values = [float(x) for x in v]
            except OverflowError:
                values = [math.inf]
            if not all(math.isfinite(x) and low <= x <= high for x in values):
                kind = "positive finite" if low > 0 else "finite"
                raise InputError(f"{what} has {key} {v}; expected {kind} numbers in "
                                 f"{low:g}..{high:g}")
    # Components of one class share its id: pcseg train writes "wall#1", "wall#2", ...
    ids = [(c["id"], str(c.get("name", "")).split("#")[0]) if "#" in str(c.get("name", ""))
           else (c["id"], i) for i, c in enumerate(classes) if "id" in c]
    if len({cid for cid, _ in ids}) != len(set(ids)):
        raise InputError(f"{where} has repeated class ids; expected one class per id (or "
                         "components name#1, name#2, ... of one class)")
