"""The ablation's data: synthetic sequences and the NYU labeled frames, with ground truth.

:func:`synth_sequences` renders sequences of :mod:`pcseg.synth` (consecutive frames at
30 Hz, so the frame cliques are real), with every wall a class of its own as in the
paper's re-labeled ground truth (its Fig. 7, :func:`split_wall_truth`).
:func:`nyu_sequences` reads the single NYU labeled frames with the four structure
classes. A single frame has no previous frame; for the two frame-term rows each NYU frame
is preceded by a *pseudo-previous frame*: the same image shifted by a few pixels
(:func:`shifted_frame`, as a small camera pan would), labeled first and not scored. That
tests the mechanism, not real temporal evidence, and the tables mark it.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.evaluation.training import STRUCTURE_NAMES, read_label_image, read_label_map
from pcseg.io.frame import Frame, load_frame
from pcseg.io.intrinsics import Intrinsics

__all__ = ["CLASS_NAMES", "DATA_SETS", "NYU_FRAMES", "WALL_ID_BASE", "AblationFrame",
           "AblationSequence", "nyu_sequences", "shifted_frame", "split_wall_truth",
           "synth_sequences"]

DATA_SETS = ("nyu", "synth")

#: Class names of the ablation's ground truth (the ``structure`` label kind).
CLASS_NAMES = STRUCTURE_NAMES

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
class AblationFrame:
    """One frame of an ablation sequence.

    Attributes
    ----------
    frame : pcseg.io.frame.Frame
    gt : (H, W) int32 or None
        Ground-truth class ids (0 = unlabeled); None for frames that are not scored.
    names : dict of int to str, optional
        Class names by id (default :data:`CLASS_NAMES`).
    """

    frame: Frame
    gt: np.ndarray | None = None
    names: dict[int, str] | None = None


@dataclass
class AblationSequence:
    """Frames labeled in order; only items with ground truth are scored.

    Attributes
    ----------
    name : str
    items : list of AblationFrame
    pseudo : bool
        True when the earlier frames are made-up (shifted copies), not recorded.
    """

    name: str
    items: list[AblationFrame]
    pseudo: bool = False


def _resize_frame(frame: Frame, labels: np.ndarray,
                  size: tuple[int, int]) -> tuple[Frame, np.ndarray]:
    """Frame and labels at ``size`` (w, h): colour by area, depth and labels by nearest."""
    w, h = size
    if frame.shape == (h, w):
        return frame, labels
    color = cv2.resize(frame.color, (w, h), interpolation=cv2.INTER_AREA)
    depth = cv2.resize(frame.depth_m, (w, h), interpolation=cv2.INTER_NEAREST)
    labels = cv2.resize(labels.astype(np.uint16), (w, h), interpolation=cv2.INTER_NEAREST)
    return (Frame(color, depth, frame.intrinsics.scaled(w, h), name=frame.name),
            labels.astype(np.int32))


def shifted_frame(frame: Frame, dx_px: int, dy_px: int) -> Frame:
    """The frame's content moved by (dx, dy) pixels; uncovered pixels have no depth.

    Parameters
    ----------
    frame : pcseg.io.frame.Frame
    dx_px, dy_px : int
        Content moves right / down by this much (``out[y, x] = in[y - dy, x - dx]``).

    Returns
    -------
    pcseg.io.frame.Frame
        Named ``<name>-shifted``.
    """
    h, w = frame.shape
    m = np.float32([[1, 0, dx_px], [0, 1, dy_px]])
    color = cv2.warpAffine(frame.color, m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_REPLICATE)
    depth = cv2.warpAffine(frame.depth_m, m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return Frame(color, depth, frame.intrinsics, name=f"{frame.name}-shifted")


def nyu_sequences(root: str | PathLike, size: tuple[int, int] | None = (320, 240),
                  shift_px: tuple[int, int] = (6, 3),
                  frames: list[str] | None = None) -> list[AblationSequence]:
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
    merge = read_label_map("nyu13-to-structure")
    out = []
    for n in names:
        color, depth, scale, labels, k, (w, h) = NYU_FRAMES[n]
        d = root / n
        frame = load_frame(d / color, d / depth, Intrinsics(w, h, *k), depth_scale=scale)
        frame.name = f"nyu_{n}"
        gt = merge.apply(read_label_image(d / labels, "nyu13"))
        if size is not None:
            frame, gt = _resize_frame(frame, gt, size)
        prev = shifted_frame(frame, *shift_px)
        out.append(AblationSequence(frame.name, [AblationFrame(prev), AblationFrame(frame, gt)],
                                    pseudo=True))
    return out


#: Ground-truth id of the wall with instance id i when walls are split: WALL_ID_BASE + i.
WALL_ID_BASE = 100


def split_wall_truth(classes: np.ndarray,
                     instances: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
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


def synth_sequences(n_sequences: int = 3, n_frames: int = 6, size: tuple[int, int] = (320, 240),
                    first_seed: int = 1, noise: bool = True,
                    split_walls: bool = True) -> list[AblationSequence]:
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
            items.append(AblationFrame(sf.frame, gt, names))
        out.append(AblationSequence(f"synth{seed}", items))
    return out
