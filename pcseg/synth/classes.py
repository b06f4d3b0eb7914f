"""Class and instance ids of the synthetic ground truth, in one place.

Every generator of :mod:`pcseg.synth` (:func:`pcseg.synth.make_room` and
:func:`pcseg.synth.box_room`) labels pixels with these ids; :mod:`pcseg.structure` uses the
same numbering for its structure classes.

Classes
    :data:`CLASS_NAMES`: 0 unlabeled (no surface), 1 floor, 2 ceiling, 3 wall,
    4 other (furniture and objects).
Instances (of :class:`pcseg.synth.Room`)
    0 none, :data:`FLOOR_INSTANCE` 1 floor, :data:`CEILING_INSTANCE` 2 ceiling, then one
    id per wall (in footprint order), then one id per box (furniture, objects on
    furniture, pictures on walls).
"""

from __future__ import annotations

UNLABELED, FLOOR, CEILING, WALL, OTHER = 0, 1, 2, 3, 4
CLASS_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")
"""Class names indexed by class id."""

FLOOR_INSTANCE, CEILING_INSTANCE = 1, 2
"""Instance ids of the floor and the ceiling of a :class:`pcseg.synth.Room`."""
