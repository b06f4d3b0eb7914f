"""Options shared by the commands that read labeled frames (``train``, ``eval``).

The depth and camera options are the declared ones of ``pcseg label``
(:mod:`pcseg.pipeline.options`); the frames themselves are read by
:func:`pcseg.evaluation.training.labeled_frames`.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator

from pcseg.apps import common
from pcseg.errors import InputError
from pcseg.evaluation import training

FRAME_FORMS = """\
Frames are given as folders (positional) and/or --frame COLOR DEPTH LABELS triples:
  - a frame folder holds rgb*/color*.png, depth*.png (of several, the *filled* one) and
    label*.png (of several, the one naming the kind, e.g. label13 for nyu13);
  - a sequence folder holds color/ (or rgb/), depth/ and labels/ with images of the same
    names, as written by pcseg.synth.write_sequence;
  - a folder's intrinsics.json (Open3D PinholeCameraIntrinsic) overrides --intrinsics.
Label images hold class ids of --labels-kind (0 = unlabeled): """ + ", ".join(
    f"{k} ({len(v) - 1} classes)" for k, v in training.LABEL_KINDS.items()) + "."

#: The declared options of ``pcseg label`` that say how to read a frame's files.
FRAME_OPTIONS = ("depth_scale", "depth_max", "intrinsics", "fx", "fy", "cx", "cy")


def add_frame_args(p: argparse.ArgumentParser,
                   positional: bool = True) -> argparse._ArgumentGroup:
    """Frame inputs, label kind and class merge, depth encoding and intrinsics.

    Parameters
    ----------
    p : argparse.ArgumentParser
    positional : bool
        Also the frame folders as positional arguments (``frames``).

    Returns
    -------
    argparse._ArgumentGroup
        The "labeled frames" section of ``p``'s ``--help``.
    """
    g = p.add_argument_group("labeled frames")
    if positional:
        g.add_argument("frames", nargs="*", metavar="FRAMES",
                       help="frame folders or sequence folders (see below)")
    g.add_argument("--frame", nargs=3, action="append", default=[],
                   metavar=("COLOR", "DEPTH", "LABELS"),
                   help="one frame as three files (repeatable)")
    g.add_argument("--labels-kind", default="nyu13",
                   help="class ids of the label images: " + ", ".join(training.LABEL_KINDS))
    g.add_argument("--merge", metavar="MAP",
                   help="merge classes first: a label-map JSON file or a built-in map ("
                   + ", ".join(training.BUILTIN_MAPS) + ")")
    common.add_declared(g, "label", FRAME_OPTIONS)
    return g


def label_map_from_args(args: argparse.Namespace) -> training.LabelMap | None:
    """The --merge label map (checked against --labels-kind), or None."""
    training.label_kind(args.labels_kind)
    if not args.merge:
        return None
    lm = training.read_label_map(args.merge)
    if lm.source != args.labels_kind:
        raise InputError(f"--merge {args.merge} maps {lm.source} labels but --labels-kind is "
                         f"{args.labels_kind}")
    return lm


def frames_from_args(args: argparse.Namespace) -> Iterator[training.LabeledFrame]:
    """The labeled frames of the frame options (checked now, read while iterating)."""
    from pcseg.pipeline.options import intrinsics_from_options
    training.label_kind(args.labels_kind)
    return training.labeled_frames(getattr(args, "frames", ()), args.frame, args.labels_kind,
                                   intrinsics_from_options(args, required=False),
                                   args.depth_scale, args.depth_max)
