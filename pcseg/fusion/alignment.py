"""The map frame: gravity-aligned, z up, the floor at z = 0 (:func:`map_alignment`).

World is the frame of the input poses (or the first camera when the poses came from
odometry). The map frame is world rotated so that z is up and translated so that the
floor plane is z = 0; about z it is turned so that the room's dominant wall direction
is the x axis (a floor plan then has its walls along the picture's edges).

Up starts from the frames' gravity estimates (``up_hint``) and is refined on the whole
map's normals (:func:`pcseg.cloud.gravity.up_from_normals`: parallel to the horizontal
surfaces, perpendicular to the vertical ones). The floor is a RANSAC plane
(:func:`pcseg.cloud.planes.fit_plane`) through the upward-facing points labeled floor
(structure mode) or the lowest well-supported upward-facing height below the cameras.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pcseg.cloud.gravity import up_from_normals
from pcseg.cloud.planes import fit_plane

log = logging.getLogger(__name__)

__all__ = ["Alignment", "map_alignment", "transform_points", "transform_points_back",
           "rotate_vectors"]

#: Normals within this angle of up face up (floor candidates).
_HORIZONTAL_DEG = 12.0
#: Normals within this angle of horizontal are vertical surfaces (wall candidates).
_VERTICAL_DEG = 12.0
_MAX_SAMPLES = 120_000


@dataclass
class Alignment:
    """The map frame of a capture.

    Attributes
    ----------
    map_from_world : (4, 4) float64
        Rigid transform, world -> map.
    gravity : (3,) float64
        Gravity-up unit vector in world coordinates.
    floor_found : bool
        A floor plane was found (else z = 0 is the lowest surface).
    floor_rms_m : float or None
        RMS distance of the floor inliers to their plane.
    info : dict
        How it was found (JSON-ready).
    """

    map_from_world: np.ndarray
    gravity: np.ndarray
    floor_found: bool
    floor_rms_m: float | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"map_from_world": self.map_from_world.tolist(),
                "gravity": self.gravity.tolist(), "floor_found": self.floor_found,
                "floor_rms_m": self.floor_rms_m, **self.info}


def transform_points(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) float32 points mapped by a (4, 4) rigid transform."""
    t = np.asarray(transform, np.float64)
    return (np.asarray(points, np.float64) @ t[:3, :3].T + t[:3, 3]).astype(np.float32)


def transform_points_back(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 3) float32 points mapped by the inverse of a (4, 4) rigid transform."""
    return transform_points(np.linalg.inv(np.asarray(transform, np.float64)), points)


def rotate_vectors(transform: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """(N, 3) float32 directions rotated by a (4, 4) rigid transform."""
    return (np.asarray(vectors, np.float64) @ np.asarray(transform)[:3, :3].T).astype(
        np.float32)


def _subsample(n: int, max_n: int) -> np.ndarray:
    return np.linspace(0, n - 1, max_n).astype(np.int64) if n > max_n else np.arange(n)


def _dominant_heading(normals: np.ndarray, up: np.ndarray, e1: np.ndarray, e2: np.ndarray
                      ) -> float:
    """Heading (radians, from e1 towards e2) of the dominant wall normal, modulo 90 deg."""
    vertical = np.abs(normals @ up) < math.sin(math.radians(_VERTICAL_DEG))
    if vertical.sum() < 10:
        return 0.0
    n = normals[vertical]
    ang = np.arctan2(n @ e2, n @ e1)
    # Manhattan: four wall directions fold onto one by taking 4x the angle.
    c, s = np.cos(4 * ang), np.sin(4 * ang)
    hist, edges = np.histogram(np.degrees(np.arctan2(s, c)), bins=180, range=(-180, 180))
    hist = np.convolve(np.concatenate([hist[-3:], hist, hist[:3]]), np.ones(5) / 5,
                       mode="same")[3:-3]
    peak = (edges[int(hist.argmax())] + 1.0)
    # Refine by the circular mean of the folded angles near the peak.
    near = np.abs(((np.degrees(np.arctan2(s, c)) - peak) + 180) % 360 - 180) < 6
    if near.any():
        peak = math.degrees(math.atan2(s[near].mean(), c[near].mean()))
    return math.radians(peak) / 4


def map_alignment(points: np.ndarray, normals: np.ndarray, up_hint: np.ndarray,
                  camera_positions: np.ndarray, floor_mask: np.ndarray | None = None,
                  refine_up: bool = True) -> Alignment:
    """The map frame of a fused surface.

    Parameters
    ----------
    points : (N, 3) float, metres
        Surface points in world coordinates.
    normals : (N, 3) float
        Their unit normals.
    up_hint : (3,) float
        Gravity-up from the frames, world coordinates.
    camera_positions : (M, 3) float, metres
        Camera centres in world coordinates (the floor is below them).
    floor_mask : (N,) bool, optional
        Points labeled floor; the floor plane is fitted to them when enough face up.
    refine_up : bool
        Refine up on the map's normals.

    Returns
    -------
    Alignment
    """
    pts = np.asarray(points, np.float64)
    nrm = np.asarray(normals, np.float64)
    up = np.asarray(up_hint, np.float64)
    up = up / max(np.linalg.norm(up), 1e-12)
    info: dict[str, Any] = {"up_hint": up.tolist()}
    if refine_up and len(nrm) >= 100:
        idx = _subsample(len(nrm), _MAX_SAMPLES)
        refined, _ = up_from_normals(nrm[idx], up)
        change = math.degrees(math.acos(float(np.clip(refined @ up, -1, 1))))
        # The map's normals refine up; a large jump means they settled on a wall axis.
        if change < 20.0:
            up = refined
        info["up_refined_deg"] = change
    cams = np.asarray(camera_positions, np.float64).reshape(-1, 3)
    cam_h = cams @ up
    h = pts @ up
    facing_up = (nrm @ up) > math.cos(math.radians(_HORIZONTAL_DEG))
    below = h < (cam_h.min() if len(cam_h) else np.inf) - 0.3
    candidates = facing_up & below
    floor_found, rms, floor_h = False, None, None
    method = "lowest surface"
    if floor_mask is not None and (candidates & floor_mask).sum() >= 50:
        sel = candidates & floor_mask
        method = "floor label"
    elif candidates.sum() >= 50:
        # The lowest well-supported height of upward-facing surface.
        hist, edges = np.histogram(h[candidates], bins=np.arange(h[candidates].min() - 0.02,
                                                                 h[candidates].max() + 0.04,
                                                                 0.02))
        strong = np.flatnonzero(hist >= max(0.25 * hist.max(), 30))
        lo = edges[strong[0]] if strong.size else edges[int(hist.argmax())]
        sel = candidates & (np.abs(h - (lo + 0.01)) < 0.06)
        method = "lowest upward-facing surface"
    else:
        sel = None
    if sel is not None and sel.sum() >= 3:
        idx = np.flatnonzero(sel)[_subsample(int(sel.sum()), 50_000)]
        plane, inliers, rms = fit_plane(pts[idx], distance_threshold_m=0.02)
        n = plane[:3] if plane[:3] @ up > 0 else -plane[:3]
        tilt = math.degrees(math.acos(float(np.clip(n @ up, -1, 1))))
        info["floor_tilt_to_up_deg"] = tilt
        if tilt < 5.0:
            floor_found = True
            # A large, level floor fixes up better than any normal histogram.
            if inliers.sum() > 1000:
                up = n
            floor_h = float(np.median(pts[idx][inliers] @ up))
            rms = float(rms)
    if floor_h is None:
        floor_h = float(np.percentile(h, 0.5)) if len(h) else 0.0
        rms = None
        method = "lowest surface"
        log.warning("no floor plane found in the map; z = 0 is its lowest surface")
    info["floor_method"] = method
    e1 = np.array([1.0, 0.0, 0.0]) - up[0] * up
    if np.linalg.norm(e1) < 0.5:
        e1 = np.array([0.0, 1.0, 0.0]) - up[1] * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    yaw = _dominant_heading(nrm[_subsample(len(nrm), _MAX_SAMPLES)], up, e1, e2)
    x = math.cos(yaw) * e1 + math.sin(yaw) * e2
    y = np.cross(up, x)
    m = np.eye(4)
    m[:3, :3] = np.stack([x, y, up])
    m[2, 3] = -floor_h
    info["yaw_deg"] = math.degrees(yaw)
    return Alignment(m, up, floor_found, rms, info)
