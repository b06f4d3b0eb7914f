"""Pictures, boards and doors flush with a wall: region evidence that they are ``other``.

The geometry cannot tell a framed picture, a notice board or a door from the wall it hangs
on (they lie on the wall plane, within ``wall_front_margin_m``), but NYU labels them
``other``, and so does :mod:`pcseg.synth`. Their colour sets them apart:
:func:`picture_mask` finds, among the cells that the geometric labeling gives to a wall,
connected regions whose Lab colour lies more than ``spread_factor`` robust spreads from
that wall's median (any of L, a, b), fills their holes (a diploma's white sheet inside its
dark frame), and keeps those that

- are compact: at least ``min_fill`` of their bounding box (not a skirting board with a
  shadow up a corner);
- lie on the wall plane (``on_wall_share`` of their cells are a wall's by geometry);
- are small beside their wall (at most ``max_wall_share`` of its cells: a wall half in
  shade is still the wall);
- are enclosed by that wall: ``enclosed_share`` of the ring of cells round them are the
  same wall or the floor (a door stands on the floor);
- look like an object, not like shade: of another hue or textured (a frame round a sheet,
  a painting), or else a rectangle (``rect_fill`` of the box) with no furniture within
  ``shadow_gap`` cells (a cabinet's shadow on the wall beside it is a rectangle of the
  wall's hue too);
- are of picture to door size, from the points: ``min_size_m`` to ``max_size_m`` along the
  wall and along up.

The work is on a grid of about 160 columns (every 2nd pixel at 320x240, every 4th at
640x480), about 1-2 ms a frame (more where pictures are found); each pixel takes its
cell's verdict.

:func:`pcseg.structure.model.add_picture_evidence` adds
:attr:`pcseg.structure.params.StructureParams.picture_cost` to the wall labels' geometric
cost on these pixels: region-level evidence in the unaries, so the CRF's colour terms and
smoothing still decide the boundary.

Limits: a picture cut by the image border loses its frame on that side, so its sheet is
not filled in and what is left is not compact; a door or a blind of the wall's own
colour, or one joined in one region with a window and a radiator below it (NYU 0175's
blind), is not found; a region of the wall's hue without texture is kept only as a
rectangle away from furniture. In a tracked sequence
(:meth:`pcseg.structure.tracking.TrackedStructureModel.track`) only the frames whose model
is fitted or refitted get the evidence: a model that is only moved has its geometric costs
computed inside the unaries' pass, with no geometric labeling to find regions on.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from pcseg.structure.params import FIRST_WALL, FLOOR, OTHER

if TYPE_CHECKING:
    from pcseg.crf.features import Features
    from pcseg.structure.walls import Wall

log = logging.getLogger(__name__)

# Robust spread floors (Lab units): a flat synthetic wall has almost no spread, and a
# distance in units of a near-zero spread would call every speck of noise a picture.
_MIN_SPREAD = np.array([4.0, 2.5, 2.5], np.float32)


@dataclass(frozen=True)
class PictureTests:
    """The tests by which :func:`picture_mask` keeps a region (module docstring).

    Attributes
    ----------
    spread_factor : float
        A pixel differs from its wall when its Lab distance to the wall's median, in units
        of the wall's robust spread, is above this.
    min_size_m, max_size_m : float, metres
        Extent of a region along the wall and along up.
    on_wall_share, enclosed_share, max_wall_share : float
        The region's tests (module docstring).
    min_fill : float
        Least share of its bounding box that a region (holes filled) covers: pictures,
        boards and doors are compact; a skirting board with a shadow up a corner is not.
    hue_spreads, texture_spreads, rect_fill : float
        A region is kept only if it covers at least ``rect_fill`` of its bounding box, or
        its mean a/b lie more than ``hue_spreads`` of the wall's spread from the wall's
        median, or the standard deviation of its L is more than ``texture_spreads``
        times the wall's spread of L: a shadow is none of these.
    shadow_gap : int
        A region kept for its shape alone (the wall's hue, smooth) must have no "other"
        cell of the geometric labeling within this many cells of the working grid.
    min_cells : int
        Least size of a region, in cells of the working grid.
    work_width : int
        The regions are found on every n-th row and column, n the image width over this
        (rounded; 1 for an image this narrow or narrower), and the mask is scaled back.
    """

    spread_factor: float = 3.0
    min_size_m: float = 0.15
    max_size_m: float = 2.5
    on_wall_share: float = 0.8
    enclosed_share: float = 0.7
    max_wall_share: float = 0.5
    min_fill: float = 0.5
    hue_spreads: float = 2.0
    texture_spreads: float = 2.0
    rect_fill: float = 0.75
    shadow_gap: int = 3
    min_cells: int = 8
    work_width: int = 160


def picture_mask(features: Features, labels: np.ndarray, walls: list[Wall], up: np.ndarray,
                 tests: PictureTests | None = None) -> np.ndarray:
    """Pixels of pictures, boards and doors on the walls (see the module docstring).

    Parameters
    ----------
    features : pcseg.crf.features.Features
    labels : (H, W) int32
        The geometric labeling (argmin of the geometric costs; -1 where invalid).
    walls : list of pcseg.structure.walls.Wall
        Label ``FIRST_WALL + j`` is ``walls[j]``.
    up : (3,) float
        Gravity's up in camera coordinates.
    tests : PictureTests, optional
        Default ``PictureTests()``.

    Returns
    -------
    (H, W) bool
        True on the pixels found.
    """
    mask = np.zeros(labels.shape, bool)
    block = picture_block(features, labels, walls, up, tests)
    if block is not None:
        rows, cols, found = block
        mask[rows, cols] = found
    return mask


def picture_block(features: Features, labels: np.ndarray, walls: list[Wall], up: np.ndarray,
                  tests: PictureTests | None = None) -> tuple[slice, slice, np.ndarray] | None:
    """:func:`picture_mask` as the block of the frame that holds every region found: the
    same parameters; returns ``(rows, cols, mask)``, ``mask`` (h, w) bool the pixels of
    ``labels[rows, cols]`` found, or None when none is."""
    full_h, full_w = labels.shape
    if not walls:
        return None
    # On a grid of about 160 columns: a picture is still tens of cells there, and every
    # step below costs a 16th of what it would at 640x480.
    tests = tests or PictureTests()
    step = max(1, int(round(full_w / tests.work_width)))
    grid = _Grid(features, labels, walls, up, step)
    # Each wall's colour from every s-th row and column, about 1000 cells of it at most.
    sub = [max(1, int(np.sqrt(c / 1000))) for c in grid.n_wall]
    colours = [_wall_colour(grid.lab[::sub[j], ::sub[j]][
        grid.labels[::sub[j], ::sub[j]] == FIRST_WALL + j]) if grid.n_wall[j] >= 50 else None
        for j in range(len(walls))]
    found = _regions(grid, colours, tests)
    r = np.flatnonzero(found.any(axis=1))
    if not len(r):
        return None
    c = np.flatnonzero(found.any(axis=0))
    # Each pixel takes its cell's verdict (pixel y is in cell y // step), on the block of
    # the found cells only.
    rows = slice(r[0] * step, min((r[-1] + 1) * step, full_h))
    cols = slice(c[0] * step, min((c[-1] + 1) * step, full_w))
    cells = found[r[0]:r[-1] + 1, c[0]:c[-1] + 1]
    if step > 1:
        cells = np.repeat(np.repeat(cells, step, axis=0), step, axis=1)
    cells = cells[:rows.stop - rows.start, :cols.stop - cols.start]
    # Only pixels the geometry gives to a wall: the evidence never touches the floor.
    return rows, cols, cells & (labels[rows, cols] >= FIRST_WALL)


class _Grid:
    """The frame on the working grid: labels, Lab, wall label counts."""

    def __init__(self, features, labels, walls, up, step):
        self.labels = np.ascontiguousarray(labels[::step, ::step])
        self.lab = np.ascontiguousarray(features.lab[::step, ::step])
        self.points, self.step, self.walls = features.points, step, walls
        self.up = np.asarray(up, np.float64)
        wall = self.labels >= FIRST_WALL
        self.n_wall = np.bincount(self.labels[wall] - FIRST_WALL, minlength=len(walls))


def _wall_colour(lab):
    """Median and robust spread (median absolute deviation, floored) of one wall's cells'
    Lab ((N, 3) float32)."""
    sample = lab
    mid = len(sample) // 2
    med = np.partition(sample, mid, axis=0)[mid]
    mad = np.partition(np.abs(sample - med), mid, axis=0)[mid]
    return med, np.maximum(1.4826 * mad, _MIN_SPREAD)


def _regions(grid, colours, tests):
    """(h, w) bool cells of the regions found, with each wall's colour (None: a wall too
    small to have one)."""
    labels_w, lab, walls = grid.labels, grid.lab, grid.walls
    h, w = labels_w.shape
    none = np.zeros((h, w), bool)
    # A wall cell is far from its wall's colour when any channel (L for shade, a/b for
    # hue) is more than spread_factor spreads off.
    far = np.zeros((h, w), np.uint8)
    medians = np.zeros((len(walls), 3), np.float32)
    spreads = np.ones((len(walls), 3), np.float32)
    for j, colour in enumerate(colours):
        if colour is None:
            continue
        med, spread = colour
        medians[j], spreads[j] = med, spread
        off = tests.spread_factor * spread
        inside = cv2.inRange(lab, med - off, med + off)
        far[(labels_w == FIRST_WALL + j) & (inside == 0)] = 1
    if not far.any():
        return none
    # Join a frame's pieces across thin gaps, then fill the regions' holes (a sheet inside
    # its frame): what the image border cannot reach around them.
    far = cv2.morphologyEx(far, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    pad = np.pad(far, 1)
    cv2.floodFill(pad, None, (0, 0), 2)
    filled = (pad[1:-1, 1:-1] != 2).view(np.uint8)
    n, comp, stats, _ = cv2.connectedComponentsWithStats(filled, connectivity=8)
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    box = (stats[:, cv2.CC_STAT_WIDTH] * stats[:, cv2.CC_STAT_HEIGHT]).astype(np.float64)
    keep = (area >= tests.min_cells) & (area >= tests.min_fill * box)
    keep[0] = False
    if not keep.any():
        return none
    # Per region (one bincount each over the grid): its cells' labels, the labels of the
    # ring of cells around it, its colour moments and its points' spread along the wall
    # and along up.
    k = FIRST_WALL + len(walls)
    cell = comp.ravel()
    lbl = labels_w.ravel()
    table = np.bincount(cell * (k + 1) + (lbl + 1), minlength=n * (k + 1)).reshape(n, k + 1)
    j = table[:, 1 + FIRST_WALL:].argmax(axis=1)
    on_wall = table[:, 1 + FIRST_WALL:].sum(axis=1)
    keep &= on_wall >= tests.on_wall_share * area
    keep &= area <= tests.max_wall_share * grid.n_wall[j]
    grown = cv2.dilate(comp.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)
    ring = (comp == 0) & (grown > 0)
    ring_cell, ring_lbl = grown[ring], labels_w[ring]
    ring_n = np.bincount(ring_cell[ring_lbl >= 0], minlength=n).astype(np.float64)
    ring_ok = np.bincount(ring_cell, weights=(ring_lbl == FIRST_WALL + j[ring_cell])
                          | (ring_lbl == FLOOR), minlength=n)
    if log.isEnabledFor(logging.DEBUG):
        for i in np.nonzero(keep | ((area >= tests.min_cells) & (np.arange(n) > 0)))[0]:
            log.debug("region %d cells, box %dx%d at (%d, %d): fill %.2f, on wall %.2f, "
                      "of wall %.2f, ring %.2f", area[i], stats[i, 2], stats[i, 3],
                      stats[i, 0], stats[i, 1], area[i] / box[i], on_wall[i] / area[i],
                      area[i] / max(grid.n_wall[j[i]], 1), ring_ok[i] / max(ring_n[i], 1))
    keep &= ring_ok >= tests.enclosed_share * np.maximum(ring_n, 1)
    keep &= ring_n > 0
    log.debug("picture regions: %d of %d cells and fill, %d enclosed on a wall",
              np.count_nonzero((area >= tests.min_cells)
                               & (area >= tests.min_fill * box)) - 1, n - 1,
              np.count_nonzero(keep))
    if not keep.any():
        return none
    # A shadow on the wall (a cabinet's, light falloff) is the wall's hue, darker,
    # smooth, and seldom a rectangle; a picture, a board or a door fills its box (a
    # quadrilateral in the image), or differs in hue, or is textured (a frame round a
    # sheet, a painting).
    # (Moments over the cells of the regions still kept only.)
    idx = np.flatnonzero(keep[cell])
    c_in = cell[idx]
    flat = lab.reshape(-1, 3)[idx].astype(np.float64)
    mean = np.stack([np.bincount(c_in, weights=flat[:, c], minlength=n) for c in range(3)], 1)
    mean /= np.maximum(area, 1)[:, None]
    l2 = np.bincount(c_in, weights=flat[:, 0] ** 2, minlength=n) / np.maximum(area, 1)
    texture = np.sqrt(np.maximum(l2 - mean[:, 0] ** 2, 0)) / spreads[j, 0]
    hue_off = np.max(np.abs(mean[:, 1:] - medians[j, 1:]) / spreads[j, 1:], axis=1)
    for i in np.nonzero(keep)[0]:
        log.debug("picture region %d cells, box %dx%d at (%d, %d), fill %.2f, hue %.1f, "
                  "texture %.1f", area[i], stats[i, 2], stats[i, 3], stats[i, 0],
                  stats[i, 1], area[i] / box[i], hue_off[i], texture[i])
    # A region of the wall's hue and smooth is kept by its shape only when no furniture
    # ("other" by geometry) lies within ``shadow_gap`` cells: a cabinet's shadow on the
    # wall beside it is a rectangle too.
    looks = (hue_off >= tests.hue_spreads) | (texture >= tests.texture_spreads)
    near = cv2.dilate((labels_w == OTHER).view(np.uint8),
                      np.ones((2 * tests.shadow_gap + 1, 2 * tests.shadow_gap + 1), np.uint8))
    by_furniture = np.bincount(c_in, weights=near.ravel()[idx], minlength=n) > 0
    keep &= looks | ((area >= tests.rect_fill * box) & ~by_furniture)
    if not keep.any():
        return none
    # Metric size: a rectangle's extent is sqrt(12) standard deviations of its points
    # (on its wall's plane only: no flying pixels at its edges).
    up = grid.up
    dirs = np.array([w_.direction for w_ in walls], np.float64)
    along = np.cross(up, dirs)
    along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-9)
    idx = idx[keep[c_in] & (lbl[idx] == FIRST_WALL + j[c_in])]
    c_sel = cell[idx]
    rows, cols = np.divmod(idx, w)
    pts = grid.points[rows * grid.step, cols * grid.step].astype(np.float64)
    u = np.einsum("ij,ij->i", pts, along[j[c_sel]])
    v = pts @ up
    cnt = np.maximum(np.bincount(c_sel, minlength=n), 1)
    size = []
    for q in (u, v):
        m1 = np.bincount(c_sel, weights=q, minlength=n) / cnt
        m2 = np.bincount(c_sel, weights=q * q, minlength=n) / cnt
        size.append(np.sqrt(12 * np.maximum(m2 - m1 ** 2, 0)))
    for sz in size:
        keep &= (sz >= tests.min_size_m) & (sz <= tests.max_size_m)
    for i in np.nonzero(keep)[0]:
        log.debug("picture: %d cells at (%d, %d), %.2f x %.2f m", area[i], stats[i, 0],
                  stats[i, 1], size[0][i], size[1][i])
    return keep[comp]
