"""The front door of the map: ``pcseg.map(input, ...)`` (:func:`map`)."""

from __future__ import annotations

import builtins
from pathlib import Path
from typing import Any

__all__ = ["map"]


def map(input: str | Path, out: str | Path | None = None, return_map: bool = False,  # noqa: A001
        **options: Any) -> Any:
    """A labeled 3D map of a whole capture.

    The same work as ``pcseg map``: the keyframes of the sequence folder (every
    ``fuse_every``-th frame; the frames between are not read) are labeled (as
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
    return_map : bool
        Return the :class:`pcseg.fusion.LabeledMap` instead (label ``names``,
        ``confidence``, ``alignment`` with ``map_from_world``, camera poses, ...; its
        ``to_open3d()`` is the mesh).
    **options
        Options of ``pcseg map`` by name (``labels="structure"`` (default) or
        ``"segments"``, ``voxel_size=0.02`` metres, ``depth_max``, ``fuse_every`` (the
        keyframe interval, in input frames), ``no_poses``, ``max_frames`` (input frames,
        keyframes or not), ...); ``no_progress`` defaults to True here.

    Returns
    -------
    open3d.t.geometry.TriangleMesh or pcseg.fusion.LabeledMap
        Map frame; vertex attributes ``positions``, ``colors``, ``normals``, ``label``
        (int32, index into the label names: in structure mode floor, ceiling, other,
        wall-1, ...), ``confidence`` (float32), ``object`` (int32 connected region).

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
    return lmap if return_map else lmap.to_open3d()
