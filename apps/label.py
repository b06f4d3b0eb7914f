"""``pcseg label``: label one RGB-D frame and write the labeled cloud and pictures.

The work is :func:`pcseg.pipeline.jobs.label_frame_job`; this module parses the command
line (options declared in :mod:`pcseg.pipeline.options`) and maps the outcome to the exit
status.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence

from pcseg.apps import common
from pcseg.pipeline.jobs import label_frame_job

EXAMPLES = """\
  # the NYU frame shipped with pcseg (depth in 0.1 mm), alpha-expansion, per-region PLYs
  pcseg label --color data_samples/nyu_0001/rgb.png \\
      --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --solver expansion \\
      --per-region --out out/nyu_0001

  # a TUM frame (depth / 5000) with intrinsics on the command line, 8 segments
  pcseg label --color rgb.png --depth depth.png --depth-scale 5000 \\
      --fx 525 --fy 525 --cx 319.5 --cy 239.5 --segments 8 --out out/tum

  # run again into the same --out: the earlier run's files (regions/, ...) are all replaced
  pcseg label --color rgb.png --depth depth.png --intrinsics cam.json --out out/nyu_0001

  # with a trained class model instead of unsupervised segments
  pcseg label --color c.png --depth d.png --intrinsics cam.json --model nyu13.json --out out/m

  # structure labels (floor, ceiling, wall-1..n, other) from gravity, with views.png,
  # structure.glb / structure.ply plane patches, legend.json and a wall/floor check
  pcseg label --color data_samples/nyu_0001/rgb.png \\
      --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --labels structure --out out/s
"""


def _wrap(text: str) -> str:
    """The description in lines of --help's width (the formatter keeps line breaks)."""
    return textwrap.fill(text, 88)


def build_parser() -> argparse.ArgumentParser:
    return common.command_parser(
        "label", _wrap("Label one RGB-D frame with the multi-scale CRF of Hamedani & Harati (2014) "
        "and write labels.png, overlay.png, cloud.ply, render.png and summary.json into "
        "--out. The files are written into a temporary folder beside --out that replaces it "
        "when complete: an earlier pcseg output in --out is replaced as a whole, a folder "
        "that is not a pcseg output is refused unless --overwrite, and an interrupted run "
        "leaves --out as it was."), EXAMPLES)


def run(args: argparse.Namespace) -> int:
    result = label_frame_job(common.job_options(args), args.out)
    return result.exit_status


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg label", run, args)


if __name__ == "__main__":
    sys.exit(main())
