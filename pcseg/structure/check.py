"""The wall/floor check of a structure labeling.

:func:`wall_floor_check` fits a plane to the floor label and to each wall label and checks
that the floor is level, the walls upright, and that no label mixes floor and wall (its
thresholds are :data:`CHECK_THRESHOLDS`). ``pcseg label --labels structure`` writes the
result into summary.json.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.cloud.organized import cloud_arrays
from pcseg.cloud.planes import angle_deg, fit_plane
from pcseg.cloud.vectors import masked_rows
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.crf.features import Features

CHECK_THRESHOLDS = {"max_floor_tilt_deg": 5.0, "wall_floor_angle_deg": [80.0, 100.0],
                    "floor_distance_m": 0.03, "min_floor_within_fraction": 0.8,
                    "max_mixed_fraction": 0.1, "mixed_angle_deg": 30.0, "min_points": 50}
"""Default thresholds of :func:`wall_floor_check`."""


def _label_indices(names, kind):
    """Indices of the labels named ``floor`` (kind "floor") or ``wall`` / ``wall-N``."""
    names = [str(n) for n in names]
    if kind == "floor":
        return [k for k, n in enumerate(names) if n == "floor"]
    return [k for k, n in enumerate(names) if n == "wall" or n.startswith("wall-")]


def wall_floor_check(labels: np.ndarray, names: Sequence[str],
                     cloud: OrganizedCloud | Features, gravity: GravityEstimate | np.ndarray,
                     **thresholds: Any) -> dict[str, Any]:
    """Check that floor and walls are labeled as separate, level and upright planes.

    The floor label's points get a RANSAC plane (``floor_distance_m`` inlier distance):
    its normal must be within ``max_floor_tilt_deg`` of up and at least
    ``min_floor_within_fraction`` of the floor points within ``floor_distance_m`` of it.
    Each wall label's plane must be at ``wall_floor_angle_deg`` (an interval) to the floor
    plane. A label that mixes floor and wall fails: more than ``max_mixed_fraction`` of
    the floor points with normals within ``mixed_angle_deg`` of horizontal, or of a wall's
    points with normals within ``mixed_angle_deg`` of up. No floor label (or fewer than
    ``min_points`` floor points) fails.

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
        Label names by index; ``"floor"`` is the floor, ``"wall"`` or ``"wall-N"`` walls.
    cloud : pcseg.cloud.organized.OrganizedCloud or pcseg.crf.features.Features
    gravity : pcseg.cloud.gravity.GravityEstimate or (3,) float
        Up direction.
    **thresholds
        Override entries of :data:`CHECK_THRESHOLDS`.

    Returns
    -------
    dict
        ``pass`` (bool), ``failures`` (list of str), ``thresholds``, ``floor`` (plane
        normal, offset, tilt from up, fraction of floor points within the distance, mixed
        fraction; or None) and ``walls`` (per wall label: normal, angle to the floor,
        mixed fraction, pass).

    Raises
    ------
    InputError
        An unknown threshold, or labels not of the cloud's shape.
    """
    unknown = sorted(set(thresholds) - set(CHECK_THRESHOLDS))
    if unknown:
        raise InputError(f"unknown check thresholds {unknown}; valid choices: "
                         f"{', '.join(CHECK_THRESHOLDS)}")
    t = {**CHECK_THRESHOLDS, **thresholds}
    labels = np.asarray(labels)
    points, normals, valid = cloud_arrays(cloud)
    if labels.shape != valid.shape:
        raise InputError(f"labels have shape {labels.shape}; expected {valid.shape} like the cloud")
    up = np.asarray(gravity.up if isinstance(gravity, GravityEstimate) else gravity, np.float64)
    up = up / np.linalg.norm(up)
    sin_mixed = np.sin(np.radians(t["mixed_angle_deg"]))
    cos_mixed = np.cos(np.radians(t["mixed_angle_deg"]))
    failures = []
    out = {"pass": False, "failures": failures, "thresholds": t, "floor": None, "walls": []}
    floors = _label_indices(names, "floor")
    sel = valid & np.isin(labels, floors) if floors else np.zeros(valid.shape, bool)
    floor_normal = None
    if not floors:
        failures.append("no floor label")
    elif sel.sum() < t["min_points"]:
        failures.append(f"the floor label has {int(sel.sum())} points; expected at least "
                        f"{t['min_points']}")
    else:
        p = masked_rows(points, sel).astype(np.float64)
        n = masked_rows(normals, sel).astype(np.float64)
        plane, _, _ = fit_plane(p, t["floor_distance_m"], 300)
        if plane[:3] @ up < 0:
            plane = -plane
        floor_normal = plane[:3]
        within = float((np.abs(p @ plane[:3] + plane[3]) <= t["floor_distance_m"]).mean())
        tilt = angle_deg(plane[:3], up)
        mixed = float((np.abs(n @ up) < sin_mixed).mean())
        out["floor"] = {"label": int(floors[0]), "n_points": int(sel.sum()),
                        "normal": plane[:3].tolist(), "offset_m": float(plane[3]),
                        "tilt_from_up_deg": tilt, "within_distance_fraction": within,
                        "vertical_normal_fraction": mixed}
        if tilt > t["max_floor_tilt_deg"]:
            failures.append(f"floor plane is {tilt:.1f} deg from up; expected at most "
                            f"{t['max_floor_tilt_deg']}")
        if within < t["min_floor_within_fraction"]:
            failures.append(f"{100 * within:.0f}% of the floor points are within "
                            f"{100 * t['floor_distance_m']:.0f} cm of the floor plane; expected "
                            f"at least {100 * t['min_floor_within_fraction']:.0f}%")
        if mixed > t["max_mixed_fraction"]:
            failures.append(f"{100 * mixed:.0f}% of the floor points have vertical-surface "
                            "normals: floor and wall are merged into one label")
    lo, hi = t["wall_floor_angle_deg"]
    reference = floor_normal if floor_normal is not None else up
    for k in _label_indices(names, "wall"):
        sel = valid & (labels == k)
        if sel.sum() < t["min_points"]:
            continue
        p = masked_rows(points, sel).astype(np.float64)
        n = masked_rows(normals, sel).astype(np.float64)
        plane, _, _ = fit_plane(p, 0.03, 300)
        angle = angle_deg(plane[:3], reference)
        mixed = float((n @ up > cos_mixed).mean())
        ok = lo <= angle <= hi and mixed <= t["max_mixed_fraction"]
        out["walls"].append({"label": int(k), "name": str(names[k]), "n_points": int(sel.sum()),
                             "normal": plane[:3].tolist(), "angle_to_floor_deg": angle,
                             "upward_normal_fraction": mixed, "pass": bool(ok)})
        if not lo <= angle <= hi:
            failures.append(f"{names[k]} is at {angle:.1f} deg to the "
                            f"{'floor' if floor_normal is not None else 'horizontal'}; "
                            f"expected {lo:g}..{hi:g}")
        if mixed > t["max_mixed_fraction"]:
            failures.append(f"{100 * mixed:.0f}% of the points of {names[k]} face up: floor "
                            "and wall are merged into one label")
    out["pass"] = not failures
    return out
