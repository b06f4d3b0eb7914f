"""``pcseg map``: a labeled 3D map of a whole capture (TSDF mesh with per-vertex labels).

The work is :func:`pcseg.fusion.map_job`; this module parses the command line (options
declared in :mod:`pcseg.pipeline.options`, command ``map``) and maps the outcome to the
exit status.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pcseg.apps import common

EXAMPLES = """\
  # 7-Scenes with its poses: floor, ceiling, wall-1..N and other on one mesh
  pcseg map ../shared/data/sevenscenes_redkitchen --out out/kitchen_map

  # Redwood frames through RGB-D odometry alone, 1 cm voxels, label colours in the PLYs
  pcseg map ../shared/data/redwood_livingroom1/clean_micro211 --no-poses \\
      --voxel-size 0.01 --ply-colors labels --out out/living_map

  # faster: read, label and fuse every 3rd frame and the last, unsupervised segments
  pcseg map captures/room --fuse-every 3 --labels segments --out out/room_map

  # every frame: slower, for sparse captures of a few frames a second
  pcseg map captures/room --fuse-every 1 --out out/room_map_all
"""


def build_parser() -> argparse.ArgumentParser:
    return common.command_parser(
        "map", "Label every frame of an RGB-D sequence (as pcseg sequence does) and fuse the "
        "frames into one labeled TSDF map: a mesh whose vertices carry the label their frames "
        "agree on and a confidence, in a gravity-aligned frame (z up, floor at z = 0).",
        EXAMPLES)


def run(args: argparse.Namespace) -> int:
    from pcseg.fusion.job import map_job
    return map_job(common.job_options(args), args.out).exit_status


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg map", run, args)


if __name__ == "__main__":
    sys.exit(main())
