"""Synthetic indoor RGB-D frames with exact ground truth, for testing and benchmarking.

In data-flow order: :mod:`~pcseg.synth.classes` holds the class and instance ids,
:mod:`~pcseg.synth.seeds` the seeded random streams that make everything deterministic,
:mod:`~pcseg.synth.room` builds a random furnished room as a labelled triangle mesh
(:func:`make_room`), :mod:`~pcseg.synth.camera` places cameras in it (Kinect intrinsics,
poses, handheld trajectories), :mod:`~pcseg.synth.noise` is the Kinect-like corruption,
:mod:`~pcseg.synth.textures` the procedural surface colours, :mod:`~pcseg.synth.render`
ray-casts one frame with exact labels (:func:`render_frame`), and
:mod:`~pcseg.synth.sequence` renders and writes whole sequences (:func:`make_sequence`,
:func:`write_sequence`); :mod:`~pcseg.synth.checks` holds their shared argument checks.
:mod:`~pcseg.synth.box_room` is a second, analytic generator: one view of a plain box
room with a fixed wall numbering and every camera angle a parameter, for exact tests.

Typical use::

    from pcseg import synth
    for sf in synth.make_sequence(seed=3, n_frames=30, width=320, height=240):
        sf.frame.depth_m, sf.classes, sf.instances, sf.normals, sf.up_camera
    synth.write_sequence("out/synth3", synth.make_sequence(3, 30))
"""

from __future__ import annotations

from pcseg.synth.box_room import BoxRoom, box_room
from pcseg.synth.camera import camera_pose, kinect_intrinsics, look_at, make_trajectory
from pcseg.synth.classes import (
    CEILING,
    CEILING_INSTANCE,
    CLASS_NAMES,
    FLOOR,
    FLOOR_INSTANCE,
    OTHER,
    UNLABELED,
    WALL,
)
from pcseg.synth.noise import NoiseModel
from pcseg.synth.render import SynthFrame, render_frame
from pcseg.synth.room import FLOOR_PATTERNS, ROOM_SHAPES, Box, Room, make_room
from pcseg.synth.sequence import make_sequence, write_sequence

__all__ = [
    "UNLABELED", "FLOOR", "CEILING", "WALL", "OTHER", "CLASS_NAMES",
    "FLOOR_INSTANCE", "CEILING_INSTANCE",
    "ROOM_SHAPES", "FLOOR_PATTERNS", "Box", "Room", "make_room",
    "kinect_intrinsics", "camera_pose", "look_at", "make_trajectory",
    "NoiseModel",
    "SynthFrame", "render_frame",
    "make_sequence", "write_sequence",
    "BoxRoom", "box_room",
]
