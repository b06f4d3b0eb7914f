"""Label kinds: the class names of each kind of ground-truth label image.

A label kind (:data:`LABEL_KINDS`) names the class ids of a label image, 0 = unlabeled:

- ``nyu13``: NYU Depth v2 13 classes (Handa et al.), 1 bed .. 13 window;
- ``nyu40``: NYU Depth v2 40 classes (Gupta et al.), 1 wall .. 40 otherprop;
- ``structure``: 1 floor, 2 ceiling, 3 wall, 4 other;
- ``synth``: the classes of :mod:`pcseg.synth` (the same ids as ``structure``).
"""

from __future__ import annotations

from pcseg.errors import check_choice

__all__ = ["LABEL_KINDS", "NYU13_NAMES", "NYU40_NAMES", "STRUCTURE_NAMES", "SYNTH_NAMES",
           "UNLABELED", "label_kind"]

NYU13_NAMES = ("unlabeled", "bed", "books", "ceiling", "chair", "floor", "furniture",
               "objects", "picture", "sofa", "table", "tv", "wall", "window")
NYU40_NAMES = ("unlabeled", "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door",
               "window", "bookshelf", "picture", "counter", "blinds", "desk", "shelves",
               "curtain", "dresser", "pillow", "mirror", "floor mat", "clothes", "ceiling",
               "books", "refridgerator", "television", "paper", "towel", "shower curtain",
               "box", "whiteboard", "person", "night stand", "toilet", "sink", "lamp",
               "bathtub", "bag", "otherstructure", "otherfurniture", "otherprop")
STRUCTURE_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")
# pcseg.synth.CLASS_NAMES, repeated: importing pcseg.synth would load the renderer.
SYNTH_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")

#: Label kind -> class names indexed by class id (0 = unlabeled).
LABEL_KINDS = {"nyu13": NYU13_NAMES, "nyu40": NYU40_NAMES, "structure": STRUCTURE_NAMES,
               "synth": SYNTH_NAMES}
UNLABELED = 0


def label_kind(name: str) -> tuple[str, ...]:
    """Class names of a label kind (raises :class:`InputError` listing the valid kinds).

    Parameters
    ----------
    name : str

    Returns
    -------
    tuple of str
        Indexed by class id; entry 0 is ``"unlabeled"``.
    """
    check_choice("label kind", name, LABEL_KINDS)
    return LABEL_KINDS[name]

