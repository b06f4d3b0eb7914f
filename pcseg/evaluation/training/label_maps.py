"""Class merges from one label kind to another (:class:`LabelMap`).

A label map is a JSON file ::

    {"format": "pcseg-label-map", "version": 1, "from": "nyu13", "to": "structure",
     "map": {"3": "ceiling", "5": "floor", "12": "wall"}, "default": "other"}

(keys: source class ids or names; values: target ids or names; ``default``: the target of
every other labeled source class, or unlabeled when left out; 0 always stays 0), or the
name of a built-in one (:data:`BUILTIN_MAPS`), read by :func:`read_label_map`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from pcseg.errors import InputError
from pcseg.evaluation.training.kinds import LABEL_KINDS, UNLABELED, label_kind
from pcseg.evaluation.training.label_images import check_label_ids

__all__ = ["BUILTIN_MAPS", "LABEL_MAP_FORMAT", "LABEL_MAP_VERSION", "LabelMap", "label_map_json",
           "make_label_map", "read_label_map"]

# NYU 40 -> 13 (meta/map40to13.txt of the NYU labeled set), indexed by the 40-class id.
_MAP40TO13 = (0, 12, 5, 6, 1, 4, 9, 10, 12, 13, 6, 8, 6, 13, 10, 6, 13, 6, 7, 7, 5, 7, 3, 2,
              6, 11, 7, 7, 7, 7, 7, 7, 6, 7, 7, 7, 7, 7, 7, 6, 7)

#: Built-in label maps by name: (from kind, to kind, {source id: target id}, default).
BUILTIN_MAPS = {
    "nyu13-to-structure": ("nyu13", "structure", {3: 2, 5: 1, 12: 3}, 4),
    "nyu40-to-nyu13": ("nyu40", "nyu13", dict(enumerate(_MAP40TO13)), None),
    "nyu40-to-structure": ("nyu40", "structure",
                           {i: {3: 2, 5: 1, 12: 3}.get(c, 4) for i, c in enumerate(_MAP40TO13)
                            if i}, None),
    "synth-to-structure": ("synth", "structure", {1: 1, 2: 2, 3: 3, 4: 4}, None),
}
LABEL_MAP_FORMAT = "pcseg-label-map"
LABEL_MAP_VERSION = 1


@dataclass(frozen=True)
class LabelMap:
    """A class merge from one label kind to another.

    Attributes
    ----------
    source, target : str
        Label kinds.
    table : (N,) int32
        ``table[source id]`` = target id, for every source id of the kind (0 -> 0).
    name : str
        Where the map came from (file or built-in name), for messages and records.
    """

    source: str
    target: str
    table: np.ndarray
    name: str = "label map"

    def apply(self, labels: np.ndarray) -> np.ndarray:
        """Map an (H, W) int array of source ids to (H, W) int32 target ids (validated first)."""
        labels = check_label_ids(labels, self.source, f"labels for {self.name}")
        return self.table[labels]


def _class_id(value: object, names: tuple[str, ...], kind: str, where: str) -> int:
    if isinstance(value, bool):
        raise InputError(f"{where}: {value!r} is not a class of {kind}")
    if isinstance(value, int) or (isinstance(value, str) and value.strip().isdigit()):
        i = int(value)
        if not 0 <= i < len(names):
            raise InputError(f"{where}: class id {i} is not a class of {kind} (valid ids "
                             f"0..{len(names) - 1})")
        return i
    if isinstance(value, str):
        lookup = {n.lower().replace("_", " "): i for i, n in enumerate(names)}
        key = value.strip().lower().replace("_", " ")
        if key in lookup:
            return lookup[key]
        raise InputError(f"{where}: unknown {kind} class {value!r}; valid classes: "
                         f"{', '.join(names[1:])}")
    raise InputError(f"{where}: {value!r} is not a class id or name of {kind}")


def make_label_map(source: str, target: str, mapping: dict, default: int | str | None = None,
                   name: str = "label map") -> LabelMap:
    """A :class:`LabelMap` from a dict of source class -> target class.

    Parameters
    ----------
    source, target : str
        Label kinds.
    mapping : dict
        Source id or name -> target id or name.
    default : int or str, optional
        Target of every labeled source class not in ``mapping``; default unlabeled.
    name : str
        Where the map came from, for messages.

    Returns
    -------
    LabelMap
    """
    src, dst = label_kind(source), label_kind(target)
    if not isinstance(mapping, dict):
        raise InputError(f"{name}: \"map\" is a {type(mapping).__name__}; expected an object "
                         "of source class -> target class")
    fill = UNLABELED if default is None else _class_id(default, dst, target, f"{name} default")
    table = np.full(len(src), fill, dtype=np.int32)
    table[UNLABELED] = UNLABELED
    for k, v in mapping.items():
        table[_class_id(k, src, source, f"{name} key")] = _class_id(v, dst, target,
                                                                    f"{name} value of {k!r}")
    return LabelMap(source, target, table, name)


def read_label_map(spec: str | PathLike) -> LabelMap:
    """A label map from a JSON file or the name of a built-in one.

    Parameters
    ----------
    spec : str or Path
        Path of a JSON label map (format in the module docstring) or a key of
        :data:`BUILTIN_MAPS`.

    Returns
    -------
    LabelMap
    """
    spec = str(spec)
    if spec in BUILTIN_MAPS:
        source, target, mapping, default = BUILTIN_MAPS[spec]
        return make_label_map(source, target, mapping, default, spec)
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"label map {spec!r} is neither a file nor a built-in map; built-in "
                         f"maps: {', '.join(BUILTIN_MAPS)}")
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"label map file {spec!r} is not JSON: {exc}") from None
    where = f"label map file {spec!r}"
    if not isinstance(data, dict) or data.get("format") != LABEL_MAP_FORMAT:
        raise InputError(f"{where} is not a pcseg label map (expected \"format\": "
                         f"\"{LABEL_MAP_FORMAT}\")")
    if data.get("version") != LABEL_MAP_VERSION:
        raise InputError(f"{where} has version {data.get('version')!r}; this pcseg reads "
                         f"version {LABEL_MAP_VERSION}")
    for key in ("from", "to", "map"):
        if key not in data:
            raise InputError(f"{where} has no {key!r}; expected \"from\", \"to\" and \"map\"")
    return make_label_map(data["from"], data["to"], data["map"], data.get("default"), where)


def label_map_json(label_map: LabelMap) -> dict:
    """The JSON file contents of a :class:`LabelMap` (every source id listed)."""
    dst = LABEL_KINDS[label_map.target]
    return {"format": LABEL_MAP_FORMAT, "version": LABEL_MAP_VERSION,
            "from": label_map.source, "to": label_map.target,
            "map": {str(i): dst[t] for i, t in enumerate(label_map.table) if i}}
