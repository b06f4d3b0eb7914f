"""Options shared by the applications that read labeled frames (``train``, ``eval``)."""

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


def add_frame_args(p: argparse.ArgumentParser,
                   positional: bool = True) -> argparse._ArgumentGroup:
    """Frame inputs, depth encoding, intrinsics, label kind and class merge."""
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
    g.add_argument("--depth-scale", type=float, default=1000.0,
                   help="stored depth units per metre (1000 mm, 5000 TUM, 10000 NYU labeled)")
    g.add_argument("--depth-max", type=float, default=10.0, dest="depth_max_m",
                   help="depths beyond this many metres are invalid")
    g.add_argument("--intrinsics", help="Open3D PinholeCameraIntrinsic JSON")
    for name in ("fx", "fy", "cx", "cy"):
        g.add_argument(f"--{name}", type=float, help=f"{name} in pixels (instead of --intrinsics)")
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
    """Iterator of :class:`pcseg.evaluation.training.LabeledFrame` from the frame options."""
    training.label_kind(args.labels_kind)
    return training.labeled_frames(getattr(args, "frames", ()), args.frame, args.labels_kind,
                                   common.intrinsics_from_args(args, required=False),
                                   args.depth_scale,
                                   args.depth_max_m)
