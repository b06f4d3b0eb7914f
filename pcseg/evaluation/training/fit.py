"""Supervised class models: per-class Gaussians fitted from labeled RGB-D frames.

The features are exactly those the energy's unaries use (:mod:`pcseg.models`): Lab colour
and unit camera-frame normals of the organized cloud, computed with the same depth
bilateral filter and normal smoothing as :func:`pcseg.pipeline.label_frame`. Per class up
to ``components`` diagonal Gaussians over them are estimated (k-means on the class's
standardised features, then one Gaussian per cluster, with the standard-deviation floors
of :func:`pcseg.models.fit`) from the valid labeled pixels of all frames, streamed one
frame at a time. Each Gaussian is one label of a :class:`pcseg.models.ClassModel` whose
``id`` is the class id (components of one class share it), saved in the JSON model format
that ``pcseg label --model`` reads, with two additions that
:func:`pcseg.models.load_model` ignores: ``label_kind`` and ``training`` (frames, pixels
per class, the feature settings).

Label kinds (:data:`LABEL_KINDS`): class ids of a ground-truth label image, 0 = unlabeled.

- ``nyu13``: NYU Depth v2 13 classes (Handa et al.), 1 bed .. 13 window;
- ``nyu40``: NYU Depth v2 40 classes (Gupta et al.), 1 wall .. 40 otherprop;
- ``structure``: 1 floor, 2 ceiling, 3 wall, 4 other;
- ``synth``: :data:`pcseg.synth.CLASS_NAMES` (the same ids as ``structure``).

Class merges go through a label map (:func:`read_label_map`): a JSON file ::

    {"format": "pcseg-label-map", "version": 1, "from": "nyu13", "to": "structure",
     "map": {"3": "ceiling", "5": "floor", "12": "wall"}, "default": "other"}

(keys: source class ids or names; values: target ids or names; ``default``: the target of
every other labeled source class, or unlabeled when left out; 0 always stays 0), or the
name of a built-in one (:data:`BUILTIN_MAPS`).
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.cluster.vq import kmeans2

from pcseg.crf import models
from pcseg.output.atomic import write_text
from pcseg.errors import InputError, check_choice
from pcseg.crf.features import lab_color
from pcseg.cloud.organized import organized_cloud
from pcseg.io.frames import COLOR_SUFFIXES, Frame, Intrinsics, load_frame, read_intrinsics

log = logging.getLogger(__name__)

NYU13_NAMES = ("unlabeled", "bed", "books", "ceiling", "chair", "floor", "furniture",
               "objects", "picture", "sofa", "table", "tv", "wall", "window")
NYU40_NAMES = ("unlabeled", "wall", "floor", "cabinet", "bed", "chair", "sofa", "table", "door",
               "window", "bookshelf", "picture", "counter", "blinds", "desk", "shelves",
               "curtain", "dresser", "pillow", "mirror", "floor mat", "clothes", "ceiling",
               "books", "refridgerator", "television", "paper", "towel", "shower curtain",
               "box", "whiteboard", "person", "night stand", "toilet", "sink", "lamp",
               "bathtub", "bag", "otherstructure", "otherfurniture", "otherprop")
STRUCTURE_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")
# pcseg.synth.CLASS_NAMES, repeated so that this module does not need the renderer.
SYNTH_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")

#: Label kind -> class names indexed by class id (0 = unlabeled).
LABEL_KINDS = {"nyu13": NYU13_NAMES, "nyu40": NYU40_NAMES, "structure": STRUCTURE_NAMES,
               "synth": SYNTH_NAMES}
UNLABELED = 0

# NYU 40 -> 13 (meta/map40to13.txt of the NYU labeled set), indexed by the 40-class id.
_MAP40TO13 = (0, 12, 5, 6, 1, 4, 9, 10, 12, 13, 6, 8, 6, 13, 10, 6, 13, 6, 7, 7, 5, 7, 3, 2,
              6, 11, 7, 7, 7, 7, 7, 7, 6, 7, 7, 7, 7, 7, 7, 6, 7)

#: Built-in label maps by name: (from kind, to kind, {source id: target id}, default).
BUILTIN_MAPS = {
    "nyu13-to-structure": ("nyu13", "structure", {3: 2, 5: 1, 12: 3}, 4),
    "nyu40-to-nyu13": ("nyu40", "nyu13", dict(enumerate(_MAP40TO13)), None),
    "nyu40-to-structure": ("nyu40", "structure",
                           {i: {3: 2, 5: 1, 12: 3}.get(c, 4) for i, c in enumerate(_MAP40TO13)
                            if i}, None),
    "synth-to-structure": ("synth", "structure", {1: 1, 2: 2, 3: 3, 4: 4}, None),
}
LABEL_MAP_FORMAT = "pcseg-label-map"
LABEL_MAP_VERSION = 1


def label_kind(name):
    """Class names of a label kind (raises :class:`InputError` listing the valid kinds).

    Parameters
    ----------
    name : str

    Returns
    -------
    tuple of str
        Indexed by class id; entry 0 is ``"unlabeled"``.
    """
    check_choice("label kind", name, LABEL_KINDS)
    return LABEL_KINDS[name]


# --------------------------------------------------------------------------- label maps

@dataclass(frozen=True)
class LabelMap:
    """A class merge from one label kind to another.

    Attributes
    ----------
    source, target : str
        Label kinds.
    table : (N,) int32
        ``table[source id]`` = target id, for every source id of the kind (0 -> 0).
    name : str
        Where the map came from (file or built-in name), for messages and records.
    """

    source: str
    target: str
    table: np.ndarray
    name: str = "label map"

    def apply(self, labels):
        """Map an (H, W) int array of source ids to target ids (validated first)."""
        labels = check_label_ids(labels, self.source, f"labels for {self.name}")
        return self.table[labels]


def _class_id(value, names, kind, where):
    if isinstance(value, bool):
        raise InputError(f"{where}: {value!r} is not a class of {kind}")
    if isinstance(value, int) or (isinstance(value, str) and value.strip().isdigit()):
        i = int(value)
        if not 0 <= i < len(names):
            raise InputError(f"{where}: class id {i} is not a class of {kind} (valid ids "
                             f"0..{len(names) - 1})")
        return i
    if isinstance(value, str):
        lookup = {n.lower().replace("_", " "): i for i, n in enumerate(names)}
        key = value.strip().lower().replace("_", " ")
        if key in lookup:
            return lookup[key]
        raise InputError(f"{where}: unknown {kind} class {value!r}; valid classes: "
                         f"{', '.join(names[1:])}")
    raise InputError(f"{where}: {value!r} is not a class id or name of {kind}")


def make_label_map(source, target, mapping, default=None, name="label map"):
    """A :class:`LabelMap` from a dict of source class -> target class.

    Parameters
    ----------
    source, target : str
        Label kinds.
    mapping : dict
        Source id or name -> target id or name.
    default : int or str, optional
        Target of every labeled source class not in ``mapping``; default unlabeled.
    name : str

    Returns
    -------
    LabelMap
    """
    src, dst = label_kind(source), label_kind(target)
    if not isinstance(mapping, dict):
        raise InputError(f"{name}: \"map\" is a {type(mapping).__name__}; expected an object "
                         "of source class -> target class")
    fill = UNLABELED if default is None else _class_id(default, dst, target, f"{name} default")
    table = np.full(len(src), fill, dtype=np.int32)
    table[UNLABELED] = UNLABELED
    for k, v in mapping.items():
        table[_class_id(k, src, source, f"{name} key")] = _class_id(v, dst, target,
                                                                    f"{name} value of {k!r}")
    return LabelMap(source, target, table, name)


def read_label_map(spec):
    """A label map from a JSON file or the name of a built-in one.

    Parameters
    ----------
    spec : str or Path
        Path of a JSON label map (format in the module docstring) or a key of
        :data:`BUILTIN_MAPS`.

    Returns
    -------
    LabelMap
    """
    spec = str(spec)
    if spec in BUILTIN_MAPS:
        source, target, mapping, default = BUILTIN_MAPS[spec]
        return make_label_map(source, target, mapping, default, spec)
    path = Path(spec)
    if not path.is_file():
        raise InputError(f"label map {spec!r} is neither a file nor a built-in map; built-in "
                         f"maps: {', '.join(BUILTIN_MAPS)}")
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"label map file {spec!r} is not JSON: {exc}") from None
    where = f"label map file {spec!r}"
    if not isinstance(data, dict) or data.get("format") != LABEL_MAP_FORMAT:
        raise InputError(f"{where} is not a pcseg label map (expected \"format\": "
                         f"\"{LABEL_MAP_FORMAT}\")")
    if data.get("version") != LABEL_MAP_VERSION:
        raise InputError(f"{where} has version {data.get('version')!r}; this pcseg reads "
                         f"version {LABEL_MAP_VERSION}")
    for key in ("from", "to", "map"):
        if key not in data:
            raise InputError(f"{where} has no {key!r}; expected \"from\", \"to\" and \"map\"")
    return make_label_map(data["from"], data["to"], data["map"], data.get("default"), where)


def label_map_json(label_map):
    """The JSON file contents of a :class:`LabelMap` (every source id listed)."""
    dst = LABEL_KINDS[label_map.target]
    return {"format": LABEL_MAP_FORMAT, "version": LABEL_MAP_VERSION,
            "from": label_map.source, "to": label_map.target,
            "map": {str(i): dst[t] for i, t in enumerate(label_map.table) if i}}


# --------------------------------------------------------------------------- label images

def check_label_ids(labels, kind, what="labels"):
    """Validate class ids against a label kind.

    Parameters
    ----------
    labels : (H, W) int
    kind : str
    what : str
        Name of the input for messages.

    Returns
    -------
    (H, W) int32
    """
    names = label_kind(kind)
    labels = np.asarray(labels)
    if labels.ndim != 2 or not np.issubdtype(labels.dtype, np.integer):
        raise InputError(f"{what} have shape {labels.shape} and dtype {labels.dtype}; expected "
                         "(H, W) integer class ids")
    if labels.size:
        lo, hi = int(labels.min()), int(labels.max())
        if lo < 0 or hi >= len(names):
            bad = np.unique(labels[(labels < 0) | (labels >= len(names))])
            raise InputError(f"{what} hold class ids {', '.join(map(str, bad[:8]))} outside "
                             f"{kind}'s 0..{len(names) - 1}; expected {kind} ids (or give "
                             "another --labels-kind)")
    return labels.astype(np.int32)


def read_label_image(path, kind=None, what="label image"):
    """Read a ground-truth label PNG of class ids (0 = unlabeled).

    Parameters
    ----------
    path : str or Path
        8- or 16-bit single-channel PNG (three equal channels are accepted).
    kind : str, optional
        Label kind to validate the ids against.
    what : str

    Returns
    -------
    (H, W) int32
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r} does not exist")
    data = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise InputError(f"{what} {str(path)!r} could not be decoded as an image")
    if img.ndim == 3:
        if img.shape[2] >= 3 and all(np.array_equal(img[:, :, 0], img[:, :, c])
                                     for c in range(1, img.shape[2]) if c < 3):
            img = img[:, :, 0]
        else:
            raise InputError(f"{what} {str(path)!r} has {img.shape[2]} different channels; "
                             "expected a single-channel image of class ids")
    if img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"{what} {str(path)!r} has dtype {img.dtype}; expected 8- or 16-bit ids")
    labels = img.astype(np.int32)
    return check_label_ids(labels, kind, f"{what} {str(path)!r}") if kind else labels


# --------------------------------------------------------------------------- frames

@dataclass
class LabeledFrame:
    """An RGB-D frame with its ground truth.

    Attributes
    ----------
    frame : pcseg.io.Frame
    labels : (H, W) int32
        Class ids of ``kind``, 0 = unlabeled.
    kind : str
        Label kind of ``labels``.
    """

    frame: Frame
    labels: np.ndarray
    kind: str

    def __post_init__(self):
        if self.labels.shape != self.frame.shape:
            h, w = self.frame.shape
            raise InputError(f"labels of {self.frame.name} are {self.labels.shape[1]}x"
                             f"{self.labels.shape[0]} but the frame is {w}x{h}; expected the "
                             "same size")

    @property
    def name(self):
        return self.frame.name

    def merged(self, label_map):
        """The same frame with its labels mapped through a :class:`LabelMap`."""
        if label_map is None:
            return self
        if label_map.source != self.kind:
            raise InputError(f"{label_map.name} maps {label_map.source} labels but "
                             f"{self.name} has {self.kind} labels")
        return LabeledFrame(self.frame, label_map.apply(self.labels), label_map.target)


def load_labeled_frame(color_path, depth_path, labels_path, kind, intrinsics,
                       depth_scale=1000.0, depth_max_m=10.0, name=None):
    """Read a colour / depth / label-image triple.

    Parameters
    ----------
    color_path, depth_path, labels_path : str or Path
    kind : str
        Label kind of the label image.
    intrinsics : pcseg.io.Intrinsics or str or Path or (fx, fy, cx, cy)
        Rescaled when given for another size of the same aspect ratio; a tuple of four
        numbers (pixels) is taken as belonging to the image's own size.
    depth_scale : float
        Stored depth units per metre.
    depth_max_m : float
    name : str, optional

    Returns
    -------
    LabeledFrame
    """
    label_kind(kind)
    if isinstance(intrinsics, tuple):
        from pcseg.io.frames import read_depth_raw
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


def _pick(files, what, folder, prefer=()):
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


def frame_folder_files(folder, kind):
    """(colour, depth, labels) paths of a frame folder.

    A frame folder holds one colour image (name starting with rgb, color, colour or image),
    one depth image (depth*; of several, the one with "filled" in its name) and one label
    image (label*; of several, the one naming the kind's class count, e.g. label13 for
    nyu13). Ambiguous or missing files raise :class:`InputError` naming them.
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


def _folder_intrinsics(folder, default):
    js = Path(folder) / "intrinsics.json"
    if js.is_file():
        return read_intrinsics(js)
    if default is None:
        raise InputError(f"no intrinsics for {str(folder)!r}: it has no intrinsics.json; give "
                         "--intrinsics or --fx --fy --cx --cy")
    return default


def _sequence_subdirs(folder):
    subs = {p.name.lower(): p for p in Path(folder).iterdir() if p.is_dir()}
    color = next((subs[n] for n in ("color", "rgb", "image") if n in subs), None)
    depth = subs.get("depth")
    labels = subs.get("labels") or subs.get("label")
    return (color, depth, labels) if color and depth and labels else None


def labeled_frames(paths=(), triples=(), kind="nyu13", intrinsics=None, depth_scale=1000.0,
                   depth_max_m=10.0):
    """Labeled frames from folders and explicit triples, read lazily in order.

    Parameters
    ----------
    paths : sequence of str or Path
        Frame folders (:func:`frame_folder_files`) or sequence folders with ``color/``
        (or ``rgb/``), ``depth/`` and ``labels/`` subfolders of images paired by name (the
        layout of :func:`pcseg.synth.write_sequence`). A folder's ``intrinsics.json``
        overrides ``intrinsics``.
    triples : sequence of (color, depth, labels)
    kind : str
    intrinsics : pcseg.io.Intrinsics or (fx, fy, cx, cy), optional
        A tuple is taken as belonging to each image's own size.
    depth_scale : float
    depth_max_m : float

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

    def frames():
        for c, d, lab, intr, name in jobs:
            yield load_labeled_frame(c, d, lab, kind, intr, depth_scale, depth_max_m, name)

    return frames()


# --------------------------------------------------------------------------- training

@dataclass
class TrainingSummary:
    """What a model was trained on.

    Attributes
    ----------
    frames : list of str
    pixels : dict of str to int
        Training pixels per class name.
    skipped : list of str
        Classes present in fewer than ``min_pixels`` pixels, left out of the model.
    settings : dict
        Feature settings (depth bilateral filter, normal smoothing).
    """

    frames: list = field(default_factory=list)
    pixels: dict = field(default_factory=dict)
    skipped: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def to_dict(self):
        return {"frames": list(self.frames), "pixels": dict(self.pixels),
                "skipped_classes": list(self.skipped), "features": dict(self.settings)}


def frame_features(frame, bilateral_kernel_px=5, normal_smooth_px=9):
    """Lab colour, normals and validity exactly as the labeling computes them.

    Returns
    -------
    lab : (H, W, 3) float32
    normals : (H, W, 3) float32
    valid : (H, W) bool
    points : (H, W, 3) float32, metres
    """
    cloud = organized_cloud(frame.depth_m, frame.intrinsics, bilateral_kernel_px,
                            normal_smooth_px=normal_smooth_px)
    return lab_color(frame.color), cloud.normals, cloud.valid, cloud.points


def _components(x, k, seed):
    """Split the (N, 6) samples of one class into ``k`` k-means groups (standardised)."""
    if k <= 1:
        return np.zeros(len(x), dtype=np.int64)
    sd = np.maximum(x.std(axis=0), 1e-6)
    z = (x - x.mean(axis=0)) / sd
    _, assign = kmeans2(z, k, minit="++", seed=np.random.default_rng(seed), iter=20)
    return assign


def train(frames, kind, label_map=None, components=3, min_pixels=50, bilateral_kernel_px=5,
          normal_smooth_px=9, samples_per_class=5000, seed=0):
    """Fit Gaussians over (Lab colour, camera normal) per class, optionally several per class.

    A class whose pixels form several clusters (furniture of different colours, walls of
    different directions) is badly served by one diagonal Gaussian, so each class gets up
    to ``components`` Gaussians found by k-means on its standardised features. Every
    component becomes one label of the model, with the class id as its ``id`` (labels
    sharing an id are one class; :func:`class_ids` maps a labeling to class ids), so the
    model file is the ordinary format of :mod:`pcseg.models`.

    Parameters
    ----------
    frames : iterable of LabeledFrame
        Streamed: one frame is held at a time (plus at most ``samples_per_class`` pixels
        per class and frame).
    kind : str
        Label kind of the frames' labels.
    label_map : LabelMap, optional
        Merge applied to every frame's labels first; the model's classes are then of
        ``label_map.target``.
    components : int
        Gaussians per class (fewer for classes with under 100 pixels per component).
    min_pixels : int
        Classes with fewer valid labeled pixels in all are left out (with a warning).
    bilateral_kernel_px, normal_smooth_px : int
        Feature settings; keep the defaults of :class:`pcseg.pipeline.LabelConfig` so that
        the labeling sees the same features.
    samples_per_class : int
        Pixels of each class kept per frame (uniformly at random) for the fit.
    seed : int
        Seeds the sampling and k-means.

    Returns
    -------
    model : pcseg.models.ClassModel
        Supervised; ``ids`` are class ids (repeated for the components of a class),
        ``names`` the class names (``wall#2`` for a class's second component).
    summary : TrainingSummary
    """
    label_kind(kind)
    out_kind = kind
    if label_map is not None:
        if label_map.source != kind:
            raise InputError(f"{label_map.name} maps {label_map.source} labels; the frames "
                             f"have {kind} labels")
        out_kind = label_map.target
    out_names = label_kind(out_kind)
    if min_pixels < 1:
        raise InputError(f"min_pixels is {min_pixels}; expected at least 1")
    if not 1 <= components <= 16:
        raise InputError(f"components is {components}; expected 1..16 Gaussians per class")
    if samples_per_class < 10:
        raise InputError(f"samples_per_class is {samples_per_class}; expected at least 10")
    rng = np.random.default_rng(seed)
    n = len(out_names)
    counts = np.zeros(n, dtype=np.int64)
    samples = [[] for _ in range(n)]
    summary = TrainingSummary(settings={"bilateral_kernel_px": bilateral_kernel_px,
                                        "normal_smooth_px": normal_smooth_px,
                                        "components": components})
    for lf in frames:
        if lf.kind != kind:
            raise InputError(f"frame {lf.name} has {lf.kind} labels; expected {kind}")
        lf = lf.merged(label_map)
        lab, normals, valid, _ = frame_features(lf.frame, bilateral_kernel_px, normal_smooth_px)
        m = valid & (lf.labels != UNLABELED)
        y = lf.labels[m]
        x = np.concatenate([lab[m], normals[m]], axis=1).astype(np.float32)
        counts += np.bincount(y, minlength=n)
        for c in np.unique(y):
            xc = x[y == c]
            if len(xc) > samples_per_class:
                xc = xc[rng.choice(len(xc), samples_per_class, replace=False)]
            samples[c].append(xc)
        summary.frames.append(lf.name)
        log.info("%s: %d labeled pixels with depth", lf.name, int(m.sum()))
    if not summary.frames:
        raise InputError("no training frames; expected at least one labeled frame")
    keep = [c for c in range(1, n) if counts[c] >= min_pixels]
    summary.skipped = [out_names[c] for c in range(1, n) if 0 < counts[c] < min_pixels]
    if summary.skipped:
        log.warning("left out classes with fewer than %d pixels: %s", min_pixels,
                    ", ".join(summary.skipped))
    if not keep:
        raise InputError(f"no class has {min_pixels} or more labeled pixels with depth in "
                         f"{len(summary.frames)} frames; expected labeled training data")
    means, stds, ids, names = [], [], [], []
    for c in keep:
        x = np.concatenate(samples[c]).astype(np.float64)
        k = int(min(components, max(1, len(x) // 100)))
        assign = _components(x, k, seed + c)
        groups = [x[assign == j] for j in range(k)]
        groups = [g for g in groups if len(g) >= 10] or [x]
        for j, g in enumerate(sorted(groups, key=len, reverse=True)):
            means.append(g.mean(axis=0))
            stds.append(g.std(axis=0))
            ids.append(c)
            names.append(out_names[c] if len(groups) == 1 else f"{out_names[c]}#{j + 1}")
    mean, std = np.array(means), np.array(stds)
    std[:, :3] = np.maximum(std[:, :3], models.MIN_COLOR_STD)
    std[:, 3:] = np.maximum(std[:, 3:], models.MIN_NORMAL_STD)
    summary.pixels = {out_names[c]: int(counts[c]) for c in keep}
    model = models.ClassModel(mean[:, :3], std[:, :3], mean[:, 3:], std[:, 3:], names, ids,
                              supervised=True)
    log.info("trained %d Gaussians for %d classes on %d frames", model.n_labels, len(keep),
             len(summary.frames))
    return model, summary


def model_json(model, kind, summary=None):
    """Model file contents: :meth:`ClassModel.to_json` plus ``label_kind`` and ``training``."""
    data = model.to_json()
    data["label_kind"] = kind
    if summary is not None:
        data["training"] = summary.to_dict()
    return data


def save_trained_model(path, model, kind, summary=None):
    """Write a trained model file atomically (readable by :func:`pcseg.models.load_model`)."""
    write_text(path, json.dumps(model_json(model, kind, summary), indent=1) + "\n")


def model_label_kind(path):
    """The ``label_kind`` recorded in a model file, or None (files not made by training)."""
    try:
        kind = json.loads(Path(path).read_text()).get("label_kind")
    except (OSError, ValueError, AttributeError):
        return None
    return kind if kind in LABEL_KINDS else None


def class_ids(labels, model):
    """Label indices of a supervised labeling -> class ids (-1 stays -1).

    Parameters
    ----------
    labels : (H, W) int32
        0..K-1, -1 where invalid.
    model : pcseg.models.ClassModel

    Returns
    -------
    (H, W) int32
    """
    lut = np.asarray(list(model.ids) + [-1], dtype=np.int32)
    return lut[np.where(labels >= 0, labels, len(model.ids))]
