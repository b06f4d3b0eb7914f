"""Plane fits of the connected structure regions of a labeling.

Every connected region (4-connected pixels of one label) of a structure label (floor,
ceiling, walls; :func:`is_structure_name`) with enough points gets a RANSAC plane refined
by least squares (:func:`pcseg.cloud.planes.fit_plane`). Its inliers are projected onto
the plane and outlined by their 2-D convex hull (:func:`plane_patch`): one flat convex
polygon per region, a :class:`PlaneFit`. :mod:`pcseg.structure.meshes` turns the
outlines into meshes and writes structure.ply / structure.glb.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.cloud.planes import angle_deg, fit_plane
from pcseg.cloud.vectors import masked_rows
from pcseg.errors import InputError
from pcseg.output.components import label_components

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud

log = logging.getLogger(__name__)

STRUCTURE_NAMES = ("floor", "ceiling")
"""Structure label names other than the walls (``wall``, ``wall-N``)."""


def is_structure_name(name: str) -> bool:
    """True for ``floor``, ``ceiling``, ``wall`` and ``wall-N``."""
    name = str(name)
    return name in STRUCTURE_NAMES or name == "wall" or name.startswith("wall-")


@dataclass
class PlaneFit:
    """The plane of one connected structure region.

    Attributes
    ----------
    label : int
    name : str
    region : int
        Connected-component id (:func:`pcseg.output.components.label_components` numbering).
    normal : (3,) float64
        Unit normal, camera frame, towards the camera.
    offset_m : float
        ``d`` of ``n . p + d = 0`` (the camera's distance from the plane).
    rms_m : float
        RMS distance of the inliers from the plane.
    n_points : int
        Points of the region.
    n_inliers : int
        Points within ``threshold_m`` of the plane.
    threshold_m : float
        RANSAC inlier distance used.
    centroid : (3,) float64
        Mean inlier point.
    area_m2 : float
        Area of the outline polygon.
    angle_to_up_deg : float
        Angle between the normal and gravity up (0 floor, 180 ceiling, 90 walls), or NaN
        without gravity.
    outline : (M, 3) float64
        Polygon vertices on the plane (convex hull of the projected inliers), in order.
    """

    label: int
    name: str
    region: int
    normal: np.ndarray
    offset_m: float
    rms_m: float
    n_points: int
    n_inliers: int
    threshold_m: float
    centroid: np.ndarray
    area_m2: float
    angle_to_up_deg: float
    outline: np.ndarray

    def to_json(self, outline: bool = False) -> dict[str, Any]:
        """JSON-ready dict (the outline only if asked for)."""
        d = asdict(self)
        for key in ("normal", "centroid", "outline"):
            d[key] = np.asarray(d[key]).tolist()
        if not outline:
            d.pop("outline")
        return d


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of ``normal``: (u, v) with u x v = normal.

    Parameters
    ----------
    normal : (3,) float
        Need not be of unit length.

    Returns
    -------
    u, v : (3,) float64
    """
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    seed = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(seed, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def plane_patch(points: np.ndarray, plane: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """Convex outline of points projected onto a plane, and its fan triangulation.

    Parameters
    ----------
    points : (N, 3) float
        At least 3 points not on one line.
    plane : (4,) float
        ``(n, d)`` with unit ``n``.

    Returns
    -------
    vertices : (M, 3) float64
        Outline polygon in order (counter-clockwise seen from the side ``n`` points to).
    faces : (M - 2, 3) int64
        Triangles whose normals point along ``n``.
    area_m2 : float

    Raises
    ------
    InputError
        Fewer than 3 points, or all on one line.
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, np.float64)
    n, d = np.asarray(plane[:3], np.float64), float(plane[3])
    u, v = plane_basis(n)
    xy = np.stack([points @ u, points @ v], axis=1)
    try:
        hull = ConvexHull(xy)
    except (QhullError, ValueError) as exc:
        raise InputError(f"cannot outline {len(points)} points on a plane ({exc}); expected "
                         "at least 3 points not on one line") from None
    ring = xy[hull.vertices]  # counter-clockwise in (u, v), i.e. seen from +n
    vertices = ring[:, :1] * u + ring[:, 1:] * v - d * n
    m = len(vertices)
    faces = np.stack([np.zeros(m - 2, np.int64), np.arange(1, m - 1), np.arange(2, m)], axis=1)
    return vertices, faces, float(hull.volume)


def region_planes(labels: np.ndarray, names: Sequence[str], cloud: OrganizedCloud,
                  gravity: GravityEstimate | None = None, min_fraction: float = 0.005,
                  min_points: int = 50, threshold_m: float = 0.02,
                  threshold_per_m2: float = 0.003) -> list[PlaneFit]:
    """Plane fits of every connected floor / ceiling / wall region.

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
        Label names; the structure ones are selected by :func:`is_structure_name`.
    cloud : pcseg.cloud.organized.OrganizedCloud
    gravity : pcseg.cloud.gravity.GravityEstimate, optional
        For each plane's angle to up.
    min_fraction, min_points : float, int
        Regions smaller than ``max(min_points, min_fraction * valid pixels)`` are skipped.
    threshold_m, threshold_per_m2 : float
        RANSAC inlier distance ``threshold_m + threshold_per_m2 * z^2`` at the region's
        median depth z (Kinect noise grows with the square of depth).

    Returns
    -------
    list of PlaneFit
        By region id (largest region first).

    Raises
    ------
    InputError
        Labels not of the cloud's shape.
    """
    labels = np.asarray(labels)
    if labels.shape != cloud.valid.shape:
        raise InputError(f"labels have shape {labels.shape}; expected {cloud.valid.shape} "
                         "like the cloud")
    masked = np.where(cloud.valid, labels, -1).astype(np.int32)
    smallest = max(int(min_points), int(min_fraction * cloud.valid.sum()))
    components = label_components(masked, min_pixels=smallest)
    fits = []
    for region in range(int(components.max()) + 1 if components.size else 0):
        sel = components == region
        label = int(masked[sel][0])
        name = str(names[label]) if label < len(names) else f"label {label}"
        if not is_structure_name(name):
            continue
        pts = masked_rows(cloud.points, sel).astype(np.float64)
        z = float(np.median(pts[:, 2]))
        thr = threshold_m + threshold_per_m2 * z * z
        plane, inliers, rms = fit_plane(pts, thr, 300, seed=region)
        try:
            outline, _, area = plane_patch(pts[inliers], plane)
        except InputError:
            log.warning("%s region %d: points on a line, no patch", name, region)
            continue
        up_angle = float("nan") if gravity is None else angle_deg(plane[:3], gravity.up)
        fits.append(PlaneFit(label, name, region, plane[:3], float(plane[3]), rms,
                             int(sel.sum()), int(inliers.sum()), thr,
                             pts[inliers].mean(axis=0), area, up_angle, outline))
    return fits
