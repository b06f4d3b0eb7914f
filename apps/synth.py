"""``pcseg synth``: write a synthetic RGB-D sequence with exact ground truth.

The room, trajectory and rendering are :func:`pcseg.synth.make_sequence`, the files
:func:`pcseg.synth.write_sequence`; this module parses the command line.
"""

from __future__ import annotations

import argparse
import sys

from pcseg.apps import common
from pcseg.errors import EXIT_OK, InputError

EXAMPLES = """\
  pcseg synth --seed 0 --frames 30 --out out/synth          # 640x480, Kinect-like noise
  pcseg synth --seed 7 --frames 5 --width 320 --height 240 --no-noise --out out/clean
  pcseg sequence out/synth --format redwood --out out/synth_labels
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``pcseg synth`` parser."""
    p = common.parser("pcseg synth", "Ray-cast a furnished room (Open3D RaycastingScene) along "
                      "a handheld camera trajectory and write colour, depth (uint16 mm), class "
                      "and instance labels, intrinsics.json and trajectory.log.", EXAMPLES)
    p.add_argument("--seed", type=int, default=0, help="room, trajectory and noise seed")
    p.add_argument("--frames", type=int, default=10, help="number of frames")
    p.add_argument("--width", type=int, default=640, help="image width in pixels")
    p.add_argument("--height", type=int, default=480, help="image height in pixels")
    p.add_argument("--no-noise", action="store_true", help="exact depth, noise-free colour")
    p.add_argument("--out", required=True, help="output folder")
    common.add_logging_args(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Render and write the sequence; the exit code."""
    from pcseg import synth
    if args.frames < 1:
        raise InputError(f"--frames is {args.frames}; expected >= 1")
    frames = synth.make_sequence(args.seed, args.frames, width=args.width, height=args.height,
                                 noise=not args.no_noise)
    synth.write_sequence(args.out, frames)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """``pcseg synth`` with ``argv`` (default ``sys.argv[1:]``); the exit code."""
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg synth", run, args)


if __name__ == "__main__":
    sys.exit(main())
