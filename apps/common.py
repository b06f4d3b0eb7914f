"""Pieces every pcseg application shares: logging set-up and the error exit."""

import argparse
import logging
import sys

from pcseg.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows defaults and keeps the examples' line breaks."""


def parser(prog, description, examples):
    return argparse.ArgumentParser(prog=prog, description=description,
                                   epilog="examples:\n" + examples, formatter_class=Formatter)


def add_logging_args(p):
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")


def setup_logging(args):
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def run(prog, func, args):
    """Call ``func(args)``; bad input becomes one line on stderr and exit code 2."""
    try:
        return func(args) or EXIT_OK
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


LABEL_MODES = ("segments", "structure")


def add_model_args(p):
    """The labeling options shared by the applications (defaults: the paper's)."""
    from pcseg.pipeline.frame import LabelConfig
    d = LabelConfig()
    m = p.add_argument_group("model")
    m.add_argument("--labels", default="segments",
                   help="segments (unsupervised or --model classes) or structure (floor, "
                        "ceiling, one label per wall direction, other; from gravity)")
    m.add_argument("--max-walls", type=int, default=4,
                   help="most wall directions (wall-1..wall-N) with --labels structure")
    m.add_argument("--solver", default=d.solver, help="icm or expansion")
    m.add_argument("--segments", type=int, default=d.segments, help="unsupervised segments K")
    m.add_argument("--model", help="class model JSON (from pcseg train) instead of segments")
    m.add_argument("--levels", type=int, default=d.levels, help="pyramid levels (1 = single scale)")
    m.add_argument("--warm-levels", type=int, default=d.warm_levels,
                   help="pyramid levels for frames with the previous frame's labels "
                        "(default: --levels; 1 reaches camera rate, about 31 ms a 640x480 "
                        "frame on one core)")
    m.add_argument("--beta", type=float, default=d.beta, help="region Potts weight")
    m.add_argument("--beta2", type=float, default=d.beta2, help="inter-scale weight")
    m.add_argument("--beta3", type=float, default=d.beta3, help="inter-frame weight")
    m.add_argument("--eps", type=float, default=d.eps,
                   help="relative Potts weight across an edge-region boundary")
    m.add_argument("--edges", default=d.edges, help="region edges: both, color, normal, none")
    m.add_argument("--pairwise", default=d.pairwise,
                   help="pairwise model: region (eq. 8), potts (eq. 5), convexity (Lai), "
                        "plane (Guan)")
    m.add_argument("--rounds", type=int, default=d.rounds,
                   help="unsupervised solve / re-estimate rounds")
    m.add_argument("--seed", type=int, default=d.seed, help="k-means seed")
    return m


def config_from_args(args):
    """LabelConfig from the options of :func:`add_model_args`."""
    from pcseg.pipeline.frame import LabelConfig
    return LabelConfig(beta=args.beta, beta2=args.beta2, beta3=args.beta3, eps=args.eps,
                       segments=args.segments, levels=args.levels, solver=args.solver,
                       rounds=args.rounds, edges=args.edges, pairwise=args.pairwise,
                       warm_levels=args.warm_levels, seed=args.seed)


def check_labels_args(args):
    """--labels is a known mode and does not clash with --model."""
    from pcseg.errors import check_choice
    check_choice("--labels mode", args.labels, LABEL_MODES)
    if args.labels == "structure" and args.model:
        raise InputError("--model and --labels structure exclude each other; the structure "
                         "labels come from gravity and the frame's planes")
    if args.max_walls < 1:
        raise InputError(f"--max-walls is {args.max_walls}; expected >= 1")


def intrinsics_from_args(args, required=True):
    """--intrinsics JSON as Intrinsics, or all four of --fx --fy --cx --cy as a tuple
    (the image size is the caller's), or None when neither is given and not required."""
    from pcseg.io import read_intrinsics
    names = ("fx", "fy", "cx", "cy")
    given = [n for n in names if getattr(args, n) is not None]
    if args.intrinsics and given:
        raise InputError("give either --intrinsics or --fx/--fy/--cx/--cy, not both")
    if args.intrinsics:
        return read_intrinsics(args.intrinsics)
    if not given and not required:
        return None
    if len(given) != 4:
        missing = ", ".join(f"--{n}" for n in names if n not in given)
        raise InputError("intrinsics are needed: give --intrinsics JSON or all of --fx --fy "
                         f"--cx --cy (missing: {missing})")
    return tuple(getattr(args, n) for n in names)


def load_model_arg(args):
    """The --model file, or None."""
    from pcseg.crf import models
    return models.load_model(args.model) if args.model else None
