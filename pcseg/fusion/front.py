"""The front door of the map: ``pcseg.map(input, ...)`` (:func:`map`)."""

from __future__ import annotations

import builtins
from pathlib import Path
from typing import Any

__all__ = ["map"]


def map(input: str | Path, out: str | Path | None = None, **options: Any) -> Any:  # noqa: A001
    """A labeled 3D map of a whole capture.

    The same work as ``pcseg map``: every frame of the sequence folder is labeled (as
    ``pcseg.label_sequence`` does) and fused into a TSDF voxel map whose surface points
    carry the label their frames agree on and a confidence. The map frame is
    gravity-aligned: z up, the floor at z = 0.

    Parameters
    ----------
    input : str or Path
        A sequence folder in any layout :func:`pcseg.open_sequence` reads.
    out : str or Path, optional
        Also write the files of ``pcseg map`` there (map.ply, map_points.ply, objects/,
        trajectory.json, poses.txt, floorplan.png, views.png, summary.json).
    **options
        Options of ``pcseg map`` by name (``labels="structure"`` (default) or
        ``"segments"``, ``voxel_size=0.02`` metres, ``depth_max``, ``fuse_every``,
        ``no_poses``, ``max_frames``, ...); ``no_progress`` defaults to True here.

    Returns
    -------
    open3d.t.geometry.TriangleMesh
        Map frame; vertex attributes ``positions``, ``colors``, ``normals``, ``label``
        (int32, index into the label names), ``confidence`` (float32), ``object``
        (int32 connected region). The label names are in ``mesh.label_names`` (a list).

    Raises
    ------
    pcseg.InputError
        For an unknown option (the valid ones are listed), bad input, or fewer than
        two usable frames.
    """
    from pcseg.errors import InputError
    from pcseg.fusion.job import build_labeled_map, map_job
    from pcseg.pipeline.options import OUT, options_of

    valid = [n for n in options_of("map") if n not in ("input", OUT)]
    unknown = sorted(builtins.set(options) - builtins.set(valid))
    if unknown:
        raise InputError(f"pcseg.map got an unknown option {unknown[0]!r}; valid options: "
                         f"{', '.join(valid)}")
    opts = {"no_progress": True, **options, "input": str(input)}
    if out is not None:
        lmap = map_job(opts, out).map
    else:
        lmap = build_labeled_map(opts)[0]
    mesh = lmap.to_open3d()
    mesh.label_names = list(lmap.names)
    return mesh
