"""Table I of Hamedani & Harati (2014) as seven configurations of the same machinery.

Every row labels the same frames with :func:`pcseg.pipeline.label_frame`, unsupervised
(``segments`` Gaussians from k-means, re-estimated each round, as in the paper), and only
the pairwise model, the number of pyramid levels and the inter-frame term change
(:data:`ROWS`):

=========================  =====================  ======  ===========  =================
row                        pairwise               levels  frame term   paper Hausdorff
=========================  =====================  ======  ===========  =================
CRF                        potts (eq. 5)          1       no           5.31
Multi-scale CRF [3]        potts                  3       no           4.12
Lai [27]                   convexity              1       no           3.74
Guan [28]                  plane                  1       no           5.12
Only frame cliques         potts                  3       yes          2.40
Only region potential      region (eq. 8)         3       no           2.55
Proposed (full)            region                 3       yes          2.35
=========================  =====================  ======  ===========  =================

The "only ..." rows are the proposed method without one of its two new cliques, so they
keep its pyramid; the three rows of other authors' pairwise models run single-scale, as
those methods do. The frame term is the paper's: ``beta3 [L_s != P_s]`` with ``P`` the
previous frame's labels at the same pixel, and the previous frame's class model carried
forward (so that label k means the same segment in both frames). Without a previous frame
(the first frame of a sequence) a frame-term row labels like its no-frame twin.

Two parameter settings (:func:`run_ablation`, :func:`tune_scales`): the paper's betas for
every row; and, since those make the pairwise terms small next to the Gaussian unaries,
each row at the smoothing scale (beta, beta2 and beta3 multiplied by one factor) that
suits it best on separate synthetic validation sequences.

Data (:func:`synth_sequences`, :func:`nyu_sequences`): synthetic sequences of
:mod:`pcseg.synth` (consecutive frames at 30 Hz, so the frame cliques are real), with
every wall a class of its own as in the paper's re-labeled ground truth (its Fig. 7), and
the single NYU labeled frames with the four structure classes. A single frame has no
previous frame; for the two frame-term rows each NYU frame is preceded by a
*pseudo-previous frame*: the same image shifted by a few pixels (as a small camera pan
would), labeled first and not scored. That tests the mechanism, not real temporal
evidence, and the tables mark it.

Scores (:func:`pcseg.report.score_frame`): segments are matched to the ground-truth
classes by the Hungarian algorithm, then the per-class Hausdorff distances (95th
percentile and maximum), the 95th percentile between all boundaries, mIoU, pixel
accuracy; plus the wall time of :func:`label_frame` per frame, and every row's paired
difference to the CRF row on the same frames.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from pcseg.evaluation import report
from pcseg.evaluation import training
from pcseg.output.atomic import write_text
from pcseg.errors import InputError, check_choice
from pcseg.io.frames import Frame, Intrinsics, load_frame
from pcseg.pipeline.frame import LabelConfig, label_frame

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class AblationRow:
    """One row of Table I.

    Attributes
    ----------
    key : str
        Short name (``"crf"``).
    name : str
        As in the paper's table.
    paper_hausdorff : float
        The paper's value (NYU v1, 30 scenes; units not stated).
    pairwise : str
        Key of :data:`pcseg.pipeline.PAIRWISE`.
    levels : int
        Pyramid levels (1 = single scale).
    frame_term : bool
        Whether the inter-frame clique (beta3) is on.
    description : str
    """

    key: str
    name: str
    paper_hausdorff: float
    pairwise: str
    levels: int
    frame_term: bool
    description: str

    def config(self, base=None, scale=1.0):
        """The :class:`LabelConfig` of this row.

        Parameters
        ----------
        base : LabelConfig, optional
            Everything but the pairwise model, levels and the frame term (default: the
            paper's parameters).
        scale : float
            Smoothing scale: beta, beta2 and beta3 of ``base`` are multiplied by it.
        """
        base = base or LabelConfig()
        if not (np.isfinite(scale) and scale > 0):
            raise InputError(f"smoothing scale is {scale}; expected a positive number")
        return replace(base, pairwise=self.pairwise, levels=self.levels,
                       beta=base.beta * scale, beta2=base.beta2 * scale,
                       beta3=base.beta3 * scale if self.frame_term else 0.0)


#: The seven rows, in the order of the paper's Table I.
ROWS = (
    AblationRow("crf", "CRF", 5.31, "potts", 1, False,
                "plain Potts CRF (eq. 5), single scale"),
    AblationRow("multiscale", "Multi-scale CRF [3]", 4.12, "potts", 3, False,
                "Potts on the Haar pyramid, inter-scale cliques (Kato et al.)"),
    AblationRow("lai", "Lai [27]", 3.74, "convexity", 1, False,
                "normal-angle pairwise, strong across convex, weak across concave creases"),
    AblationRow("guan", "Guan [28]", 5.12, "plane", 1, False,
                "pairwise from normal difference and intensity gradient"),
    AblationRow("frame_only", "Only frame cliques", 2.40, "potts", 3, True,
                "multi-scale Potts + inter-frame cliques (same pixel)"),
    AblationRow("region_only", "Only region potential", 2.55, "region", 3, False,
                "multi-scale + region/LBP pairwise (eq. 8)"),
    AblationRow("full", "Proposed (full)", 2.35, "region", 3, True,
                "multi-scale + region pairwise + inter-frame cliques"),
)
ROW_KEYS = tuple(r.key for r in ROWS)
DATA_SETS = ("nyu", "synth")

#: Class names of the ablation's ground truth (the ``structure`` label kind).
CLASS_NAMES = training.STRUCTURE_NAMES

# NYU labeled frames as kept in shared/data/nyuv2_labeled (see its MANIFEST.md):
# folder -> (colour, depth, depth units per metre, 13-class labels, (fx, fy, cx, cy), size).
NYU_RGB_640 = (518.8579, 519.4696, 325.5824, 253.7362)
NYU_FRAMES = {
    "0001": ("rgb.png", "depth_filled.png", 10000.0, "label13.png", NYU_RGB_640, (640, 480)),
    "0009": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, "label13_320x240.png",
             (266.08, 266.40, 162.62, 126.80), (320, 240)),
    "0175": ("rgb_320x240.png", "depth_filled_320x240_mm.png", 1000.0, "label13_320x240.png",
             (266.08, 266.40, 162.62, 126.80), (320, 240)),
}


@dataclass
class Item:
    """One frame of an ablation sequence.

    Attributes
    ----------
    frame : pcseg.io.Frame
    gt : (H, W) int32 or None
        Ground-truth class ids (0 = unlabeled); None for frames that are not scored.
    names : dict of int to str, optional
        Class names by id (default :data:`CLASS_NAMES`).
    """

    frame: Frame
    gt: np.ndarray | None = None
    names: dict | None = None


@dataclass
class AblationSequence:
    """Frames labeled in order; only items with ground truth are scored.

    Attributes
    ----------
    name : str
    items : list of Item
    pseudo : bool
        True when the earlier frames are made-up (shifted copies), not recorded.
    """

    name: str
    items: list
    pseudo: bool = False


# --------------------------------------------------------------------------- data

def _resize_frame(frame, labels, size):
    """Frame and labels at ``size`` (w, h): colour by area, depth and labels by nearest."""
    w, h = size
    if frame.shape == (h, w):
        return frame, labels
    color = cv2.resize(frame.color, (w, h), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(frame.depth_m, (w, h), interpolation=cv2.INTER_NEAREST)
    labels = cv2.resize(labels.astype(np.uint16), (w, h), interpolation=cv2.INTER_NEAREST)
    return (Frame(color, depth, frame.intrinsics.scaled(w, h), name=frame.name),
            labels.astype(np.int32))


def shifted_frame(frame, dx_px, dy_px):
    """The frame's content moved by (dx, dy) pixels; uncovered pixels have no depth.

    Parameters
    ----------
    frame : pcseg.io.Frame
    dx_px, dy_px : int
        Content moves right / down by this much (``out[y, x] = in[y - dy, x - dx]``).

    Returns
    -------
    pcseg.io.Frame
        Named ``<name>-shifted``.
    """
    h, w = frame.shape
    m = np.float32([[1, 0, dx_px], [0, 1, dy_px]])
    color = cv2.warpAffine(frame.color, m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_REPLICATE)
    depth = cv2.warpAffine(frame.depth_m, m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return Frame(color, depth, frame.intrinsics, name=f"{frame.name}-shifted")


def nyu_sequences(root, size=(320, 240), shift_px=(6, 3), frames=None):
    """The NYU labeled frames, each after a pseudo-previous frame (a shifted copy).

    Parameters
    ----------
    root : str or Path
        The ``nyuv2_labeled`` folder (frame folders ``0001``, ``0009``, ``0175``).
    size : (int, int) or None
        (width, height) every frame is resized to (None: as stored).
    shift_px : (int, int)
        Content shift of the pseudo-previous frame, pixels at ``size``.
    frames : sequence of str, optional
        Frame folders to use (default: those of :data:`NYU_FRAMES` present).

    Returns
    -------
    list of AblationSequence
        Two items each: the shifted copy (not scored), then the frame with its structure
        ground truth (NYU 13 classes merged: ceiling, floor, wall, other).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"NYU folder {str(root)!r} does not exist; expected the nyuv2_labeled "
                         f"folder with frame folders {', '.join(NYU_FRAMES)}")
    names = list(frames) if frames is not None else [n for n in NYU_FRAMES if (root / n).is_dir()]
    for n in names:
        check_choice("NYU frame", n, NYU_FRAMES)
    if not names:
        raise InputError(f"NYU folder {str(root)!r} holds none of the frames "
                         f"{', '.join(NYU_FRAMES)}")
    merge = training.read_label_map("nyu13-to-structure")
    out = []
    for n in names:
        color, depth, scale, labels, k, (w, h) = NYU_FRAMES[n]
        d = root / n
        frame = load_frame(d / color, d / depth, Intrinsics(w, h, *k), depth_scale=scale)
        frame.name = f"nyu_{n}"
        gt = merge.apply(training.read_label_image(d / labels, "nyu13"))
        if size is not None:
            frame, gt = _resize_frame(frame, gt, size)
        prev = shifted_frame(frame, *shift_px)
        out.append(AblationSequence(frame.name, [Item(prev), Item(frame, gt)], pseudo=True))
    return out


#: Ground-truth id of the wall with instance id i when walls are split: WALL_ID_BASE + i.
WALL_ID_BASE = 100


def split_wall_truth(classes, instances):
    """Structure ground truth with every wall (one direction each) a class of its own.

    The paper re-labeled NYU so that walls of different directions are different
    structures (its Fig. 7); synthetic frames know each wall's instance.

    Parameters
    ----------
    classes : (H, W) int
        :data:`pcseg.synth.CLASS_NAMES` ids.
    instances : (H, W) int
        Instance ids.

    Returns
    -------
    gt : (H, W) int32
        1 floor, 2 ceiling, 4 other, ``WALL_ID_BASE + instance`` for wall pixels.
    names : dict of int to str
    """
    from pcseg import synth
    gt = np.where(classes == synth.WALL, WALL_ID_BASE + instances, classes).astype(np.int32)
    names = {i: n for i, n in enumerate(CLASS_NAMES) if i != synth.WALL}
    for w in np.unique(instances[classes == synth.WALL]):
        names[int(WALL_ID_BASE + w)] = f"wall#{int(w)}"
    return gt, names


def synth_sequences(n_sequences=3, n_frames=6, size=(320, 240), first_seed=1, noise=True,
                    split_walls=True):
    """Synthetic sequences of :mod:`pcseg.synth` with exact structure ground truth.

    Parameters
    ----------
    n_sequences, n_frames : int
        Consecutive 30 Hz frames of a handheld sweep per sequence.
    size : (int, int)
        (width, height).
    first_seed : int
        Sequence i uses seed ``first_seed + i`` (its room, trajectory and noise).
    noise : bool
        Kinect-like depth and colour noise.
    split_walls : bool
        Each wall a class of its own (:func:`split_wall_truth`, the paper's protocol), or
        the four structure classes.

    Returns
    -------
    list of AblationSequence
        Every frame scored.
    """
    from pcseg import synth
    if n_sequences < 1 or n_frames < 1:
        raise InputError(f"{n_sequences} sequences of {n_frames} frames; expected at least 1 each")
    out = []
    for i in range(n_sequences):
        seed = first_seed + i
        items = []
        for sf in synth.make_sequence(seed, n_frames, size[0], size[1], noise=noise):
            sf.frame.name = f"synth{seed}_{sf.frame.name}"
            if split_walls:
                gt, names = split_wall_truth(sf.classes, sf.instances)
            else:
                gt, names = sf.classes.astype(np.int32), None
            items.append(Item(sf.frame, gt, names))
        out.append(AblationSequence(f"synth{seed}", items))
    return out


# --------------------------------------------------------------------------- running

@dataclass
class AblationResult:
    """Scores of every row.

    Attributes
    ----------
    rows : list of dict
        One summary per row (in :data:`ROWS` order): the row's settings, the mean of
        every :func:`pcseg.report.score_frame` column over the scored frames, ``ms`` and
        ``paper_hausdorff``.
    frames : list of dict
        One line per (row, scored frame).
    data : str
        Data set name.
    pseudo : bool
        Whether the frame-term rows used pseudo-previous frames.
    setting : str
        Name of the parameter setting (``"paper"``: the paper's betas; ``"tuned"``:
        per-row smoothing scales).
    """

    rows: list
    frames: list = field(default_factory=list)
    data: str = ""
    pseudo: bool = False
    setting: str = "paper"


def select_rows(keys=None):
    """Rows by key (default all seven), in :data:`ROWS` order."""
    if keys is None:
        return list(ROWS)
    for k in keys:
        check_choice("ablation row", k, ROW_KEYS)
    return [r for r in ROWS if r.key in set(keys)]


def run_row(row, sequences, base=None, scale=1.0):
    """Label and score every sequence with one row's configuration.

    Parameters
    ----------
    row : AblationRow
    sequences : list of AblationSequence
    base : LabelConfig, optional
    scale : float
        Smoothing scale (:meth:`AblationRow.config`).

    Returns
    -------
    list of dict
        One :func:`pcseg.report.score_frame` line per scored frame, with ``frame``,
        ``sequence`` and ``ms`` (wall time of :func:`label_frame`).
    """
    config = row.config(base, scale)
    lines = []
    for seq in sequences:
        prev_labels = prev_model = None
        for item in seq.items:
            if item.gt is None and not row.frame_term:
                continue   # only a frame-term row needs the unscored previous frame
            t0 = time.perf_counter()
            if row.frame_term and prev_labels is not None:
                res = label_frame(item.frame, config, model=prev_model, prev_labels=prev_labels,
                                  init=prev_labels)
            else:
                res = label_frame(item.frame, config)
            ms = (time.perf_counter() - t0) * 1e3
            prev_labels, prev_model = res.labels, res.model
            if item.gt is None:
                continue
            line = {"row": row.key, "sequence": seq.name, "frame": item.frame.name}
            line.update(report.score_frame(res.labels, item.gt, res.cloud.points, match=True,
                                           names=item.names or CLASS_NAMES))
            line["ms"] = ms
            lines.append(line)
            log.info("%s %s: H95 %.1f px, mIoU %.3f, %.0f ms", row.key, item.frame.name,
                     line["h95_px"], line["mean_iou"], ms)
    return lines


def run_ablation(sequences, rows=None, base=None, data="", scales=None, setting="paper"):
    """Run rows of Table I on sequences.

    Parameters
    ----------
    sequences : list of AblationSequence
    rows : list of AblationRow, optional
        Default :data:`ROWS`.
    base : LabelConfig, optional
        Everything but pairwise, levels and beta3 (default: the paper's parameters).
    data : str
        Name of the data set, for the outputs.
    scales : dict of str to float, optional
        Smoothing scale per row key (:func:`tune_scales`); default 1 (the paper's betas).
    setting : str
        Name of the parameter setting, for the outputs.

    Returns
    -------
    AblationResult
    """
    rows = list(ROWS) if rows is None else list(rows)
    scales = dict(scales or {})
    if not sequences or not any(it.gt is not None for s in sequences for it in s.items):
        raise InputError("no scored frame in the ablation data; expected frames with ground truth")
    # One untimed labeling first: the first call pays one-off start-up costs (Open3D's
    # first tensor operations take ~0.3 s) that would be charged to the first row.
    warm = next(it for s in sequences for it in s.items if it.gt is not None)
    label_frame(warm.frame, LabelConfig(rounds=1))
    summaries, frames = [], []
    for row in rows:
        t0 = time.perf_counter()
        scale = float(scales.get(row.key, 1.0))
        lines = run_row(row, sequences, base, scale)
        for line in lines:
            line["setting"] = setting
        frames += lines
        cfg = row.config(base, scale)
        summary = {"setting": setting, "key": row.key, "method": row.name,
                   "pairwise": row.pairwise, "levels": row.levels,
                   "frame_term": "yes" if row.frame_term else "no", "scale": scale,
                   "beta": cfg.beta}
        summary.update(report.mean_row(lines))
        for key in SE_KEYS:
            summary[f"{key}_se"] = sequence_se(lines, key)
        summary["frames"] = len(lines)
        summary["paper_hausdorff"] = row.paper_hausdorff
        summaries.append(summary)
        log.info("%s row %s (scale %g) done in %.1f s: H95 %.1f px, mIoU %.3f", data, row.key,
                 scale, time.perf_counter() - t0, summary["h95_px"], summary["mean_iou"])
    _add_ranks(summaries)
    _add_paired(summaries, frames)
    return AblationResult(summaries, frames, data, any(s.pseudo for s in sequences), setting)


#: Row every other row is compared with, frame by frame (:func:`paired_difference`).
BASELINE = "crf"


def paired_difference(lines, base_lines, key):
    """Mean of ``key`` minus the baseline's on the same frames, and its standard error.

    The difference is averaged per sequence first; the standard error is over sequences.

    Returns
    -------
    mean, se : float
        ``nan`` without common frames (``se`` also with one sequence).
    """
    base = {(b["sequence"], b["frame"]): b[key] for b in base_lines}
    per_seq = {}
    for line in lines:
        b = base.get((line["sequence"], line["frame"]))
        if b is None or math.isnan(b) or math.isnan(line[key]):
            continue
        per_seq.setdefault(line["sequence"], []).append(line[key] - b)
    means = [float(np.mean(v)) for v in per_seq.values()]
    if not means:
        return math.nan, math.nan
    se = float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else math.nan
    return float(np.mean(means)), se


def _add_paired(summaries, frames):
    base_lines = [f for f in frames if f["row"] == BASELINE]
    if not base_lines:
        return
    for s in summaries:
        lines = [f for f in frames if f["row"] == s["key"]]
        for key in ("h95_px", "h95_image_px"):
            s[f"d_{key}"], s[f"d_{key}_se"] = paired_difference(lines, base_lines, key)


#: Columns whose standard error over sequences the summaries carry (``<key>_se``).
SE_KEYS = ("h95_px", "h95_image_px", "mean_iou")


def sequence_se(lines, key):
    """Standard error of a column's mean over sequences (frames of one sequence are not
    independent, so each sequence's mean is one sample); ``nan`` for one sequence."""
    per_seq = {}
    for line in lines:
        v = line.get(key, math.nan)
        if not math.isnan(v):
            per_seq.setdefault(line["sequence"], []).append(v)
    means = [float(np.mean(v)) for v in per_seq.values()]
    if len(means) < 2:
        return math.nan
    return float(np.std(means, ddof=1) / math.sqrt(len(means)))


def tune_scales(sequences, rows=None, base=None, grid=(1.0, 4.0, 16.0, 64.0, 256.0),
                key="h95_px"):
    """Each row's best smoothing scale on validation sequences.

    With the paper's betas the pairwise terms are small next to the Gaussian unaries
    (a few units against tens to hundreds), so every pairwise model is also run at the
    scale that suits it best. Choose it on sequences that are not scored afterwards.

    Parameters
    ----------
    sequences : list of AblationSequence
        Validation data.
    rows : list of AblationRow, optional
    base : LabelConfig, optional
    grid : sequence of float
        Scales tried (beta, beta2 and beta3 are multiplied by each).
    key : str
        Column minimised (mean over the validation frames).

    Returns
    -------
    best : dict of str to float
        Row key -> chosen scale (ties: the smaller scale).
    table : list of dict
        ``key``, ``method``, and the ``key`` value at every scale (``scale_<s>``).
    """
    rows = list(ROWS) if rows is None else list(rows)
    grid = sorted(float(g) for g in grid)
    if not grid or min(grid) <= 0:
        raise InputError(f"scale grid {grid}; expected positive scales")
    best, table = {}, []
    for row in rows:
        entry = {"key": row.key, "method": row.name}
        for g in grid:
            lines = run_row(row, sequences, base, g)
            entry[f"scale_{g:g}"] = report.mean_row(lines)[key]
        vals = [entry[f"scale_{g:g}"] for g in grid]
        best[row.key] = grid[int(np.nanargmin(vals))]
        entry["chosen"] = best[row.key]
        table.append(entry)
        log.info("tuned %s: scale %g (%s)", row.key, best[row.key],
                 ", ".join(f"{g:g}: {v:.1f}" for g, v in zip(grid, vals)))
    return best, table


def ordering_agreement(summaries, key="h95_px"):
    """How many pairs of rows are ordered as in the paper.

    Parameters
    ----------
    summaries : list of dict
        :attr:`AblationResult.rows`.
    key : str
        Our column to compare with ``paper_hausdorff`` (lower is better in both).

    Returns
    -------
    agree : list of (str, str)
        (better, worse) method pairs ordered as in the paper.
    disagree : list of (str, str)
        (better in the paper, better here) pairs ordered the other way.
    """
    agree, disagree = [], []
    for i, a in enumerate(summaries):
        for b in summaries[i + 1:]:
            if a["paper_hausdorff"] == b["paper_hausdorff"]:
                continue
            pa, pb = (a, b) if a["paper_hausdorff"] < b["paper_hausdorff"] else (b, a)
            if pa[key] < pb[key]:
                agree.append((pa["method"], pb["method"]))
            else:
                disagree.append((pa["method"], pb["method"]))
    return agree, disagree


def paper_chain(summaries, key="h95_px"):
    """The paper's ranking worst to best, each step marked reproduced or not.

    Returns
    -------
    list of (str, str, bool)
        (worse method, next better method, whether ours also has worse > better).
    """
    order = sorted(summaries, key=lambda s: -s["paper_hausdorff"])
    return [(a["method"], b["method"], bool(a[key] > b[key])) for a, b in zip(order, order[1:])]


# --------------------------------------------------------------------------- outputs

TABLE_COLUMNS = ["method", "pairwise", "levels", "frame_term", "beta", "h95_px", "d_h95_px",
                 "h95_image_px", "d_h95_image_px", "mean_iou", "missed_classes", "ms",
                 "paper_hausdorff", "paper_rank"]
#: Columns of the CSV (the markdown table shows :data:`TABLE_COLUMNS`).
CSV_COLUMNS = ["setting", "key", "pairwise", "levels", "frame_term", "scale", "beta",
               "h95_px", "h95_px_se", "d_h95_px", "d_h95_px_se", "hmax_px", "h95_image_px",
               "h95_image_px_se", "d_h95_image_px", "d_h95_image_px_se", "h95_m", "mean_iou",
               "mean_iou_se", "pixel_accuracy", "boundary_f", "missed_classes", "ms", "frames",
               "rank", "rank_image", "paper_hausdorff", "paper_rank", "method"]
TABLE_HEADERS = {"method": "method", "pairwise": "pairwise", "levels": "levels",
                 "frame_term": "frame term", "beta": "beta", "d_h95_px": "ΔH95 vs CRF",
                 "d_h95_image_px": "ΔH95 all vs CRF", "rank": "rank (H95)",
                 "rank_image": "rank (H95 all)", "paper_hausdorff": "paper Table I",
                 "paper_rank": "paper rank"}
TABLE_FORMATS = {"paper_hausdorff": "{:.2f}", "rank": "{:d}", "rank_image": "{:d}",
                 "paper_rank": "{:d}", "beta": "{:g}"}
SETTING_TITLES = {"paper": "the paper's parameters (beta 0.5, beta2 1, beta3 3)",
                  "tuned": "per-row smoothing scale chosen on validation sequences"}
#: Our columns compared with the paper's Hausdorff (lower is better in all).
ORDER_KEYS = {"h95_px": "H95 per class", "h95_image_px": "H95 all boundaries"}


def _ordering_lines(summaries):
    lines = []
    for key, label in ORDER_KEYS.items():
        agree, disagree = ordering_agreement(summaries, key)
        chain = paper_chain(summaries, key)
        steps = "; ".join(f"{a} > {b} {'yes' if ok else 'no'}" for a, b, ok in chain)
        lines.append(f"- by {label}: {len(agree)} of {len(agree) + len(disagree)} pairs of rows "
                     f"ordered as in the paper; the paper's chain worst to best: {steps}.")
    return lines


def markdown(results, title=None, tuning=None):
    """One data set's results as a markdown section.

    Parameters
    ----------
    results : list of AblationResult
        Of one data set (e.g. the paper's and the tuned setting).
    title : str, optional
    tuning : list of dict, optional
        :func:`tune_scales` table, shown with the tuned setting.

    Returns
    -------
    str
    """
    results = [results] if isinstance(results, AblationResult) else list(results)
    data = results[0].data if results else ""
    lines = [f"## {title or data}\n"]
    for res in results:
        n_frames = res.rows[0]["frames"] if res.rows else 0
        rows = [dict(s) for s in res.rows]
        for s in rows:
            for key in SE_KEYS + tuple(f"d_{k}" for k in ORDER_KEYS):
                if key not in s or not math.isfinite(s[key]):
                    continue
                fmt = "{:.3f}" if key == "mean_iou" else (
                    "{:+.1f}" if key.startswith("d_") else "{:.1f}")
                se = s.get(f"{key}_se", math.nan)
                if s["key"] == BASELINE and key.startswith("d_"):
                    text = "0"
                else:
                    text = fmt.format(s[key])
                    if math.isfinite(se):
                        text += " ± " + fmt.replace("+", "").format(se)
                s[key] = text
        if res.pseudo:
            for s in rows:
                if s["frame_term"] == "yes":
                    s["method"] += " †"
        lines += [f"### {SETTING_TITLES.get(res.setting, res.setting)}\n",
                  f"{n_frames} scored frames per row; means over frames ± standard error over "
                  f"the {len({f['sequence'] for f in res.frames})} sequences; Δ: paired "
                  "difference to the CRF row on the same frames (negative = better).\n",
                  report.markdown_table(rows, TABLE_COLUMNS, TABLE_HEADERS, TABLE_FORMATS), ""]
        lines += _ordering_lines(res.rows)
        lines.append("")
    if tuning:
        grid = [k for k in tuning[0] if k.startswith("scale_")]
        lines += ["### Smoothing scales tried on the validation sequences (H95 per class, px)\n",
                  report.markdown_table(tuning, ["method"] + grid + ["chosen"],
                                        {"method": "method", "chosen": "chosen",
                                         **{g: f"x{g[6:]}" for g in grid}},
                                        {"chosen": "{:g}", **{g: "{:.1f}" for g in grid}}), ""]
    if any(r.pseudo for r in results):
        lines.append("† (* in the chart) NYU frames are single images: the frame term ties "
                     "each frame to the "
                     "labels of a pseudo-previous frame (the same image shifted by a few "
                     "pixels, labeled first and not scored), so these rows test the mechanism, "
                     "not real temporal evidence.\n")
    return "\n".join(lines)


def _add_ranks(summaries):
    for key, rank_key in (("h95_px", "rank"), ("h95_image_px", "rank_image"),
                          ("paper_hausdorff", "paper_rank")):
        vals = [s.get(key, math.nan) for s in summaries]
        order = np.argsort([v if math.isfinite(v) else np.inf for v in vals], kind="stable")
        for r, i in enumerate(order):
            summaries[i][rank_key] = r + 1


def write_outputs(out_dir, results, title=None, tuning=None):
    """``ablation_<data>.csv``, ``_frames.csv``, ``.md`` and ``.png`` in ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
    results : list of AblationResult
        Of one data set.
    title : str, optional
    tuning : list of dict, optional

    Returns
    -------
    dict of str to Path
    """
    results = [results] if isinstance(results, AblationResult) else list(results)
    if not results:
        raise InputError("no ablation results to write")
    out = Path(out_dir)
    stem = f"ablation_{results[0].data or 'data'}"
    paths = {"csv": out / f"{stem}.csv", "frames_csv": out / f"{stem}_frames.csv",
             "md": out / f"{stem}.md", "png": out / f"{stem}.png"}
    summaries = [s for r in results for s in r.rows]
    frames = [f for r in results for f in r.frames]
    report.write_csv(paths["csv"], summaries, report.columns_of(summaries, first=CSV_COLUMNS))
    report.write_csv(paths["frames_csv"], frames,
                     report.columns_of(frames, first=["setting", "row", "sequence", "frame"]))
    write_text(paths["md"], markdown(results, title, tuning))
    names = [s["method"] + (" *" if results[0].pseudo and s["frame_term"] == "yes" else "")
             for s in results[0].rows]
    panels = []
    for res in results:
        tag = "paper betas" if res.setting == "paper" else res.setting
        panels.append((f"H95 px ({tag})", [s["h95_px"] for s in res.rows]))
        panels.append((f"H95 all px ({tag})", [s["h95_image_px"] for s in res.rows]))
    panels.append(("paper Table I", [s["paper_hausdorff"] for s in results[0].rows]))
    report.bar_chart(paths["png"], names, panels, title=title or f"Table I ablation: {stem}",
                     panel_px=(170, 26))
    return paths
