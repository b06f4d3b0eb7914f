"""Plane fits of a map's structure surfaces (:func:`plane_fits`): how flat the floor and
each wall are and how vertical the walls stand, in the map frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pcseg.cloud.planes import fit_plane

__all__ = ["plane_fits"]


def plane_fits(points: np.ndarray, labels: np.ndarray, names: list[str],
               min_vertices: int = 50, inlier_m: float = 0.03) -> dict[str, dict[str, Any]]:
    """A RANSAC plane per floor, ceiling and wall label.

    Parameters
    ----------
    points : (N, 3) float, metres
        Map frame (z up).
    labels : (N,) int
    names : list of str
        Label names; ``floor``, ``ceiling`` and ``wall-*`` are fitted.
    min_vertices : int
        Labels with fewer vertices are left out.
    inlier_m : float
        RANSAC inlier distance.

    Returns
    -------
    dict of name -> dict
        ``rms_m`` (all of the label's vertices to the plane), ``inlier_rms_m``,
        ``inlier_fraction``, ``normal`` and, for walls, ``tilt_from_vertical_deg``; for
        floor and ceiling ``tilt_from_horizontal_deg`` and ``height_m``.
    """
    p = np.asarray(points, np.float64)
    out: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(names):
        if not (name in ("floor", "ceiling") or name.startswith("wall-")):
            continue
        sel = p[np.asarray(labels) == k]
        if len(sel) < min_vertices:
            continue
        if len(sel) > 60_000:
            sel = sel[np.linspace(0, len(sel) - 1, 60_000).astype(np.int64)]
        plane, inliers, rms = fit_plane(sel, distance_threshold_m=inlier_m)
        n = plane[:3] / np.linalg.norm(plane[:3])
        dist = sel @ n + plane[3] / np.linalg.norm(plane[:3])
        fit = {"vertices": int((np.asarray(labels) == k).sum()),
               "rms_m": float(np.sqrt(np.mean(dist ** 2))), "inlier_rms_m": float(rms),
               "inlier_fraction": float(inliers.mean()), "normal": n.tolist()}
        tilt = math.degrees(math.acos(min(1.0, abs(float(n[2])))))
        if name.startswith("wall-"):
            fit["tilt_from_vertical_deg"] = 90.0 - tilt
        else:
            fit["tilt_from_horizontal_deg"] = tilt
            fit["height_m"] = float(np.median(sel[inliers, 2]))
        out[name] = fit
    return out
