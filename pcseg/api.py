"""The Python front door: :func:`label` one frame, :func:`label_sequence` a capture.

Arrays in, a :class:`LabelResult` out, with the options of the ``pcseg label`` and
``pcseg sequence`` commands as keywords::

    import pcseg
    r = pcseg.label(color, depth_m, (fx, fy, cx, cy), labels="structure")
    r.labels          # (H, W) int32, -1 where there is no label
    r.names           # label names, r.labels' values index them
    r.to_open3d()     # open3d.t.geometry.PointCloud with an Int32 "label" attribute
    r.save("out/frame")   # the files `pcseg label` writes

The stages underneath are :mod:`pcseg.io` (frames), :mod:`pcseg.pipeline` (cloud ->
features -> energy -> multi-scale solve) and :mod:`pcseg.output` (files).
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, Union

import numpy as np

from pcseg.errors import InputError
from pcseg.io import Frame, Intrinsics, read_intrinsics
from pcseg.pipeline import FrameResult, LabelConfig, label_frame
from pcseg.pipeline.modes import mode_model, sequence_config, structure_model_maker
from pcseg.pipeline.options import SEQUENCE_MAX_WALLS, check_labels_options, check_option_values

if TYPE_CHECKING:
    import open3d as o3d

#: What :func:`label` takes as intrinsics.
IntrinsicsLike = Union[Intrinsics, "tuple[float, float, float, float]", str, PathLike, Any]


@dataclass
class LabelResult:
    """One labeled frame.

    Attributes
    ----------
    labels : (H, W) int32
        Output label per pixel (trained components merged into their classes), -1 where
        the pixel has no label (no depth or no normal).
    names : list of str
        ``names[k]`` is the name of label ``k``.
    frame : pcseg.io.Frame
        The input as metres and intrinsics.
    result : pcseg.pipeline.FrameResult
        Everything computed: cloud, features, model, energy and its parts, timings.
    gravity : pcseg.cloud.gravity.GravityEstimate or None
        With ``labels="structure"``.
    index : int or None
        Position in the sequence (for :func:`label_sequence`).
    flicker : float or None
        Fraction of pixels whose label differs from the warped previous labels
        (:func:`label_sequence`, from the second frame on).
    options : dict
        The inputs as summary.json records them (``labels``, ``model``, ...).
    config : pcseg.pipeline.LabelConfig
        The parameters used.
    """

    labels: np.ndarray
    names: list[str]
    frame: Frame
    result: FrameResult
    gravity: Any = None
    index: int | None = None
    flicker: float | None = None
    options: dict[str, Any] = field(default_factory=dict, repr=False)
    config: LabelConfig | None = field(default=None, repr=False)

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels that have a label."""
        return self.labels >= 0

    @property
    def points(self) -> np.ndarray:
        """(N, 3) float32, metres: the labeled pixels' 3D points in the camera frame
        (x right, y down, z forward), in raster order."""
        return self.result.cloud.points[self.valid]

    @property
    def point_labels(self) -> np.ndarray:
        """(N,) int32: the label of each of :attr:`points`."""
        return self.labels[self.valid]

    @property
    def normals(self) -> np.ndarray:
        """(N, 3) float32: unit normals of :attr:`points`, facing the camera."""
        return self.result.cloud.normals[self.valid]

    @property
    def colors(self) -> np.ndarray:
        """(N, 3) uint8 RGB: the photo's colour of each of :attr:`points`."""
        return self.frame.color[self.valid]

    @property
    def energy(self) -> float:
        """The CRF energy of the labeling (see :mod:`pcseg.crf.energy`)."""
        return self.result.energy

    def label_counts(self) -> dict[str, int]:
        """Pixels per label name."""
        counts = np.bincount(self.point_labels, minlength=len(self.names))
        return {name: int(c) for name, c in zip(self.names, counts)}

    def to_open3d(self) -> o3d.t.geometry.PointCloud:
        """The labeled points as an ``open3d.t.geometry.PointCloud``.

        Returns
        -------
        open3d.t.geometry.PointCloud
            ``positions`` (N, 3) Float32 metres, ``colors`` (N, 3) Float32 in [0, 1],
            ``normals`` (N, 3) Float32 and ``label`` (N, 1) Int32.
        """
        import open3d as o3d
        pcd = o3d.t.geometry.PointCloud()
        pcd.point.positions = o3d.core.Tensor(np.ascontiguousarray(self.points, np.float32))
        pcd.point.colors = o3d.core.Tensor((self.colors / 255.0).astype(np.float32))
        pcd.point.normals = o3d.core.Tensor(np.ascontiguousarray(self.normals, np.float32))
        pcd.point.label = o3d.core.Tensor(self.point_labels.astype(np.int32).reshape(-1, 1))
        return pcd

    def save(self, folder: str | PathLike, per_region: bool = False,
             min_region_points: int = 500, render: bool = True,
             overwrite: bool = False, ply_colors: str = "photo") -> dict[str, Any]:
        """Write the files ``pcseg label`` writes into ``folder``, as one folder.

        labels.png, overlay.png, cloud.ply, render.png (or, in structure mode, views.png,
        structure.glb / .ply and legend.json), regions/ with ``per_region`` and
        summary.json (written last).

        Parameters
        ----------
        folder : path
        per_region : bool
            Also write one PLY per connected labeled region of at least
            ``min_region_points`` points.
        min_region_points : int
        render : bool
            Render the offscreen pictures (needs Open3D's offscreen renderer).
        overwrite : bool
            Replace ``folder`` even if it is a non-empty folder that is not a pcseg output
            (an earlier pcseg output is always replaced as a whole).
        ply_colors : {"photo", "labels"}
            The PLY files' vertex colours: the photo's, or pcseg's palette colour of each
            point's label (so that any viewer shows the labeling).

        Returns
        -------
        dict
            What was written (the ``outputs`` of summary.json) and a ``render_error``
            when rendering failed.
        """
        from pcseg.output.frame_files import save_frame

        if min_region_points < 1:
            raise InputError(f"min_region_points is {min_region_points}; expected >= 1")
        return save_frame(Path(folder), self.frame, self.result, gravity=self.gravity,
                          per_region=per_region, min_region_points=min_region_points,
                          render=render, inputs=self.options, config=self.config,
                          timings=dict(self.result.timings_ms), overwrite=overwrite,
                          ply_colors=ply_colors)


def as_intrinsics(intrinsics: IntrinsicsLike, width: int, height: int) -> Intrinsics:
    """Intrinsics of a ``width`` x ``height`` image from any of the accepted forms.

    Parameters
    ----------
    intrinsics : Intrinsics, (fx, fy, cx, cy), Open3D PinholeCameraIntrinsic or path
        A tuple or an Open3D object are taken as pixels of this image; a path is an
        Open3D PinholeCameraIntrinsic JSON file.
    width, height : int
        The image size.

    Returns
    -------
    Intrinsics
    """
    if isinstance(intrinsics, Intrinsics):
        return intrinsics
    if isinstance(intrinsics, (str, PathLike)):
        return read_intrinsics(intrinsics)
    if hasattr(intrinsics, "intrinsic_matrix") and hasattr(intrinsics, "width"):
        k = np.asarray(intrinsics.intrinsic_matrix, dtype=np.float64)
        return Intrinsics(int(intrinsics.width), int(intrinsics.height), k[0, 0], k[1, 1],
                          k[0, 2], k[1, 2])
    try:
        values = [float(v) for v in intrinsics]
    except (TypeError, ValueError):
        values = []
    if len(values) != 4:
        raise InputError(f"intrinsics is {intrinsics!r}; expected (fx, fy, cx, cy) in pixels, "
                         "a pcseg.Intrinsics, an open3d.camera.PinholeCameraIntrinsic or the "
                         "path of its JSON file")
    return Intrinsics(width, height, *values)


def depth_in_metres(depth: np.ndarray, depth_scale: float | None = None,
                    depth_max_m: float = 10.0) -> np.ndarray:
    """Depth as (H, W) float32 metres, 0 where missing or beyond ``depth_max_m``.

    Parameters
    ----------
    depth : (H, W) float metres, or integer units with ``depth_scale``
    depth_scale : float, optional
        Units per metre of integer depth (1000 millimetres, 5000 TUM, 10000 NYU).
    depth_max_m : float

    Returns
    -------
    (H, W) float32
    """
    from pcseg.io import check_metres, depth_to_metres

    depth = np.asarray(depth)
    if depth_scale is None:
        # Checked here, before depth_max_m turns depths in the wrong unit into holes.
        check_metres(depth, how="convert it (depth / 1000 for millimetres, 5000 TUM, "
                     "10000 NYU) or pass depth_scale=1000")
        # NaN marks missing depth in many float sources (Open3D, ROS): a hole, as 0 is.
        depth = np.where(np.isnan(depth), 0.0, depth)
        depth_scale = 1.0
    return depth_to_metres(depth, depth_scale, depth_max_m)


def _config(options: dict[str, Any], func: Callable) -> LabelConfig:
    """The LabelConfig of ``**options``; an unknown name lists every keyword of ``func``."""
    names = set(LabelConfig.__dataclass_fields__)
    unknown = sorted(set(options) - names)
    if unknown:
        own = [p.name for p in inspect.signature(func).parameters.values()
               if p.kind is inspect.Parameter.KEYWORD_ONLY]
        raise InputError(f"unknown option {unknown[0]!r}; valid options: "
                         f"{', '.join(sorted(names | set(own)))}")
    check_option_values(options)  # the ranges of the command line (rounds <= 100, ...)
    return LabelConfig(**options)


def _model(model: Any, labels: str, max_walls: int):
    check_labels_options(SimpleNamespace(labels=labels, model=model, max_walls=max_walls))
    if isinstance(model, (str, PathLike)):
        from pcseg.crf.forest import load_label_model  # a forest (.npz) or Gaussians (JSON)
        return load_label_model(model)
    return model


def label(color: np.ndarray, depth: np.ndarray, intrinsics: IntrinsicsLike, *,
          labels: str = "segments", model: Any = None, max_walls: int = 4,
          prev_labels: np.ndarray | None = None, depth_scale: float | None = None,
          depth_max_m: float = 10.0, name: str = "frame", **options: Any) -> LabelResult:
    """Label one RGB-D frame.

    Parameters
    ----------
    color : (H, W, 3) uint8
        RGB colour.
    depth : (H, W) float, metres
        0 (or NaN) where there is no measurement. Integer depth (for example uint16
        millimetres) needs ``depth_scale``.
    intrinsics : (fx, fy, cx, cy), pcseg.Intrinsics, open3d.camera.PinholeCameraIntrinsic
        or the path of an Open3D intrinsics JSON.
    labels : {"segments", "structure"}
        Unsupervised segments (or the classes of ``model``), or floor / ceiling /
        wall-1..N / other from gravity.
    model : pcseg.crf.models.ClassModel or path, optional
        A class model from ``pcseg train``.
    max_walls : int
        Most wall directions with ``labels="structure"``.
    prev_labels : (H, W) int, optional
        The previous frame's labels (-1 none), for the inter-frame term (``beta3``).
    depth_scale : float, optional
        Units per metre of integer ``depth``.
    depth_max_m : float
        Depths beyond this many metres are holes.
    name : str
        The frame's name in messages and the summary.
    **options
        Any field of :class:`pcseg.pipeline.LabelConfig`: ``solver``, ``segments``,
        ``levels``, ``warm_levels``, ``beta``, ``beta2``, ``beta3``, ``eps``, ``edges``,
        ``pairwise``, ``rounds``, ``seed``, ...

    Returns
    -------
    LabelResult

    Raises
    ------
    pcseg.InputError
        For input that does not fit (shapes, units, unknown options), with what was
        observed and what was expected.
    """
    t0 = time.perf_counter()
    config = _config(options, label)
    model_path = str(model) if isinstance(model, (str, PathLike)) else None
    model = _model(model, labels, max_walls)
    frame = _frame(color, depth, intrinsics, depth_scale, depth_max_m, name)
    read_ms = (time.perf_counter() - t0) * 1e3
    prev = None
    if prev_labels is not None:
        prev = np.asarray(prev_labels)
        if prev.shape != frame.shape:
            raise InputError(f"prev_labels are {prev.shape[1]}x{prev.shape[0]} but the frame "
                             f"is {frame.shape[1]}x{frame.shape[0]}")
        prev = prev.astype(np.int32)
    mode = mode_model(frame, config, labels, model, max_walls)
    result = label_frame(frame, config, model=mode.model, prev_labels=prev, inputs=mode.inputs)
    result.timings_ms = {"read": read_ms, **result.timings_ms, **mode.timings_ms}
    gravity = mode.gravity
    out_labels, names = result.output_labels()
    used = {"labels": labels, "model": model_path, "depth_scale": depth_scale,
            "depth_max_m": depth_max_m}
    return LabelResult(out_labels, names, frame, result, gravity, options=used,
                       config=config)


def _frame(color, depth, intrinsics, depth_scale, depth_max_m, name) -> Frame:
    from pcseg.io import check_frame

    color = np.asarray(color)
    depth_arr = np.asarray(depth)
    if depth_arr.ndim != 2:
        raise InputError(f"depth has shape {depth_arr.shape}; expected (H, W)")
    h, w = depth_arr.shape
    intr = as_intrinsics(intrinsics, w, h)
    depth_m = depth_in_metres(depth_arr, depth_scale, depth_max_m)
    check_frame(color, depth_m, intr)
    return Frame(np.ascontiguousarray(color), depth_m, intr, name=name)


def label_sequence(source: str | PathLike | Iterable[Frame], *, labels: str = "segments",
                   model: Any = None, max_walls: int = SEQUENCE_MAX_WALLS,
                   clique: str = "warped",
                   later_rounds: int = 1, use_poses: bool = True, start: int = 0,
                   max_frames: int | None = None, format: str = "auto",
                   intrinsics: str | PathLike | None = None, depth_scale: float | None = None,
                   depth_max_m: float = 10.0, color_glob: str | None = None,
                   depth_glob: str | None = None, **options: Any) -> Iterator[LabelResult]:
    """Label a capture frame by frame, each frame tied to the previous frame's labels.

    Parameters
    ----------
    source : path or iterable of pcseg.io.Frame
        A sequence folder in any layout :func:`pcseg.io.open_sequence` reads (``format``,
        ``intrinsics``, ``depth_scale``, ``color_glob``, ``depth_glob`` and
        ``depth_max_m`` as for ``pcseg sequence``), or frames.
    labels, model
        As for :func:`label`.
    max_walls : int
        Most wall directions with ``labels="structure"``, added as the sequence comes to
        see them (default 8; :func:`label`'s is 4).
    clique : {"warped", "same-pixel", "none"}
        Inter-frame cliques.
    later_rounds : int
        Unsupervised rounds for the frames after the first.
    use_poses : bool
        Use the layout's poses (False: RGB-D odometry).
    start, max_frames : int
        Which frames to label.
    **options
        Any field of :class:`pcseg.pipeline.LabelConfig`.

    Yields
    ------
    LabelResult
        With ``index`` and ``flicker`` set.
    """
    from itertools import islice

    from pcseg.pipeline import label_sequence as run_sequence

    config = _config(options, label_sequence)
    model = _model(model, labels, max_walls)
    config = sequence_config(config, labels)
    if start < 0 or (max_frames is not None and max_frames < 1):
        raise InputError(f"start is {start} and max_frames {max_frames}; expected start >= 0 "
                         "and max_frames >= 1")
    if isinstance(source, (str, PathLike)):
        from pcseg.io import open_sequence
        extra = {k: v for k, v in (("depth_scale", depth_scale), ("color_glob", color_glob),
                                   ("depth_glob", depth_glob)) if v is not None}
        frames: Iterable[Frame] = open_sequence(source, format, depth_max_m=depth_max_m,
                                                intrinsics=intrinsics, **extra)
    else:
        frames = source
    stop = None if max_frames is None else start + max_frames
    make_model = structure_model_maker(config, max_walls, prior=model) \
        if labels == "structure" else None
    steps = run_sequence(islice(iter(frames), start, stop), config, clique,
                         model=None if make_model else model,
                         later_rounds=later_rounds, use_poses=use_poses, make_model=make_model)
    used = {"labels": labels, "clique": clique, "depth_max_m": depth_max_m}
    return (_step_result(step, start, used, config) for step in steps)


def _step_result(step, start: int, used: dict[str, Any], config: LabelConfig) -> LabelResult:
    out_labels, names = step.result.output_labels()
    gravity = getattr(step.result.model, "gravity", None)
    flicker = float(step.flicker) if np.isfinite(step.flicker) else None
    return LabelResult(out_labels, names, step.frame, step.result, gravity,
                       index=step.index + start, flicker=flicker, options=used, config=config)
