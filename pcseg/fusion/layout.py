"""The room's layout decided on the fused map (structure mode): :func:`map_layout`.

Per frame, the structure model sees only part of the room: a row of cabinets with no wall
behind it in view looks like a wall. On the map all frames are together, so the layout
is decided there, in the map frame (z up, floor at z = 0):

floor
    Upward-facing surface at the floor plane's height.
ceiling
    Downward-facing surface above the highest camera (by ``ceiling_clearance_m``).
walls
    The large vertical planes that bound the room: per wall direction (normals point into
    the room) the outermost well-supported plane; another plane of the same direction is
    a wall only where it does not stand in front of that one (an L-shaped room). Each
    gets its own label ``wall-1..N`` (by area), for the whole capture. Vertical surface
    in front of a wall (cabinet fronts, bookcases, furniture sides) is ``other``; points
    just behind a wall plane (a window recess, a door frame) stay wall. A plane with more
    map surface well behind it than on it (a free-standing cabinet), or with the floor
    going on beyond it, does not bound the room and is ``other``. The outermost plane is
    a wall even when only a small patch of it is seen (above a row of cabinets), if the
    frames voted it a wall; then the cabinet fronts in front of it are ``other``. Beside
    a wall and in front of its plane (an L-shaped room's inner wall, or a cabinet where
    the wall behind it is hidden: alike up to the cameras' height) the frames' votes
    decide, if they voted that wall a wall too where it lies more than a recess's depth
    behind (else they took the plane in front for the wall of the direction: ``other``).
    The layout is decided on neighbour-averaged normals
    (:func:`pcseg.fusion.labeled_map.finish_map`): far walls are fused from noisy depth.
other
    Everything else. Where geometry does not decide (on a wall plane, within the margin),
    the frames' votes do: a flat picture voted ``other`` stays ``other``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pcseg.structure.params import CEILING, FIRST_WALL, FLOOR, OTHER

log = logging.getLogger(__name__)

__all__ = ["MapWall", "MapLayout", "map_layout", "LAYOUT_NAMES"]

#: Labels of the map layout before the walls.
LAYOUT_NAMES = ("floor", "ceiling", "other")


@dataclass
class MapWall:
    """One wall plane of the map.

    Attributes
    ----------
    name : str
        ``wall-j``.
    normal : (3,) float64
        Unit normal into the room (horizontal), map frame.
    offset_m : float
        Plane ``normal . p = offset_m``.
    area_m2 : float
        Surface assigned to it.
    extent_m : (2,) float64
        Range along the wall's horizontal axis (``up x normal``).
    """

    name: str
    normal: np.ndarray
    offset_m: float
    area_m2: float
    extent_m: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "normal": self.normal.tolist(), "offset_m": self.offset_m,
                "area_m2": self.area_m2, "extent_m": self.extent_m.tolist()}


@dataclass
class MapLayout:
    """Labels of the map's points after :func:`map_layout`.

    Attributes
    ----------
    labels : (N,) int32
        0 floor, 1 ceiling, 2 other, 3.. walls.
    names : list of str
    walls : list of MapWall
    info : dict
    """

    labels: np.ndarray
    names: list[str]
    walls: list[MapWall]
    info: dict[str, Any] = field(default_factory=dict)


def _peaks_1d(values, weights, bin_size, min_weight, smooth=1):
    """Local maxima of a weighted histogram: (centre, weight) with weight >= min_weight."""
    if not len(values):
        return []
    lo, hi = float(values.min()) - bin_size, float(values.max()) + 2 * bin_size
    hist, edges = np.histogram(values, bins=np.arange(lo, hi, bin_size), weights=weights)
    if smooth:
        hist = np.convolve(hist, np.ones(2 * smooth + 1), mode="same")
    out = []
    for i in range(len(hist)):
        left = hist[i - 1] if i else -1
        right = hist[i + 1] if i + 1 < len(hist) else -1
        if hist[i] >= min_weight and hist[i] >= left and hist[i] > right:
            out.append(((edges[i] + edges[i + 1]) / 2, float(hist[i])))
    return out


def _directions(normals, areas, vertical, min_area_m2):
    """Wall directions: area-weighted peaks of the vertical normals' headings."""
    n = normals[vertical]
    w = areas[vertical]
    heading = np.degrees(np.arctan2(n[:, 1], n[:, 0]))
    bins = np.arange(-180, 181, 3.0)
    hist, _ = np.histogram(heading, bins=bins, weights=w)
    hist = np.convolve(np.concatenate([hist[-2:], hist, hist[:2]]), np.ones(5), "same")[2:-2]
    found = []
    order = np.argsort(-hist)
    for i in order:
        if hist[i] < min_area_m2:
            break
        c = (bins[i] + bins[i + 1]) / 2
        if any(abs(((c - f) + 180) % 360 - 180) < 25 for f in found):
            continue
        found.append(c)
    dirs = []
    for c in found:
        near = np.abs(((heading - c) + 180) % 360 - 180) < 12
        m = (n[near] * w[near, None]).sum(axis=0)
        m[2] = 0.0
        if np.linalg.norm(m) > 0:
            dirs.append(m / np.linalg.norm(m))
    return dirs


def _refine_direction(p, n, areas, vertical, d, rounds=2):
    """A wall direction refined on its largest plane (RANSAC through the points near it).

    The mean normal is biased by noise and by other surfaces; over a 5 m wall a
    1 degree error moves the plane by 9 cm from one end to the other, which would split
    one wall into several offsets.
    """
    from pcseg.cloud.planes import fit_plane
    for _ in range(rounds):
        member = vertical & (n @ d > math.cos(math.radians(20)))
        if member.sum() < 50:
            return d
        s = p[member] @ d
        hist, edges = np.histogram(s, bins=np.arange(s.min(), s.max() + 0.1, 0.05),
                                   weights=areas[member])
        peak = edges[int(hist.argmax())] + 0.025
        sel = np.flatnonzero(member & (np.abs(p @ d - peak) < 0.15))
        if len(sel) < 50:
            return d
        if len(sel) > 20_000:
            sel = sel[np.linspace(0, len(sel) - 1, 20_000).astype(np.int64)]
        plane, _, _ = fit_plane(p[sel], distance_threshold_m=0.02)
        m = np.array([plane[0], plane[1], 0.0])
        if np.linalg.norm(m) < 0.5:
            return d
        m /= np.linalg.norm(m)
        m = m if m @ d > 0 else -m
        if m @ d < math.cos(math.radians(10)):
            return d
        d = m
    return d


def _square_to(d, reference, square_deg):
    """``d`` turned to the nearest multiple of 90 degrees from ``reference`` when within
    ``square_deg`` of it (rooms are built square; a direction refined on a wall seen only
    in part can be 2 degrees off, which moves its plane by 7 cm at 2 m and leaves that
    end of the wall out of it)."""
    if square_deg <= 0:
        return d
    ang = math.atan2(d[1], d[0]) - math.atan2(reference[1], reference[0])
    step = math.pi / 2
    off = (ang + step / 2) % step - step / 2
    if abs(off) >= math.radians(square_deg) or off == 0:
        return d
    c, s_ = math.cos(-off), math.sin(-off)
    return np.array([c * d[0] - s_ * d[1], s_ * d[0] + c * d[1], 0.0])


def _overlap(a, b):
    """Length of the overlap of two ranges (negative: the gap between them)."""
    return min(a[1], b[1]) - max(a[0], b[0])


def _plane_candidates(p, n, nz, votes, plane_list, margin, aligned_deg, horizontal):
    """Per wall plane, the points that may join it (indices) and their |distance| to it:
    computed once, as the assignment is repeated while small planes are dropped."""
    voted_wall = (votes >= FIRST_WALL) & (np.abs(nz) < 0.5) & ~horizontal
    cos_aligned = math.cos(math.radians(aligned_deg))
    out = []
    for d, offset, extent, axis in plane_list:
        e = p @ d - offset
        t = p @ axis
        inside = (t > extent[0] - margin) & (t < extent[1] + margin)
        aligned = ((n @ d > cos_aligned) & ~horizontal) | voted_wall
        idx = np.flatnonzero(inside & aligned & (e < margin) & (e > -0.3))
        out.append((idx, np.abs(e[idx])))
    return out


def _assign(n_points, candidates, active):
    """Nearest wall plane (index, |distance|) of each point among the ``active`` planes
    (ties to the first)."""
    best = np.full(n_points, -1, np.int64)
    best_e = np.full(n_points, np.inf)
    for j in active:
        idx, dist = candidates[j]
        better = dist < best_e[idx]
        best[idx[better]] = j
        best_e[idx[better]] = dist[better]
    return best, best_e


def map_layout(points: np.ndarray, normals: np.ndarray, areas: np.ndarray,
               vote_labels: np.ndarray, vote_confidence: np.ndarray, camera_top_m: float,
               voxel_size_m: float = 0.02, min_wall_area_m2: float = 0.25,
               min_wall_height_m: float = 0.5, ceiling_clearance_m: float = 0.3,
               floor_tolerance_m: float | None = None, behind_m: float = 0.3,
               behind_ratio: float = 1.0, aligned_deg: float = 35.0,
               flat_other_confidence: float = 0.6, square_deg: float = 2.5,
               floor_normals: np.ndarray | None = None, small_wall_area_m2: float = 0.05,
               beside_wall_votes: float = 0.5, floor_beyond_m2: float = 0.01,
               min_direction_area_m2: float = 0.1) -> MapLayout:
    """Floor, ceiling, walls and other of a fused map (see the module docstring).

    Parameters
    ----------
    points : (N, 3) float, metres
        Map frame (z up, floor at z = 0).
    normals : (N, 3) float
        Unit normals, map frame.
    areas : (N,) float, m^2
        Surface each point stands for.
    vote_labels : (N,) int
        The frames' structure labels (0 floor, 1 ceiling, 2 other, 3.. walls; -1 none).
    vote_confidence : (N,) float
        Their share of the votes.
    camera_top_m : float
        Height of the highest camera.
    voxel_size_m : float
    min_wall_area_m2 : float
        Smallest plane that counts as a wall.
    min_wall_height_m : float
        Smallest vertical extent of a wall plane.
    ceiling_clearance_m : float
    floor_tolerance_m : float, optional
        Default ``max(0.05, 2.5 voxels)``.
    behind_m, behind_ratio : float
        A plane with more than ``behind_ratio`` times its own area of map surface more
        than ``behind_m`` behind it (over its extent) does not bound the room: not a wall.
    aligned_deg : float
        A point joins a wall plane when its normal is within this angle of the plane's
        (or the frames voted it a wall and it is near vertical).
    flat_other_confidence : float
        Points on a wall plane but more than 1.5 cm (0.6 voxel) in front of it, voted
        ``other`` with at least this share, stay ``other`` (pictures).
    square_deg : float
        A wall direction within this angle of square (a multiple of 90 degrees) to the
        largest wall's direction is made square; 0 keeps the directions as refined.
    floor_normals : (N, 3) float, optional
        Normals the floor is decided on (the TSDF's, when ``normals`` are smoothed);
        default ``normals``.
    small_wall_area_m2 : float
        The outermost plane of a direction is a wall from this area on (rather than
        ``min_wall_area_m2``, and whatever its height) when the frames voted it a wall
        (share ``beside_wall_votes``): a wall hidden behind a row of cabinets is seen
        only above them. It is not when a larger wall plane in front of it covers its
        extent (it is then a recess of that wall).
    beside_wall_votes : float
        A plane of the same direction in front of a wall but beside it (their extents do
        not overlap) is a wall only where at least this share of its area was voted wall
        by the frames, and of each wall more than ``behind_m`` behind it: seen up to the
        cameras' height, an L-shaped room's inner wall and a cabinet standing beside (or
        in front of the hidden part of) a wall look alike, and frames that voted a wall
        that far behind it ``other`` took the plane for that wall.
    floor_beyond_m2 : float
        A direction's outermost plane with more floor than this seen over ``behind_m``
        beyond it, anywhere along it, does not bound the room: not a wall (the floor of a
        room lies on the inner side of its outermost wall of every direction).
    min_direction_area_m2 : float
        Least vertical surface (m^2, within 7.5 degrees of heading) that makes a wall
        direction: a wall seen in a 0.3 m^2 patch beside a cabinet needs its direction.

    Returns
    -------
    MapLayout
    """
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    areas = np.asarray(areas, np.float64)
    votes = np.asarray(vote_labels)
    conf = np.asarray(vote_confidence, np.float64)
    z, nz = p[:, 2], n[:, 2]
    tol = floor_tolerance_m or max(0.05, 2.5 * voxel_size_m)
    margin = max(0.05, 2.5 * voxel_size_m)
    labels = np.full(len(p), OTHER, np.int32)

    # The floor's rim in the mesh bends its normals: near enough to z = 0 it is floor.
    # Decided on the unsmoothed normals where given: averaging bends the foot of a wall
    # towards up too.
    fz = nz if floor_normals is None else np.asarray(floor_normals, np.float64)[:, 2]
    floor = (np.abs(z) < tol) & ((fz > math.cos(math.radians(30)))
                                 | ((votes == FLOOR) & (fz > 0.3))
                                 | ((np.abs(z) < 0.4 * tol) & (fz > 0.3)))
    ceiling_zone = z > camera_top_m + ceiling_clearance_m
    ceiling = ceiling_zone & ((nz < -math.cos(math.radians(25)))
                              | ((votes == CEILING) & (nz < -0.3)))
    vertical = np.abs(nz) < math.sin(math.radians(25))

    # ---- wall planes: per direction, the outermost well-supported plane(s)
    walls: list[MapWall] = []
    dirs = _directions(n, areas, vertical & ~floor & ~ceiling, min_direction_area_m2)
    plane_list = []
    plane_min_area: list[float] = []
    refined = [_refine_direction(p, n, areas, vertical, d) for d in dirs]
    for d in refined:
        d = _square_to(d, refined[0], square_deg)
        member = np.flatnonzero(vertical & (n @ d > math.cos(math.radians(20))))
        axis = np.cross([0.0, 0.0, 1.0], d)
        # Projections once per direction (a map has 10^5..10^6 points and a direction a
        # dozen candidate planes); m_* are those of the direction's members.
        pd, t_all = p @ d, p @ axis
        m_pd, m_t, m_z, m_area = pd[member], t_all[member], z[member], areas[member]
        m_wall = votes[member] >= FIRST_WALL
        peaks = sorted(_peaks_1d(m_pd, m_area, 0.02, min_wall_area_m2 / 2))
        # Only the outermost plane may be a wall seen in a small patch: take the
        # outermost small peak too when it lies beyond every larger one.
        if small_wall_area_m2 < min_wall_area_m2:
            small_peaks = sorted(_peaks_1d(m_pd, m_area, 0.02, small_wall_area_m2 / 2))
            if small_peaks and (not peaks or small_peaks[0][0] < peaks[0][0]):
                peaks = small_peaks[:1] + peaks
        chosen = []  # (offset, extent, small, wall-vote share)
        for k, (offset, _) in enumerate(peaks):
            outermost = k == 0
            on = np.abs(m_pd - offset) < margin
            small = m_area[on].sum() < min_wall_area_m2
            if small and not (outermost and m_area[on].sum() >= small_wall_area_m2):
                continue
            # The histogram bin's centre, refined to the points' median offset.
            offset = float(np.median(m_pd[on]))
            on = np.abs(m_pd - offset) < margin
            on_area = m_area[on].sum()
            zs = m_z[on]
            wall_votes = m_area[on & m_wall].sum() / max(on_area, 1e-12)
            if not small and np.percentile(zs, 98) - np.percentile(zs, 2) < min_wall_height_m:
                small = outermost and on_area >= small_wall_area_m2
                if not small:
                    continue
            if small and wall_votes < beside_wall_votes:
                continue
            extent = np.percentile(m_t[on], [1, 99])
            # A wall bounds the room: the map does not go on behind it. Surface seen
            # well behind a plane over its extent (a free-standing cabinet's front with
            # the room's wall and floor beyond it) makes it furniture.
            behind = (pd < offset - behind_m) & (t_all > extent[0]) & (t_all < extent[1])
            if areas[behind].sum() > behind_ratio * on_area:
                continue
            ahead = [c for c in chosen if offset > c[0] + margin]
            # Nor does the room's floor: floor seen beyond the plane of a direction's
            # outermost wall would be outside the room (a cabinet front whose wall was
            # never seen, with the floor beside it going on to the wall).
            if not ahead and areas[floor & (pd < offset - behind_m)].sum() \
                    > floor_beyond_m2:
                continue
            # A plane in front of a chosen one, over its extent, is furniture. In front of
            # a wall but beside it (an L-shaped room's inner wall, or a cabinet where the
            # wall behind it is hidden) or of a wall seen only in part, the frames' votes
            # decide: up to the cameras' height the map cannot tell the two apart.
            if any(not sm and _overlap(extent, e) > 0.2 * (extent[1] - extent[0])
                   for _, e, sm, _ in ahead):
                continue
            # The votes are evidence only while the frames voted the wall behind it a wall
            # too, where it is more than a recess's depth behind (``behind_m``, the frames'
            # own recess depth: nearer, a frame takes the front for the wall and the plane
            # behind for a recess in it by design). Beyond, frames that call that wall
            # `other` took this plane for the direction's wall, which the map knows it is
            # not (room 46: the first frames see a tall cabinet's front fill the view
            # beside a strip of the wall and fit no plane to the strip; the tracked frames
            # after keep that reading, even those that alone call the strip the wall).
            if ahead and (wall_votes < beside_wall_votes or any(
                    wv < beside_wall_votes and offset - o > behind_m
                    for o, _, _, wv in ahead)):
                continue
            # A wall in front of a small outermost plane and over it: that one was a
            # recess of this wall (a window's reveal; its points join this wall, being
            # just behind it), not a wall of its own.
            chosen = [(o, e, sm, wv) for o, e, sm, wv in chosen if not (
                sm and offset > o + margin and _overlap(extent, e) > 0.2 * (e[1] - e[0]))]
            chosen.append((offset, extent, small, wall_votes))
        for offset, extent, small, _ in chosen:
            plane_list.append((d, float(offset), extent, axis))
            plane_min_area.append(small_wall_area_m2 if small else min_wall_area_m2)

    # ---- assign: each vertical point to the wall plane it lies on (or just behind).
    # A plane that ends up with too little surface is dropped and its points assigned
    # again among the others: a spurious direction (19 degrees off a wall) makes a row
    # of small planes that cut across the wall and took its points, nearest first, out
    # of the real wall (they became "other").
    active = list(range(len(plane_list)))
    candidates = _plane_candidates(p, n, nz, votes, plane_list, margin, aligned_deg,
                                   floor | ceiling)
    for _ in range(4):
        best, best_e = _assign(len(p), candidates, active)
        # Flat objects on a wall (pictures) that the frames call "other" stay "other".
        flat_other = (votes == OTHER) & (conf >= flat_other_confidence) & \
            (best_e > max(0.015, 0.6 * voxel_size_m))
        on_wall = (best >= 0) & ~flat_other
        areas_by_plane = np.bincount(best[on_wall], weights=areas[on_wall],
                                     minlength=len(plane_list))
        kept = [j for j in active if areas_by_plane[j] >= plane_min_area[j]]
        if len(kept) == len(active):
            break
        active = kept
    order = [j for j in np.argsort(-areas_by_plane)
             if j in active and areas_by_plane[j] >= plane_min_area[j]]
    for rank, j in enumerate(order):
        d, offset, extent, _ = plane_list[j]
        walls.append(MapWall(f"wall-{rank + 1}", d, offset, float(areas_by_plane[j]),
                             np.asarray(extent, np.float64)))
        labels[on_wall & (best == j)] = FIRST_WALL + rank
    labels[floor] = FLOOR
    labels[ceiling] = CEILING
    names = list(LAYOUT_NAMES) + [w.name for w in walls]
    info = {"wall_directions": len(dirs), "wall_planes_considered": len(plane_list),
            "floor_tolerance_m": tol, "wall_margin_m": margin}
    log.info("map layout: %d walls from %d directions", len(walls), len(dirs))
    return MapLayout(labels, names, walls, info)
