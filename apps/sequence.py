"""``pcseg sequence``: label a whole capture frame by frame with inter-frame cliques.

The work is :func:`pcseg.pipeline.jobs.label_sequence_job`; this module parses the command
line (options declared in :mod:`pcseg.pipeline.options`) and maps the outcome to the exit
status.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence

from pcseg.apps import common
from pcseg.pipeline.jobs import label_sequence_job

EXAMPLES = """\
  # 7-Scenes (format detected), warped inter-frame cliques, full outputs every 25 frames
  pcseg sequence ../shared/data/sevenscenes_redkitchen --every 25 --out out/kitchen

  # the paper's same-pixel cliques on a Redwood folder, first 50 frames
  pcseg sequence ../shared/data/redwood_livingroom1/clean_micro211 --clique same-pixel \\
      --max-frames 50 --out out/redwood

  # camera rate on one core: later frames solved at full resolution only
  pcseg sequence ../shared/data/sevenscenes_redkitchen --warm-levels 1 --no-progress \
      --out out/kitchen_fast

  # a plain pair of folders
  pcseg sequence captures/ --format folders --color-glob 'rgb/*.png' \\
      --depth-glob 'depth/*.png' --depth-scale 1000 --intrinsics cam.json --out out/c
"""


def _wrap(text: str) -> str:
    """The description in lines of --help's width (the formatter keeps line breaks)."""
    return textwrap.fill(text, 88)


def build_parser() -> argparse.ArgumentParser:
    return common.command_parser(
        "sequence", _wrap("Label every frame of an RGB-D sequence in order, tying each frame to "
        "the previous frame's labels (beta3), and write per-frame labels (labels/NNNNNN.png, "
        "NNNNNN the frame's index in the listed sequence: a skipped frame leaves a gap), a "
        "sequence summary and a label-over-time strip. The frames stream into a temporary "
        "folder beside --out that replaces it when complete (an earlier pcseg output as a "
        "whole; a folder that is not a pcseg output only with --overwrite). Ctrl-C or SIGTERM "
        "puts the frames done in place with summary.json saying \"status\": \"interrupted\" "
        "and the frame it stopped at."), EXAMPLES)


def run(args: argparse.Namespace) -> int:
    result = label_sequence_job(common.job_options(args), args.out)
    return result.exit_status


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg sequence", run, args)


if __name__ == "__main__":
    sys.exit(main())
