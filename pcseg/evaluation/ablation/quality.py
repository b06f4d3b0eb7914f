"""Segment quality at a parameter setting, and the choice of the default unary temperature.

Three numbers say whether unsupervised segments look right (:func:`segment_quality`):

- **specks**: the percentage of labeled pixels that lie in 4-connected components of
  fewer than 50 pixels (confetti);
- **components**: the number of 4-connected components of equal label;
- **purity** against ground-truth classes: each segment (one of the K labels) votes its
  majority class; purity is the fraction of pixels with both a label and a ground-truth
  class whose class is their segment's majority;

and, cheap beside them, the boundary F-measure (2 px tolerance) against the classes.

The default temperature of :class:`pcseg.pipeline.LabelConfig` (:data:`~pcseg.pipeline.
config.DEFAULT_TEMPERATURE`) is chosen by :func:`choose_temperature` on validation frames
only, by the rule: the *smallest* temperature of a grid at which every validation frame has
fewer than 1 % specks and every validation frame with real classes (NYU) is at least as
pure as at beta 0 (no region Potts term, the paper's other weights). The smallest such
temperature smooths least, so boundaries that the unaries see are kept.
:func:`leave_one_out` applies the rule per held-out NYU frame (chosen on the other NYU
frames and the synthetic validation rooms) and reports the held-out frame.

Data (:func:`nyu_frames`, :func:`synth_frames`): the labeled NYU frames beside the project
with their 13 classes, at their stored sizes; synthetic rooms of :mod:`pcseg.synth`
(noisy, exact ground truth: floor, ceiling, other and each wall its own class).
``benchmarks/segments_quality.py`` prints the tables.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.evaluation.ablation.data import NYU_FRAMES, split_wall_truth
from pcseg.evaluation.metrics import boundary_f_score
from pcseg.evaluation.training import read_label_image
from pcseg.io.frame import Frame, load_frame
from pcseg.io.intrinsics import Intrinsics
from pcseg.output.components import label_components
from pcseg.pipeline import LabelConfig, label_frame
from pcseg.pipeline.frame import frame_inputs

log = logging.getLogger(__name__)

__all__ = ["MIN_COMPONENT_PX", "MAX_SPECKS_PCT", "TEMPERATURE_GRID", "QualityFrame",
           "SegmentQuality", "segment_quality", "nyu_frames", "synth_frames",
           "quality_table", "choose_temperature", "leave_one_out", "settings"]

#: Components smaller than this many pixels are specks.
MIN_COMPONENT_PX = 50
#: The target: fewer than this percentage of labeled pixels in specks.
MAX_SPECKS_PCT = 1.0
#: Temperatures :func:`choose_temperature` tries.
TEMPERATURE_GRID = (1.0, 2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0, 64.0, 128.0)


@dataclass
class QualityFrame:
    """A frame with ground-truth classes.

    Attributes
    ----------
    frame : pcseg.io.frame.Frame
    gt : (H, W) int32
        Class ids, 0 = unlabeled.
    real : bool
        True for a recorded frame with annotated classes (NYU): the purity condition of
        :func:`choose_temperature` applies to these; synthetic frames only count specks.
    """

    frame: Frame
    gt: np.ndarray
    real: bool = True

    @property
    def name(self) -> str:
        return self.frame.name


@dataclass(frozen=True)
class SegmentQuality:
    """How clean a labeling is (see the module docstring).

    Attributes
    ----------
    specks_pct : float
        Percentage of labeled pixels in components under ``min_component_px``.
    components : int
        4-connected components of equal label.
    purity : float
        In [0, 1]; ``nan`` without a pixel that has both a label and a class.
    boundary_f : float
        Boundary F-measure against the classes, 2 px tolerance.
    """

    specks_pct: float
    components: int
    purity: float
    boundary_f: float

    def to_dict(self) -> dict[str, float]:
        return {"specks_pct": self.specks_pct, "components": self.components,
                "purity": self.purity, "boundary_f": self.boundary_f}


def segment_quality(labels: np.ndarray, gt: np.ndarray,
                    min_component_px: int = MIN_COMPONENT_PX) -> SegmentQuality:
    """Specks, components, purity and boundary F of a labeling.

    Parameters
    ----------
    labels : (H, W) int
        Segment labels, -1 where there is none.
    gt : (H, W) int
        Ground-truth classes, 0 = unlabeled.
    min_component_px : int
        Components with fewer pixels are specks.

    Returns
    -------
    SegmentQuality
    """
    labels = np.asarray(labels)
    gt = np.asarray(gt)
    if labels.ndim != 2 or labels.shape != gt.shape:
        raise InputError(f"labels {labels.shape} and ground truth {gt.shape}; expected two "
                         "(H, W) arrays of one shape")
    labels = labels.astype(np.int32)
    labeled = labels >= 0
    comp = label_components(labels)
    sizes = np.bincount(comp[labeled]) if labeled.any() else np.zeros(0, np.int64)
    specks = float((sizes[comp[labeled]] < min_component_px).mean() * 100) if labeled.any() \
        else 0.0
    both = labeled & (gt > 0)
    if both.any():
        seg, cls = labels[both], gt[both].astype(np.int64)
        votes = np.zeros((int(seg.max()) + 1, int(cls.max()) + 1), np.int64)
        np.add.at(votes, (seg, cls), 1)
        purity = float(votes.max(axis=1).sum() / both.sum())
    else:
        purity = float("nan")
    bf = boundary_f_score(np.where(labeled, labels, -1), gt.astype(np.int32)).f
    return SegmentQuality(specks, int(sizes.size), purity, float(bf))


def nyu_frames(root: str | PathLike, frames: Sequence[str] | None = None) -> list[QualityFrame]:
    """The labeled NYU frames with their 13 classes, at their stored sizes.

    Parameters
    ----------
    root : str or Path
        The ``nyuv2_labeled`` folder.
    frames : sequence of str, optional
        Frame folders (default: those of :data:`~pcseg.evaluation.ablation.data.NYU_FRAMES`
        present).

    Returns
    -------
    list of QualityFrame
        Named ``nyu_<folder>``.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"NYU folder {str(root)!r} does not exist; expected the nyuv2_labeled "
                         f"folder with frame folders {', '.join(NYU_FRAMES)}")
    names = list(frames) if frames is not None else [n for n in NYU_FRAMES if (root / n).is_dir()]
    if not names:
        raise InputError(f"NYU folder {str(root)!r} holds none of the frames "
                         f"{', '.join(NYU_FRAMES)}")
    out = []
    for n in names:
        check_choice("NYU frame", n, NYU_FRAMES)
        color, depth, scale, labels, k, (w, h) = NYU_FRAMES[n]
        d = root / n
        frame = load_frame(d / color, d / depth, Intrinsics(w, h, *k), depth_scale=scale)
        frame.name = f"nyu_{n}"
        out.append(QualityFrame(frame, read_label_image(d / labels, "nyu13").astype(np.int32)))
    return out


def synth_frames(seeds: Sequence[int], size: tuple[int, int] = (320, 240)) -> list[QualityFrame]:
    """One noisy synthetic view per seed, every wall a class of its own.

    Parameters
    ----------
    seeds : sequence of int
        Room seeds (keep validation and reported seeds apart).
    size : (int, int)
        (width, height).

    Returns
    -------
    list of QualityFrame
        Named ``synth<seed>``; ``real`` False.
    """
    from pcseg import synth
    out = []
    for seed in seeds:
        sf = next(iter(synth.make_sequence(int(seed), 1, size[0], size[1], noise=True)))
        sf.frame.name = f"synth{seed}"
        gt, _ = split_wall_truth(sf.classes, sf.instances)
        out.append(QualityFrame(sf.frame, gt, real=False))
    return out


def settings(base: LabelConfig | None = None) -> dict[str, LabelConfig]:
    """The three settings of the quality table: beta 0, the paper preset, the defaults.

    Parameters
    ----------
    base : LabelConfig, optional
        Everything else (solver, segments, ...); its preset fields are replaced.

    Returns
    -------
    dict of str to LabelConfig
        ``"beta0"`` (the paper preset without the region Potts term), ``"paper"``,
        ``"default"``.
    """
    base = base or LabelConfig()
    paper = base.with_preset("paper")
    return {"beta0": replace(paper, beta=0.0), "paper": paper,
            "default": base.with_preset("default")}


def quality_table(frames: Sequence[QualityFrame],
                  configs: Mapping[str, LabelConfig]) -> list[dict]:
    """Label every frame with every configuration and measure the segments.

    Parameters
    ----------
    frames : sequence of QualityFrame
    configs : mapping of str to LabelConfig
        Setting name -> configuration (they must share the cloud and feature parameters:
        each frame's features are computed once, with the first configuration).

    Returns
    -------
    list of dict
        One line per (frame, setting): ``frame``, ``real``, ``setting``,
        ``unary_temperature``, ``beta`` and :meth:`SegmentQuality.to_dict`'s columns.
    """
    if not configs:
        raise InputError("no configuration to measure; expected at least one")
    first = next(iter(configs.values()))
    lines = []
    for qf in frames:
        inputs = frame_inputs(qf.frame, first)
        for name, cfg in configs.items():
            res = label_frame(qf.frame, cfg, inputs=inputs)
            q = segment_quality(res.labels, qf.gt)
            lines.append({"frame": qf.name, "real": qf.real, "setting": name,
                          "unary_temperature": cfg.unary_temperature, "beta": cfg.beta,
                          **q.to_dict()})
            log.info("%s %s: specks %.2f %%, %d components, purity %.3f", qf.name, name,
                     q.specks_pct, q.components, q.purity)
    return lines


def _grid_configs(base: LabelConfig, grid: Sequence[float]) -> dict[str, LabelConfig]:
    configs = {"beta0": settings(base)["beta0"]}
    configs.update({f"T{t:g}": replace(base, unary_temperature=float(t)) for t in grid})
    return configs


def choose_temperature(lines: Sequence[dict], frames: Sequence[str],
                       grid: Sequence[float] = TEMPERATURE_GRID) -> tuple[float, list[dict]]:
    """The smallest temperature that meets the targets on the given validation frames.

    Parameters
    ----------
    lines : sequence of dict
        :func:`quality_table` lines with settings ``"beta0"`` and ``"T<t>"`` for every t
        of ``grid`` (as :func:`leave_one_out` makes them).
    frames : sequence of str
        The validation frames (names) the choice may look at.
    grid : sequence of float

    Returns
    -------
    temperature : float
        The smallest t with specks < :data:`MAX_SPECKS_PCT` on every frame and purity >=
        the beta-0 purity on every real frame; when no t meets both, the one that meets
        most frame conditions (ties: the smaller t).
    table : list of dict
        Per t: ``unary_temperature``, ``met`` (conditions met), ``conditions``,
        ``max_specks_pct``, ``min_purity_gain``.
    """
    frames = set(frames)
    by = {(ln["frame"], ln["setting"]): ln for ln in lines if ln["frame"] in frames}
    missing = frames - {f for f, _ in by}
    if not frames or missing:
        raise InputError(f"no quality lines for validation frames {sorted(missing) or '(none)'}")
    table = []
    for t in sorted(float(g) for g in grid):
        met = conditions = 0
        specks, gains = [], []
        for f in sorted(frames):
            ln = by.get((f, f"T{t:g}"))
            if ln is None:
                raise InputError(f"no quality line for frame {f} at temperature {t:g}")
            conditions += 1
            specks.append(ln["specks_pct"])
            met += ln["specks_pct"] < MAX_SPECKS_PCT
            if ln["real"]:
                gain = ln["purity"] - by[(f, "beta0")]["purity"]
                conditions += 1
                gains.append(gain)
                met += gain >= 0
        table.append({"unary_temperature": t, "met": met, "conditions": conditions,
                      "max_specks_pct": max(specks),
                      "min_purity_gain": min(gains) if gains else float("nan")})
    # max() keeps the first of equal keys: with the grid ascending, the smaller t.
    best = max(table, key=lambda e: e["met"])
    return best["unary_temperature"], table


def leave_one_out(real: Sequence[QualityFrame], synthetic: Sequence[QualityFrame],
                  base: LabelConfig | None = None,
                  grid: Sequence[float] = TEMPERATURE_GRID) -> tuple[float, list[dict], list[dict]]:
    """The temperature chosen on all validation frames, and per held-out real frame.

    Parameters
    ----------
    real : sequence of QualityFrame
        Recorded frames with classes (NYU); each is held out once.
    synthetic : sequence of QualityFrame
        Synthetic validation rooms, always among the frames a choice looks at.
    base : LabelConfig, optional
        Everything but the temperature (default ``LabelConfig()``).
    grid : sequence of float

    Returns
    -------
    temperature : float
        Chosen on all the frames.
    folds : list of dict
        Per held-out frame: ``held_out``, the ``unary_temperature`` chosen on the others,
        the held-out frame's ``specks_pct``, ``components``, ``purity``, ``boundary_f`` at
        it, its ``beta0_purity``, and ``meets`` (both targets on the held-out frame).
    lines : list of dict
        Every :func:`quality_table` line (grid and beta 0, every frame).
    """
    base = base or LabelConfig()
    frames = list(real) + list(synthetic)
    lines = quality_table(frames, _grid_configs(base, grid))
    names = [f.name for f in frames]
    temperature, _ = choose_temperature(lines, names, grid)
    by = {(ln["frame"], ln["setting"]): ln for ln in lines}
    folds = []
    for held in real:
        t, _ = choose_temperature(lines, [n for n in names if n != held.name], grid)
        ln = by[(held.name, f"T{t:g}")]
        b0 = by[(held.name, "beta0")]["purity"]
        folds.append({"held_out": held.name, "unary_temperature": t,
                      "specks_pct": ln["specks_pct"], "components": ln["components"],
                      "purity": ln["purity"], "boundary_f": ln["boundary_f"],
                      "beta0_purity": b0,
                      "meets": bool(ln["specks_pct"] < MAX_SPECKS_PCT and ln["purity"] > b0)})
    return temperature, folds, lines
