"""Labeled RGB-D frames: a frame with its ground-truth label image, read from disk.

:func:`labeled_frames` reads frame folders, sequence folders and explicit
(colour, depth, labels) triples lazily, one :class:`LabeledFrame` at a time.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from pcseg.errors import InputError
from pcseg.evaluation.training.kinds import label_kind
from pcseg.evaluation.training.label_images import read_label_image
from pcseg.evaluation.training.label_maps import LabelMap
from pcseg.io.frame import Frame, load_frame
from pcseg.io.images import COLOR_SUFFIXES, read_depth_raw
from pcseg.io.intrinsics import Intrinsics, read_intrinsics

__all__ = ["LabeledFrame", "frame_folder_files", "labeled_frames", "load_labeled_frame"]


@dataclass
class LabeledFrame:
    """An RGB-D frame with its ground truth.

    Attributes
    ----------
    frame : pcseg.io.frame.Frame
    labels : (H, W) int32
        Class ids of ``kind``, 0 = unlabeled.
    kind : str
        Label kind of ``labels``.
    """

    frame: Frame
    labels: np.ndarray
    kind: str

    def __post_init__(self) -> None:
        if self.labels.shape != self.frame.shape:
            h, w = self.frame.shape
            raise InputError(f"labels of {self.frame.name} are {self.labels.shape[1]}x"
                             f"{self.labels.shape[0]} but the frame is {w}x{h}; expected the "
                             "same size")

    @property
    def name(self) -> str:
        """The frame's name."""
        return self.frame.name

    def merged(self, label_map: LabelMap | None) -> LabeledFrame:
        """The same frame with its labels mapped through a :class:`LabelMap`."""
        if label_map is None:
            return self
        if label_map.source != self.kind:
            raise InputError(f"{label_map.name} maps {label_map.source} labels but "
                             f"{self.name} has {self.kind} labels")
        return LabeledFrame(self.frame, label_map.apply(self.labels), label_map.target)


def load_labeled_frame(color_path: str | PathLike, depth_path: str | PathLike,
                       labels_path: str | PathLike, kind: str,
                       intrinsics: Intrinsics | str | PathLike | tuple[float, ...],
                       depth_scale: float = 1000.0, depth_max_m: float = 10.0,
                       name: str | None = None) -> LabeledFrame:
    """Read a colour / depth / label-image triple.

    Parameters
    ----------
    color_path, depth_path, labels_path : str or Path
    kind : str
        Label kind of the label image.
    intrinsics : pcseg.io.intrinsics.Intrinsics or str or Path or (fx, fy, cx, cy)
        Rescaled when given for another size of the same aspect ratio; a tuple of four
        numbers (pixels) is taken as belonging to the image's own size.
    depth_scale : float
        Stored depth units per metre.
    depth_max_m : float
        Depths beyond this many metres are invalid.
    name : str, optional
        Name of the frame (default: from the colour file).

    Returns
    -------
    LabeledFrame
    """
    label_kind(kind)
    if isinstance(intrinsics, tuple):
        h, w = read_depth_raw(depth_path).shape
        intrinsics = Intrinsics(w, h, *intrinsics)
    frame = load_frame(color_path, depth_path, intrinsics, depth_scale, depth_max_m)
    if name:
        frame.name = name
    labels = read_label_image(labels_path, kind)
    return LabeledFrame(frame, labels, kind)


_COLOR_RE = re.compile(r"^(rgb|color|colour|image)", re.I)
_DEPTH_RE = re.compile(r"^depth", re.I)
_LABEL_RE = re.compile(r"^labels?", re.I)
_KIND_DIGITS = {"nyu13": "13", "nyu40": "40"}


def _pick(files: list[Path], what: str, folder: Path,
          prefer: Sequence[str] = ()) -> Path | None:
    if len(files) == 1:
        return files[0]
    if not files:
        return None
    for token in prefer:
        hits = [f for f in files if token in f.name.lower()]
        if len(hits) == 1:
            return hits[0]
    raise InputError(f"frame folder {str(folder)!r} has several {what} files "
                     f"({', '.join(f.name for f in files)}); give the frame as "
                     "--frame COLOR DEPTH LABELS instead")


def frame_folder_files(folder: str | PathLike, kind: str) -> tuple[Path, Path, Path]:
    """(colour, depth, labels) paths of a frame folder.

    A frame folder holds one colour image (name starting with rgb, color, colour or image),
    one depth image (depth*; of several, the one with "filled" in its name) and one label
    image (label*; of several, the one naming the kind's class count, e.g. label13 for
    nyu13). Ambiguous or missing files raise :class:`InputError` naming them.

    Parameters
    ----------
    folder : str or Path
        The frame folder.
    kind : str
        Label kind, which picks among several label images.

    Returns
    -------
    color, depth, labels : Path
    """
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.is_file())
    colors = [p for p in files if _COLOR_RE.match(p.name) and p.suffix.lower() in COLOR_SUFFIXES]
    depths = [p for p in files if _DEPTH_RE.match(p.name)
              and p.suffix.lower() in (".png", ".pgm", ".npy", ".tif", ".tiff")]
    labels = [p for p in files if _LABEL_RE.match(p.name) and p.suffix.lower() == ".png"]
    picked = (_pick(colors, "colour", folder), _pick(depths, "depth", folder, ("filled",)),
              _pick(labels, "label", folder, tuple(filter(None, [_KIND_DIGITS.get(kind)]))))
    missing = [w for w, p in zip(("colour (rgb*.png)", "depth (depth*.png)",
                                  "labels (label*.png)"), picked) if p is None]
    if missing:
        raise InputError(f"frame folder {str(folder)!r} has no {', no '.join(missing)}; it "
                         f"holds {', '.join(f.name for f in files) or 'nothing'}")
    return picked


def _folder_intrinsics(folder: str | PathLike,
                       default: Intrinsics | tuple | None) -> Intrinsics | tuple:
    js = Path(folder) / "intrinsics.json"
    if js.is_file():
        return read_intrinsics(js)
    if default is None:
        raise InputError(f"no intrinsics for {str(folder)!r}: it has no intrinsics.json; give "
                         "--intrinsics or --fx --fy --cx --cy")
    return default


def _sequence_subdirs(folder: str | PathLike) -> tuple[Path, Path, Path] | None:
    subs = {p.name.lower(): p for p in Path(folder).iterdir() if p.is_dir()}
    color = next((subs[n] for n in ("color", "rgb", "image") if n in subs), None)
    depth = subs.get("depth")
    labels = subs.get("labels") or subs.get("label")
    return (color, depth, labels) if color and depth and labels else None


def labeled_frames(paths: Sequence[str | PathLike] = (),
                   triples: Sequence[Sequence[str | PathLike]] = (), kind: str = "nyu13",
                   intrinsics: Intrinsics | tuple[float, ...] | None = None,
                   depth_scale: float = 1000.0,
                   depth_max_m: float = 10.0) -> Iterator[LabeledFrame]:
    """Labeled frames from folders and explicit triples, read lazily in order.

    Parameters
    ----------
    paths : sequence of str or Path
        Frame folders (:func:`frame_folder_files`) or sequence folders with ``color/``
        (or ``rgb/``), ``depth/`` and ``labels/`` subfolders of images paired by name (the
        layout of :func:`pcseg.synth.write_sequence`). A folder's ``intrinsics.json``
        overrides ``intrinsics``.
    triples : sequence of (color, depth, labels)
        Explicit file triples (need ``intrinsics``).
    kind : str
        Label kind of the label images.
    intrinsics : pcseg.io.intrinsics.Intrinsics or (fx, fy, cx, cy), optional
        A tuple is taken as belonging to each image's own size.
    depth_scale : float
        Stored depth units per metre.
    depth_max_m : float
        Depths beyond this many metres are invalid.

    Returns
    -------
    iterator of LabeledFrame
        Every path is checked at the call; images are read while iterating.
    """
    label_kind(kind)
    jobs = []
    for p in paths:
        p = Path(p)
        if not p.is_dir():
            raise InputError(f"frame folder {str(p)!r} does not exist or is not a folder")
        subs = _sequence_subdirs(p)
        intr = _folder_intrinsics(p, intrinsics)
        if subs:
            cdir, ddir, ldir = subs
            depths = {f.stem: f for f in ddir.iterdir() if f.is_file()}
            labels = {f.stem: f for f in ldir.iterdir() if f.suffix.lower() == ".png"}
            colors = sorted(f for f in cdir.iterdir() if f.suffix.lower() in COLOR_SUFFIXES)
            pairs = [(c, depths[c.stem], labels[c.stem]) for c in colors
                     if c.stem in depths and c.stem in labels]
            if not pairs:
                raise InputError(f"sequence folder {str(p)!r} has no colour image with a depth "
                                 "and a label image of the same name")
            jobs += [(c, d, lab, intr, f"{p.name}/{c.stem}") for c, d, lab in pairs]
        else:
            c, d, lab = frame_folder_files(p, kind)
            jobs.append((c, d, lab, intr, p.name))
    for t in triples:
        if len(t) != 3:
            raise InputError(f"--frame takes COLOR DEPTH LABELS; got {len(t)} paths")
        if intrinsics is None:
            raise InputError("frames given as COLOR DEPTH LABELS need --intrinsics or "
                             "--fx --fy --cx --cy")
        jobs.append((*t, intrinsics, Path(t[0]).stem))
    if not jobs:
        raise InputError("no frames given; expected frame folders or COLOR DEPTH LABELS triples")

    def frames() -> Iterator[LabeledFrame]:
        for c, d, lab, intr, name in jobs:
            yield load_labeled_frame(c, d, lab, kind, intr, depth_scale, depth_max_m, name)

    return frames()
