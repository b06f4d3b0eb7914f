"""Plane fits of the connected structure regions, and planar patches for export.

Every connected region (4-connected pixels of one label) of a structure label (floor,
ceiling, walls) with enough points gets a RANSAC plane refined by least squares
(:func:`pcseg.gravity.fit_plane`). Its inliers are projected onto the plane and outlined
by their 2-D convex hull, which is triangulated as a fan: one flat convex polygon per
region. The patches are exported with trimesh:

``structure.ply``
    All patches as one mesh in the **camera frame** of the frame (like ``cloud.ply``:
    x right, y down, z forward, metres), with vertex colours of the label palette.
``structure.glb``
    One mesh per patch (named ``"<label name>#<region>"``) in a **gravity-aligned
    frame** (glTF's +Y up, floor at y = 0 below the camera, -Z the camera's levelled
    viewing direction, see :func:`gravity_frame`), with a double-sided material of the
    label colour, so that viewers show the room upright.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np

from pcseg.output.atomic import write_bytes
from pcseg.errors import InputError
from pcseg.cloud.gravity import angle_deg, fit_plane

log = logging.getLogger(__name__)

STRUCTURE_NAMES = ("floor", "ceiling")


def is_structure_name(name):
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
        Connected-component id (:func:`pcseg.export.label_components` numbering).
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

    def to_json(self, outline=False):
        """JSON-ready dict (the outline only if asked for)."""
        d = asdict(self)
        for key in ("normal", "centroid", "outline"):
            d[key] = np.asarray(d[key]).tolist()
        if not outline:
            d.pop("outline")
        return d


def plane_basis(normal):
    """Two unit vectors spanning the plane of ``normal``: (u, v) with u x v = normal."""
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    seed = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(seed, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def plane_patch(points, plane):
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


def region_planes(labels, names, cloud, gravity=None, min_fraction=0.005, min_points=50,
                  threshold_m=0.02, threshold_per_m2=0.003):
    """Plane fits of every connected floor / ceiling / wall region.

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
        Label names; the structure ones are selected by :func:`is_structure_name`.
    cloud : pcseg.geometry.OrganizedCloud
    gravity : pcseg.gravity.GravityEstimate, optional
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
    """
    from pcseg.output.export import label_components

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
        pts = cloud.points[sel].astype(np.float64)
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


def gravity_frame(gravity):
    """Camera-to-world transform of a gravity-aligned, glTF-style world frame.

    World +Y is up, -Z the camera's viewing direction levelled, +X to the camera's right;
    the origin is on the floor below the camera (or at the camera without a floor).

    Parameters
    ----------
    gravity : pcseg.gravity.GravityEstimate

    Returns
    -------
    (4, 4) float64
        ``p_world = T @ [p_camera, 1]``.
    """
    from pcseg.output.render import view_axes

    up = np.asarray(gravity.up, np.float64)
    _, forward = view_axes("top", up)  # the levelled viewing direction
    right = np.cross(forward, up)
    t = np.eye(4)
    t[:3, :3] = np.stack([right, up, -forward])
    height = gravity.camera_height_m
    t[1, 3] = height if height is not None else 0.0
    return t


def _meshes(fits, palette):
    import trimesh

    meshes = []
    for fit in fits:
        m = len(fit.outline)
        faces = np.stack([np.zeros(m - 2, np.int64), np.arange(1, m - 1), np.arange(2, m)], 1)
        rgba = np.concatenate([palette[fit.label], [255]]).astype(np.uint8)
        mesh = trimesh.Trimesh(fit.outline.copy(), faces, process=False,
                               vertex_colors=np.tile(rgba, (m, 1)))
        meshes.append((f"{fit.name}#{fit.region}", mesh, rgba))
    return meshes


def structure_meshes(fits, n_labels):
    """The patches as trimesh objects.

    Parameters
    ----------
    fits : list of PlaneFit
    n_labels : int
        For the label palette.

    Returns
    -------
    list of (name, trimesh.Trimesh, rgba (4,) uint8)
        Camera-frame vertices, vertex colours set.
    """
    from pcseg.output.export import label_palette

    if not fits:
        return []
    return _meshes(fits, label_palette(max(n_labels, max(f.label for f in fits) + 1)))


def write_structure_ply(path, fits, n_labels):
    """All patches as one camera-frame PLY mesh with vertex colours, atomically.

    Returns
    -------
    int
        Number of faces written.
    """
    import trimesh

    meshes = [m for _, m, _ in structure_meshes(fits, n_labels)]
    mesh = trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()
    write_bytes(path, mesh.export(file_type="ply"))
    log.info("wrote %s (%d patches)", path, len(meshes))
    return int(len(mesh.faces))


def write_structure_glb(path, fits, n_labels, gravity):
    """One mesh per patch in the gravity-aligned frame (:func:`gravity_frame`), atomically.

    Returns
    -------
    int
        Number of patches written (0: nothing to write, no file).
    """
    import trimesh
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    scene = trimesh.Scene()
    transform = gravity_frame(gravity)
    for name, mesh, rgba in structure_meshes(fits, n_labels):
        mesh = mesh.copy()
        mesh.apply_transform(transform)
        mesh.visual = TextureVisuals(material=PBRMaterial(
            name=name, baseColorFactor=rgba, doubleSided=True, metallicFactor=0.0,
            roughnessFactor=1.0))
        scene.add_geometry(mesh, node_name=name, geom_name=name)
    if not scene.geometry:
        log.warning("%s not written: no structure patch", path)
        return 0
    write_bytes(path, scene.export(file_type="glb"))
    log.info("wrote %s (%d patches)", path, len(scene.geometry))
    return len(scene.geometry)
