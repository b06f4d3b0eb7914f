"""Plane fits of a map's structure surfaces (:func:`plane_fits`): how flat the floor and
each wall are and how vertical the walls stand, in the map frame."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pcseg.cloud.planes import fit_plane

__all__ = ["plane_fits"]


def plane_fits(points: np.ndarray, labels: np.ndarray, names: list[str],
               min_vertices: int = 50, inlier_m: float = 0.03,
               junction_m: float = 0.0) -> dict[str, dict[str, Any]]:
    """A RANSAC plane per floor, ceiling and wall label.

    A wall is fitted on its vertices at least ``junction_m`` above the floor (z = 0) and,
    when a ceiling is fitted, as far below it: within one truncation distance of the
    floor the TSDF of the wall and that of the floor overlap, and marching cubes rounds
    the corner there, so the wall's foot (skirting boards are wall) bends away from its
    plane. ``vertices`` and ``rms_m`` still count all of the label's vertices; the fit's
    own are ``fit_vertices``.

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
    junction_m : float
        The band above the floor and below the ceiling left out of the walls' fits
        (e.g. the TSDF's truncation distance); 0 fits every vertex.

    Returns
    -------
    dict of name -> dict
        ``rms_m`` (all of the label's vertices to the plane), ``inlier_rms_m``,
        ``inlier_fraction``, ``normal`` and, for walls, ``tilt_from_vertical_deg``; for
        floor and ceiling ``tilt_from_horizontal_deg`` and ``height_m``.
    """
    p = np.asarray(points, np.float64)
    labels = np.asarray(labels)
    out: dict[str, dict[str, Any]] = {}
    # Horizontal surfaces first: the walls' fits leave out the band beside them.
    order = sorted(range(len(names)), key=lambda k: names[k].startswith("wall-"))
    for k in order:
        name = names[k]
        if not (name in ("floor", "ceiling") or name.startswith("wall-")):
            continue
        every = p[labels == k]
        sel = every
        if name.startswith("wall-") and junction_m > 0:
            top = out.get("ceiling", {}).get("height_m", np.inf)
            sel = every[(every[:, 2] >= junction_m) & (every[:, 2] <= top - junction_m)]
        if len(sel) < min_vertices:
            continue
        if len(sel) > 60_000:
            sel = sel[np.linspace(0, len(sel) - 1, 60_000).astype(np.int64)]
        plane, inliers, rms = fit_plane(sel, distance_threshold_m=inlier_m)
        n = plane[:3] / np.linalg.norm(plane[:3])
        dist = every @ n + plane[3] / np.linalg.norm(plane[:3])
        fit = {"vertices": len(every), "fit_vertices": len(sel),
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
