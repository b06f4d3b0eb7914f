"""Synthetic indoor RGB-D frames with exact ground truth, for testing and benchmarking.

A room (floor, ceiling, walls, furniture boxes and pictures on the walls) is built as a
triangle mesh whose triangles carry a class id and an instance id. Frames are ray-cast
with Open3D's :class:`open3d.t.geometry.RaycastingScene`, shaded (Lambertian point light
with shadows, procedural textures) and, optionally, corrupted with a Kinect-like depth
noise model.

Conventions
-----------
World frame
    Right-handed, **z up**, metres. The floor is the plane ``z = 0``, the ceiling is
    ``z = room.height_m``; the room's footprint is a convex polygon in the xy plane,
    roughly centred on the origin. :attr:`Room.up` is ``(0, 0, 1)``.
Camera frame
    OpenCV: x right, y down, z forward (optical axis), metres.
Pose
    ``pose`` is the (4, 4) camera-to-world transform: ``p_world = pose @ p_camera``.
Pixels
    Pixel ``(u, v)`` (column, row) has its centre at integer coordinates, so its ray is
    ``K^-1 (u, v, 1)``; this matches :meth:`pcseg.io.Intrinsics.scaled`.
Depth
    ``z`` along the optical axis in metres (not the ray length); 0 = no measurement.
Normals
    :attr:`SynthFrame.normals` are unit surface normals in **camera** coordinates,
    oriented towards the camera; :attr:`SynthFrame.normals_world` gives them in world
    coordinates. :attr:`SynthFrame.up_camera` is gravity-up in camera coordinates.
Planes
    :attr:`Room.planes` maps the instance id of each planar surface (floor, ceiling,
    every wall) to ``(nx, ny, nz, d)`` with ``n . p + d = 0``, ``n`` a unit normal
    pointing into the room.
Classes
    :data:`CLASS_NAMES`: 0 unlabeled (no surface), 1 floor, 2 ceiling, 3 wall,
    4 other (furniture and objects).
Instances
    0 none, 1 floor, 2 ceiling, then one id per wall (in footprint order), then one id
    per box (furniture, objects on furniture, pictures on walls).

Everything is deterministic from the seeds: every random draw goes through a
:class:`numpy.random.Generator` made from the seed given, never through global state.

Typical use::

    from pcseg import synth
    for sf in synth.make_sequence(seed=3, n_frames=30, width=320, height=240):
        sf.frame.depth_m, sf.classes, sf.instances, sf.normals, sf.up_camera
    synth.write_sequence("out/synth3", synth.make_sequence(3, 30))
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pcseg.output.atomic import atomic_path, write_text
from pcseg.errors import InputError
from pcseg.io.frames import Frame, Intrinsics

log = logging.getLogger(__name__)

UNLABELED, FLOOR, CEILING, WALL, OTHER = 0, 1, 2, 3, 4
CLASS_NAMES = ("unlabeled", "floor", "ceiling", "wall", "other")
"""Class names indexed by class id."""

FLOOR_INSTANCE, CEILING_INSTANCE = 1, 2
ROOM_SHAPES = ("random", "rect", "polygon")
FLOOR_PATTERNS = ("wood", "tiles", "carpet")


# --------------------------------------------------------------------------------------
# Random streams


def _rng(seed, *stream):
    """A Generator for ``seed`` (int, or a Generator used as is) and a sub-stream key."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed is {seed!r}; expected a non-negative integer or a "
                         "numpy.random.Generator")
    if seed < 0:
        raise InputError(f"seed is {seed}; expected a non-negative integer")
    return np.random.default_rng([int(seed), *stream])


def _hash01(*keys):
    """Deterministic pseudo-random numbers in [0, 1) from integer-valued arrays."""
    acc = np.zeros(np.broadcast(*keys).shape) if len(keys) > 1 else np.zeros(np.shape(keys[0]))
    for i, k in enumerate(keys):
        acc = acc + np.asarray(k, dtype=np.float64) * (12.9898 + 65.233 * i)
    x = np.sin(acc + 0.5) * 43758.5453
    return x - np.floor(x)


# --------------------------------------------------------------------------------------
# Room model


@dataclass(eq=False)
class Box:
    """An upright box (furniture, an object on furniture, a picture on a wall).

    Attributes
    ----------
    center_xy_m : (2,) float64
        Centre of the footprint in world xy.
    size_m : (3,) float64
        Extent along the box's local x, local y and world z.
    yaw_rad : float
        Rotation of the local x axis from world x about world z.
    base_z_m : float
        Height of the bottom face (0 for boxes standing on the floor).
    instance : int
        Instance id of its triangles.
    kind : str
        ``"furniture"``, ``"object"`` (standing on furniture) or ``"picture"``.
    """

    center_xy_m: np.ndarray
    size_m: np.ndarray
    yaw_rad: float
    base_z_m: float
    instance: int
    kind: str

    @property
    def top_z_m(self):
        return self.base_z_m + self.size_m[2]

    def corners_xy(self):
        """(4, 2) float64 footprint corners, counter-clockwise."""
        return _obb_corners(self.center_xy_m, self.size_m[:2], self.yaw_rad)

    def world_to_local(self, points_m):
        """(N, 3) world points to box coordinates (origin at the footprint centre, z from the base)."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        d = points_m[..., :2] - self.center_xy_m
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1],
                         points_m[..., 2] - self.base_z_m], axis=-1)


@dataclass(eq=False)
class Room:
    """A synthetic room as one triangle mesh with per-triangle labels.

    Attributes
    ----------
    vertices_m : (V, 3) float64
        World coordinates (z up).
    triangles : (T, 3) int32
        Vertex indices; the winding makes every face normal point to the side a camera
        inside the room sees (into the room for floor, ceiling and walls, outwards for
        boxes).
    triangle_classes : (T,) uint8
        Class id per triangle (see :data:`CLASS_NAMES`).
    triangle_instances : (T,) int32
        Instance id per triangle.
    instance_classes : (K,) uint8
        Class id of each instance id (index 0 is "no surface").
    instance_colors : (K, 3) float64
        Base colour (albedo, 0..1 RGB) of each instance.
    planes : dict of int to (4,) float64
        ``(nx, ny, nz, d)`` with ``n . p + d = 0`` for the floor, the ceiling and every
        wall, keyed by instance id; ``n`` points into the room.
    up : (3,) float64
        Gravity-up unit vector in world coordinates, ``(0, 0, 1)``.
    footprint_m : (N, 2) float64
        The convex floor polygon, counter-clockwise seen from above.
    height_m : float
        Floor-to-ceiling height.
    wall_instances : (N,) int32
        Instance id of the wall from footprint vertex ``i`` to ``i + 1``.
    boxes : list of Box
    light_m : (3,) float64
        Position of the point light.
    free_center_m : (2,) float64
        Centre of a disk of floor kept free of furniture, where cameras go.
    free_radius_m : float
    floor_pattern : str
        ``"wood"``, ``"tiles"`` or ``"carpet"``.
    texture : dict
        Parameters of the procedural textures.
    seed : int or None
    """

    vertices_m: np.ndarray
    triangles: np.ndarray
    triangle_classes: np.ndarray
    triangle_instances: np.ndarray
    instance_classes: np.ndarray
    instance_colors: np.ndarray
    planes: dict
    up: np.ndarray
    footprint_m: np.ndarray
    height_m: float
    wall_instances: np.ndarray
    boxes: list
    light_m: np.ndarray
    free_center_m: np.ndarray
    free_radius_m: float
    floor_pattern: str
    texture: dict
    seed: int | None = None
    _scene: object = field(default=None, init=False, repr=False)

    def __getstate__(self):
        # The ray-casting scene is a cache and cannot be pickled; rebuild it on demand.
        state = self.__dict__.copy()
        state["_scene"] = None
        return state

    @property
    def n_instances(self):
        """Number of instance ids, including 0."""
        return len(self.instance_classes)

    def scene(self):
        """The (cached) :class:`open3d.t.geometry.RaycastingScene` of the mesh."""
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(self.vertices_m, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(self.triangles, dtype=np.uint32)))
            self._scene = scene
        return self._scene

    def mesh(self, instance=None):
        """The room (or one instance) as a legacy Open3D triangle mesh, coloured by instance.

        Parameters
        ----------
        instance : int, optional
            Only the triangles of this instance id.

        Returns
        -------
        open3d.geometry.TriangleMesh
            Vertices are not shared between triangles, so each triangle has its
            instance's flat colour.
        """
        import open3d as o3d

        keep = np.ones(len(self.triangles), bool) if instance is None else (
            self.triangle_instances == instance)
        if not keep.any():
            raise InputError(f"instance {instance} has no triangles; valid ids are "
                             f"1..{self.n_instances - 1}")
        tris = self.triangles[keep]
        verts = self.vertices_m[tris.reshape(-1)]
        colors = np.repeat(self.instance_colors[self.triangle_instances[keep]], 3, axis=0)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts),
                                      o3d.utility.Vector3iVector(
                                          np.arange(len(verts), dtype=np.int32).reshape(-1, 3)))
        m.vertex_colors = o3d.utility.Vector3dVector(np.clip(colors, 0, 1))
        m.compute_triangle_normals()
        return m

    def contains_xy(self, xy_m, margin_m=0.0):
        """(N,) bool: which xy points lie inside the footprint by at least ``margin_m``."""
        return _inside_distance(self.footprint_m, np.atleast_2d(xy_m)) >= margin_m


def _obb_corners(center, size, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    ax, ay = np.array([c, s]) * size[0] / 2, np.array([-s, c]) * size[1] / 2
    return np.array([center - ax - ay, center + ax - ay, center + ax + ay, center - ax + ay])


def _obb_overlap(a, b, margin):
    """Whether two convex quads (4, 2), grown by ``margin``, overlap (separating axes)."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            n = np.array([-e[1], e[0]]) / np.linalg.norm(e)
            pa, pb = a @ n, b @ n
            if pa.max() + margin < pb.min() or pb.max() + margin < pa.min():
                return False
    return True


def _disk_obb_distance(center, radius, corners):
    """Distance from a disk's rim to a convex quad (negative when they overlap)."""
    e0, e1 = corners[1] - corners[0], corners[3] - corners[0]
    l0, l1 = np.linalg.norm(e0), np.linalg.norm(e1)
    d = center - corners[0]
    s = np.clip(d @ e0 / l0, 0, l0)
    t = np.clip(d @ e1 / l1, 0, l1)
    closest = corners[0] + e0 / l0 * s + e1 / l1 * t
    return float(np.linalg.norm(center - closest)) - radius


def _wall_lines(footprint):
    """Inward unit normals (N, 2) and offsets (N,) of the footprint edges: n.p + d >= 0 inside."""
    a, b = footprint, np.roll(footprint, -1, axis=0)
    e = b - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    return n, -(n * a).sum(1)


def _inside_distance(footprint, xy):
    n, d = _wall_lines(footprint)
    return (xy @ n.T + d).min(axis=1)


def _footprint(rng, shape, width_m, depth_m):
    hw, hd = width_m / 2, depth_m / 2
    rect = np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]])
    if shape == "rect":
        return rect
    # Cut one or two corners with walls at random (non-45-degree in general) angles.
    n_cut = int(rng.integers(1, 3))
    cut = set(rng.choice(4, size=n_cut, replace=False).tolist())
    pts = []
    for i in range(4):
        p = rect[i]
        if i not in cut:
            pts.append(p)
            continue
        prev, nxt = rect[i - 1], rect[(i + 1) % 4]
        la = rng.uniform(0.5, 0.35 * min(width_m, depth_m))
        lb = rng.uniform(0.5, 0.35 * min(width_m, depth_m))
        pts.append(p + (prev - p) / np.linalg.norm(prev - p) * la)
        pts.append(p + (nxt - p) / np.linalg.norm(nxt - p) * lb)
    return np.array(pts)


_WALL_PAINTS = np.array([[0.90, 0.88, 0.83], [0.86, 0.84, 0.78], [0.80, 0.83, 0.85],
                         [0.87, 0.80, 0.70], [0.78, 0.82, 0.74], [0.93, 0.92, 0.90],
                         [0.72, 0.74, 0.78]])
_FURNITURE = np.array([[0.45, 0.30, 0.18], [0.62, 0.46, 0.30], [0.85, 0.84, 0.80],
                       [0.15, 0.15, 0.16], [0.40, 0.42, 0.45], [0.20, 0.30, 0.55],
                       [0.60, 0.20, 0.18], [0.30, 0.45, 0.30], [0.75, 0.62, 0.40]])
_OBJECTS = np.array([[0.85, 0.20, 0.15], [0.15, 0.45, 0.80], [0.95, 0.80, 0.20],
                     [0.20, 0.65, 0.35], [0.90, 0.90, 0.92], [0.10, 0.10, 0.10],
                     [0.70, 0.35, 0.70]])


def make_room(seed, shape="random", size_m=None, height_m=None, n_furniture=None,
              n_objects=None, n_pictures=None, floor_pattern=None):
    """Build a random furnished room.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Everything about the room follows from it.
    shape : {"random", "rect", "polygon"}
        ``"rect"``: four walls at right angles; ``"polygon"``: a convex rectangle with one
        or two corners cut off by walls at other angles (5 or 6 walls); ``"random"``:
        either, with equal chance.
    size_m : (2,) float, optional
        Width (x) and depth (y) of the bounding rectangle; default uniform in
        [3.5, 6.5] x [3.0, 5.5].
    height_m : float, optional
        Floor-to-ceiling height; default uniform in [2.4, 3.0].
    n_furniture : int, optional
        Furniture boxes on the floor (cabinets against walls, tables, chairs, boxes),
        some rotated about the vertical; default 4..8. Fewer may fit.
    n_objects : int, optional
        Small objects standing on furniture; default 1..4.
    n_pictures : int, optional
        Thin boxes hung on the walls; default 0..2.
    floor_pattern : {"wood", "tiles", "carpet"}, optional
        Default random.

    Returns
    -------
    Room
    """
    rng = _rng(seed, 0)
    if shape not in ROOM_SHAPES:
        raise InputError(f"unknown room shape {shape!r}; valid choices: {', '.join(ROOM_SHAPES)}")
    if floor_pattern is not None and floor_pattern not in FLOOR_PATTERNS:
        raise InputError(f"unknown floor_pattern {floor_pattern!r}; valid choices: "
                         f"{', '.join(FLOOR_PATTERNS)}")
    if size_m is None:
        size_m = (rng.uniform(3.5, 6.5), rng.uniform(3.0, 5.5))
    size_m = np.asarray(size_m, dtype=np.float64)
    if (size_m.shape != (2,) or not np.all(np.isfinite(size_m)) or size_m.min() < 2.5
            or size_m.max() > 30):
        raise InputError(f"room size_m is {size_m.tolist()}; expected (width, depth) in metres, "
                         "each between 2.5 and 30")
    if height_m is None:
        height_m = rng.uniform(2.4, 3.0)
    height_m = float(height_m)
    if not 2.0 <= height_m <= 10.0:
        raise InputError(f"room height_m is {height_m}; expected 2.0 to 10.0 metres")
    for name, v in (("n_furniture", n_furniture), ("n_objects", n_objects),
                    ("n_pictures", n_pictures)):
        if v is not None and (not isinstance(v, (int, np.integer)) or v < 0):
            raise InputError(f"{name} is {v!r}; expected a non-negative integer")
    if shape == "random":
        shape = "rect" if rng.random() < 0.5 else "polygon"
    footprint = _footprint(rng, shape, *size_m)
    n_walls = len(footprint)
    wall_n, wall_d = _wall_lines(footprint)

    # Free disk for the camera, away from the walls.
    inradius = float(_inside_distance(footprint, footprint.mean(0, keepdims=True))[0])
    free_radius = float(min(1.0, max(0.5, inradius - 0.6)))
    for _ in range(100):
        c = footprint.mean(0) + rng.uniform(-0.6, 0.6, 2)
        if _inside_distance(footprint, c[None])[0] >= free_radius + 0.35:
            break
    else:
        c = footprint.mean(0)
    free_center = c

    n_furniture = int(rng.integers(4, 9)) if n_furniture is None else int(n_furniture)
    n_objects = int(rng.integers(1, 5)) if n_objects is None else int(n_objects)
    n_pictures = int(rng.integers(0, 3)) if n_pictures is None else int(n_pictures)

    boxes = []
    next_id = 3 + n_walls

    def free_of(corners, base, top, margin=0.06, objects=False):
        for b in boxes:
            if b.kind == "object" and not objects:
                continue
            if top <= b.base_z_m or base >= b.top_z_m:
                continue
            if _obb_overlap(corners, b.corners_xy(), margin):
                return False
        return True

    wall_len = np.linalg.norm(np.roll(footprint, -1, axis=0) - footprint, axis=1)
    for _ in range(n_furniture):
        for _attempt in range(60):
            kind = rng.choice(["cabinet", "table", "chair", "crate"], p=[0.35, 0.25, 0.2, 0.2])
            if kind == "cabinet":
                size = np.array([rng.uniform(0.5, 1.6), rng.uniform(0.3, 0.6), rng.uniform(0.7, 2.1)])
                w = int(rng.integers(n_walls))
                if wall_len[w] < size[0] + 0.2:
                    continue
                e = (footprint[(w + 1) % n_walls] - footprint[w]) / wall_len[w]
                s = rng.uniform(size[0] / 2 + 0.05, wall_len[w] - size[0] / 2 - 0.05)
                center = footprint[w] + e * s + wall_n[w] * (size[1] / 2 + rng.uniform(0.02, 0.06))
                yaw = math.atan2(e[1], e[0])
            else:
                lo_size, hi_size = {"table": ([0.7, 0.5, 0.68], [1.6, 0.9, 0.78]),
                                    "chair": ([0.4, 0.4, 0.42], [0.55, 0.55, 0.95]),
                                    "crate": ([0.3, 0.3, 0.25], [0.8, 0.8, 0.7])}[kind]
                size = rng.uniform(lo_size, hi_size)
                lo, hi = footprint.min(0), footprint.max(0)
                center = rng.uniform(lo, hi)
                yaw = rng.uniform(-math.pi, math.pi) if rng.random() < 0.6 else (
                    math.atan2(*(wall_n[0][::-1])) + rng.uniform(-0.05, 0.05))
            corners = _obb_corners(center, size[:2], yaw)
            if _inside_distance(footprint, corners).min() < 0.015:
                continue
            if _disk_obb_distance(free_center, free_radius, corners) < 0.05:
                continue
            if not free_of(corners, 0.0, size[2]):
                continue
            boxes.append(Box(center, size, float(yaw), 0.0, next_id, "furniture"))
            next_id += 1
            break

    supports = [b for b in boxes if b.kind == "furniture" and b.size_m[2] < 1.3
                and min(b.size_m[:2]) > 0.3]
    for _ in range(n_objects if supports else 0):
        for _attempt in range(30):
            sup = supports[int(rng.integers(len(supports)))]
            size = np.array([rng.uniform(0.08, 0.35), rng.uniform(0.08, 0.35), rng.uniform(0.05, 0.4)])
            yaw_local = rng.uniform(-math.pi, math.pi)
            half = sup.size_m[:2] / 2 - 0.03
            local = rng.uniform(-half, half)
            corners_local = _obb_corners(local, size[:2], yaw_local)
            if np.any(np.abs(corners_local) > sup.size_m[:2] / 2 - 0.01):
                continue
            cy, sy = math.cos(sup.yaw_rad), math.sin(sup.yaw_rad)
            center = sup.center_xy_m + np.array([cy * local[0] - sy * local[1],
                                                 sy * local[0] + cy * local[1]])
            yaw = sup.yaw_rad + yaw_local
            corners = _obb_corners(center, size[:2], yaw)
            clash = any(_obb_overlap(corners, b.corners_xy(), 0.02) for b in boxes
                        if b.kind == "object" and abs(b.base_z_m - sup.top_z_m) < 1e-9)
            if clash or _blocking_other_than(boxes, sup, corners, sup.top_z_m,
                                             sup.top_z_m + size[2]):
                continue
            boxes.append(Box(center, size, float(yaw), float(sup.top_z_m), next_id, "object"))
            next_id += 1
            break

    for _ in range(n_pictures):
        for _attempt in range(30):
            w = int(rng.integers(n_walls))
            size = np.array([rng.uniform(0.3, 1.0), rng.uniform(0.015, 0.04), rng.uniform(0.25, 0.8)])
            if wall_len[w] < size[0] + 0.4:
                continue
            e = (footprint[(w + 1) % n_walls] - footprint[w]) / wall_len[w]
            s = rng.uniform(size[0] / 2 + 0.2, wall_len[w] - size[0] / 2 - 0.2)
            center = footprint[w] + e * s + wall_n[w] * (size[1] / 2 + 0.004)
            base = rng.uniform(1.1, min(1.9, height_m - 0.2 - size[2]))
            corners = _obb_corners(center, size[:2], math.atan2(e[1], e[0]))
            if not free_of(corners, base, base + size[2], 0.02, objects=True):
                continue
            boxes.append(Box(center, size, math.atan2(e[1], e[0]), float(base), next_id, "picture"))
            next_id += 1
            break

    # Colours.
    n_inst = next_id
    colors = np.zeros((n_inst, 3))
    classes = np.zeros(n_inst, np.uint8)
    pattern = floor_pattern or str(rng.choice(FLOOR_PATTERNS))
    floor_base = {"wood": [0.58, 0.40, 0.24], "tiles": [0.78, 0.77, 0.73],
                  "carpet": [0.42, 0.44, 0.50]}[pattern]
    colors[FLOOR_INSTANCE] = np.clip(floor_base + rng.normal(0, 0.04, 3), 0.05, 0.95)
    colors[CEILING_INSTANCE] = np.clip(0.93 + rng.normal(0, 0.01, 3), 0, 1)
    classes[FLOOR_INSTANCE], classes[CEILING_INSTANCE] = FLOOR, CEILING
    paint = _WALL_PAINTS[int(rng.integers(len(_WALL_PAINTS)))]
    accent = int(rng.integers(n_walls)) if rng.random() < 0.3 else -1
    wall_instances = np.arange(3, 3 + n_walls, dtype=np.int32)
    for i, inst in enumerate(wall_instances):
        base = _WALL_PAINTS[int(rng.integers(len(_WALL_PAINTS)))] if i == accent else paint
        colors[inst] = np.clip(base + rng.normal(0, 0.012, 3), 0, 1)
        classes[inst] = WALL
    box_patterns = {}
    for b in boxes:
        palette = _OBJECTS if b.kind in ("object", "picture") else _FURNITURE
        colors[b.instance] = np.clip(palette[int(rng.integers(len(palette)))]
                                     + rng.normal(0, 0.03, 3), 0.03, 0.97)
        classes[b.instance] = OTHER
        box_patterns[b.instance] = str(rng.choice(["plain", "grain", "drawers"])) \
            if b.kind == "furniture" else ("picture" if b.kind == "picture" else "plain")

    texture = {
        "floor_axis_rad": float(math.atan2(*(np.roll(footprint, -1, 0)[0] - footprint[0])[::-1])
                                + (math.pi / 2 if rng.random() < 0.5 else 0.0)),
        "plank_width_m": float(rng.uniform(0.12, 0.22)),
        "plank_length_m": float(rng.uniform(0.9, 1.8)),
        "tile_m": float(rng.uniform(0.3, 0.6)),
        "skirting_m": float(rng.uniform(0.06, 0.12)) if rng.random() < 0.6 else 0.0,
        "skirting_color": (np.array([0.92, 0.92, 0.9]) if rng.random() < 0.6
                           else np.array([0.35, 0.25, 0.16])),
        "wave_freq": rng.normal(0, 2.0, (4, 3)),
        "wave_phase": rng.uniform(0, 2 * math.pi, 4),
        "hash_offset": float(rng.uniform(0, 1000)),
        "box_patterns": box_patterns,
        "picture_freq": rng.uniform(4, 14, (n_inst, 2)),
    }

    verts, tris, tri_cls, tri_inst = [], [], [], []

    def add(poly_verts, faces, normal, inst):
        base = sum(len(v) for v in verts)
        pv = np.asarray(poly_verts, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
        nrm = np.cross(pv[f[:, 1]] - pv[f[:, 0]], pv[f[:, 2]] - pv[f[:, 0]])
        flip = nrm @ np.asarray(normal, dtype=np.float64) < 0
        f[flip] = f[flip][:, ::-1]
        verts.append(pv)
        tris.append(f + base)
        tri_cls.append(np.full(len(f), classes[inst], np.uint8))
        tri_inst.append(np.full(len(f), inst, np.int32))

    n_fp = len(footprint)
    fan = [(0, i, i + 1) for i in range(1, n_fp - 1)]
    add(np.c_[footprint, np.zeros(n_fp)], fan, (0, 0, 1), FLOOR_INSTANCE)
    add(np.c_[footprint, np.full(n_fp, height_m)], fan, (0, 0, -1), CEILING_INSTANCE)
    planes = {FLOOR_INSTANCE: np.array([0.0, 0.0, 1.0, 0.0]),
              CEILING_INSTANCE: np.array([0.0, 0.0, -1.0, height_m])}
    for i, inst in enumerate(wall_instances):
        a, b = footprint[i], footprint[(i + 1) % n_fp]
        quad = [[*a, 0], [*b, 0], [*b, height_m], [*a, height_m]]
        n3 = np.array([wall_n[i][0], wall_n[i][1], 0.0])
        add(quad, [(0, 1, 2), (0, 2, 3)], n3, int(inst))
        planes[int(inst)] = np.array([*n3, wall_d[i]])
    for b in boxes:
        cxy = b.corners_xy()
        lo = np.c_[cxy, np.full(4, b.base_z_m)]
        hi = np.c_[cxy, np.full(4, b.top_z_m)]
        pv = np.vstack([lo, hi])
        centre = pv.mean(0)
        faces = [(4, 5, 6), (4, 6, 7)]  # top
        if b.kind == "picture":  # hung above the floor: its underside can be seen
            faces += [(0, 1, 2), (0, 2, 3)]
        # Boxes standing on the floor or on other boxes have no bottom face: it would
        # be hidden and coplanar with the surface below.
        for k in range(4):
            faces += [(k, (k + 1) % 4, 4 + (k + 1) % 4), (k, 4 + (k + 1) % 4, 4 + k)]
        faces = np.array(faces)
        # Orient each face outwards: per-face normals differ, so add them one by one.
        for f in faces:
            fc = pv[f].mean(0)
            add(pv[f], [(0, 1, 2)], fc - centre, b.instance)

    vertices = np.vstack(verts)
    room = Room(
        vertices_m=vertices, triangles=np.vstack(tris).astype(np.int32),
        triangle_classes=np.concatenate(tri_cls), triangle_instances=np.concatenate(tri_inst),
        instance_classes=classes, instance_colors=colors, planes=planes,
        up=np.array([0.0, 0.0, 1.0]), footprint_m=footprint, height_m=height_m,
        wall_instances=wall_instances, boxes=boxes,
        light_m=np.array([*footprint.mean(0), height_m - 0.12]),
        free_center_m=free_center, free_radius_m=free_radius, floor_pattern=pattern,
        texture=texture, seed=None if isinstance(seed, np.random.Generator) else int(seed))
    log.debug("room: %s, %d walls, %d boxes, %d triangles, %.2f x %.2f x %.2f m", shape,
              n_walls, len(boxes), len(room.triangles), *size_m, height_m)
    return room


def _blocking_other_than(boxes, support, corners, base, top):
    """Whether a box other than ``support`` occupies the given footprint and heights."""
    for b in boxes:
        if b is support or b.kind == "object":
            continue
        if top <= b.base_z_m + 1e-9 or base >= b.top_z_m - 1e-9:
            continue
        if _obb_overlap(corners, b.corners_xy(), 0.0):
            return True
    return False


# --------------------------------------------------------------------------------------
# Cameras and trajectories


def kinect_intrinsics(width=640, height=480):
    """Kinect v1 / PrimeSense default intrinsics (fx = fy = 525 at 640x480), scaled.

    Returns
    -------
    Intrinsics
    """
    base = Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    if (width, height) == (640, 480):
        return base
    if int(width) <= 0 or int(height) <= 0:
        raise InputError(f"image size is {width}x{height}; expected positive")
    return base.scaled(int(width), int(height))


def camera_pose(position_m, yaw_rad, pitch_down_rad=0.0, roll_rad=0.0):
    """Camera-to-world pose of a camera at ``position_m`` (world, z up).

    Parameters
    ----------
    position_m : (3,) float
        Optical centre in world coordinates.
    yaw_rad : float
        Heading of the optical axis about world z, from world x towards world y.
    pitch_down_rad : float
        Tilt of the optical axis below the horizontal (positive looks down).
    roll_rad : float
        Rotation about the optical axis (positive turns the image clockwise as seen).

    Returns
    -------
    pose : (4, 4) float64
        Camera (x right, y down, z forward) to world.
    """
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    level = np.array([[sy, 0.0, cy], [-cy, 0.0, sy], [0.0, -1.0, 0.0]])  # columns r, d, f
    cp, sp = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    roll = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3] = level @ pitch @ roll
    pose[:3, 3] = np.asarray(position_m, dtype=np.float64)
    return pose


def look_at(eye_m, target_m, up=(0.0, 0.0, 1.0)):
    """Camera-to-world pose of a camera at ``eye_m`` looking at ``target_m``.

    Parameters
    ----------
    eye_m, target_m : (3,) float
        World coordinates.
    up : (3,) float
        World up; the image's y axis points away from it.

    Returns
    -------
    pose : (4, 4) float64
    """
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye_m, target_m, up))
    f = target - eye
    if np.linalg.norm(f) < 1e-9:
        raise InputError("look_at: eye and target coincide; expected distinct points")
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:
        raise InputError("look_at: viewing direction is parallel to up; expected a tilt "
                         "of less than 90 degrees")
    r /= np.linalg.norm(r)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([r, np.cross(f, r), f], axis=1)
    pose[:3, 3] = eye
    return pose


def make_trajectory(room, n_frames, seed, fps=30.0, speed_m_s=None, yaw_rate_rad_s=None,
                    pitch_down_deg=(8.0, 30.0)):
    """Smooth handheld-like camera poses inside the room's free disk.

    The camera wanders on a Lissajous curve at 1.2..1.6 m height, pitched 8..30 degrees
    down (+-5), panning steadily about the vertical, with a little band-limited hand shake
    (1-3 Hz) in position and angles. It starts looking towards a far corner of the room.

    Parameters
    ----------
    room : Room
    n_frames : int
    seed : int or numpy.random.Generator
    fps : float
        Frame rate the motion is sampled at.
    speed_m_s : float, optional
        Typical translation speed; default uniform in [0.1, 0.3].
    yaw_rate_rad_s : float, optional
        Panning rate (sign = direction); default 0.15..0.4 rad/s either way.
    pitch_down_deg : float or (2,) float
        Mean downward tilt, or the range it is drawn from (negative looks up, which
        brings the ceiling into view).

    Returns
    -------
    poses : (n_frames, 4, 4) float64
        Camera-to-world.
    """
    _check_room(room)
    n_frames = _check_count(n_frames, "n_frames")
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise InputError(f"fps is {fps!r}; expected a positive number of frames per second")
    rng = _rng(seed, 1)
    r_max = max(room.free_radius_m - 0.25, 0.05)
    amp = r_max / math.sqrt(2)
    speed = rng.uniform(0.1, 0.3) if speed_m_s is None else float(speed_m_s)
    w1 = speed / amp
    w2 = w1 * rng.uniform(0.6, 1.4)
    ph = rng.uniform(0, 2 * math.pi, 2)
    h0 = rng.uniform(1.25, 1.55)
    lo_hi = np.broadcast_to(np.asarray(pitch_down_deg, dtype=np.float64), (2,))
    if not np.all(np.isfinite(lo_hi)) or lo_hi[0] > lo_hi[1] or np.abs(lo_hi).max() > 80:
        raise InputError(f"pitch_down_deg is {pitch_down_deg!r}; expected a tilt or a "
                         "(low, high) range within -80..80 degrees")
    pitch0 = math.radians(rng.uniform(lo_hi[0], lo_hi[1]))
    if yaw_rate_rad_s is None:
        yaw_rate_rad_s = rng.uniform(0.15, 0.4) * rng.choice([-1.0, 1.0])
    # Start looking towards one of the two farthest room corners: a long view across the
    # room with floor, two walls and furniture in it.
    far = np.argsort(-np.linalg.norm(room.footprint_m - room.free_center_m, axis=1))[:2]
    d = room.footprint_m[far[int(rng.integers(2))]] - room.free_center_m
    yaw0 = math.atan2(d[1], d[0]) + rng.uniform(-0.3, 0.3)
    # Hand shake: three sinusoids per channel, 1-3 Hz.
    shake_f = rng.uniform(1.0, 3.0, (6, 3))
    shake_p = rng.uniform(0, 2 * math.pi, (6, 3))
    shake_a = np.array([0.002, 0.002, 0.002, math.radians(0.15), math.radians(0.15),
                        math.radians(0.1)])
    slow_p = rng.uniform(0, 2 * math.pi, 4)

    t = np.arange(n_frames) / float(fps)
    shake = (shake_a[:, None] / 3 * np.sin(2 * math.pi * shake_f[:, :, None] * t
                                            + shake_p[:, :, None]).sum(1))
    x = room.free_center_m[0] + amp * np.sin(w1 * t + ph[0]) + shake[0]
    y = room.free_center_m[1] + amp * np.sin(w2 * t + ph[1]) + shake[1]
    z = h0 + 0.04 * np.sin(0.7 * t + slow_p[0]) + shake[2]
    yaw = yaw0 + yaw_rate_rad_s * t + 0.15 * np.sin(0.4 * t + slow_p[1]) + shake[3]
    pitch = pitch0 + math.radians(5) * np.sin(0.5 * t + slow_p[2]) + shake[4]
    roll = math.radians(2) * np.sin(0.3 * t + slow_p[3]) + shake[5]
    return np.stack([camera_pose((x[i], y[i], z[i]), yaw[i], pitch[i], roll[i])
                     for i in range(n_frames)])


# --------------------------------------------------------------------------------------
# Rendering


@dataclass(frozen=True)
class NoiseModel:
    """Kinect-v1-like depth and colour corruption.

    Axial depth noise follows Nguyen, Izadi & Lovell (2012),
    ``sigma(z, theta) = a + b (z - z0)^2 + c / sqrt(z) * theta^2 / (pi/2 - theta)^2``
    (theta the incidence angle, clipped to 70 degrees in the last term).

    Attributes
    ----------
    sigma_a_m, sigma_b_per_m, sigma_z0_m, sigma_angle_m : float
        The coefficients a, b, z0, c above.
    max_incidence_deg : float
        Holes where the ray meets the surface more obliquely than this.
    projector_baseline_m : float
        Projector offset along camera +x; surface points the projector cannot see
        (its shadow, beside depth discontinuities) become holes. 0 disables.
    edge_jump : float
        A pixel whose 8-neighbour is closer by more than ``edge_jump * z`` (the far
        side of a depth discontinuity) becomes a hole.
    dropout_fraction : float
        Fraction of pixels dropped at random.
    dropout_blobs : float
        Mean number of small elliptic holes per frame.
    min_depth_m, max_depth_m : float
        Measurement range; outside it depth is 0.
    quantize_mm : bool
        Round depth to whole millimetres.
    color_sigma : float
        Standard deviation of the colour noise, in 8-bit levels.
    color_blur_px : float
        Standard deviation of a Gaussian blur of the colour image (lens softness, and
        anti-aliasing of the one-ray-per-pixel edges); 0 disables.
    """

    sigma_a_m: float = 0.0012
    sigma_b_per_m: float = 0.0019
    sigma_z0_m: float = 0.4
    sigma_angle_m: float = 0.0001
    max_incidence_deg: float = 78.0
    projector_baseline_m: float = 0.075
    edge_jump: float = 0.05
    dropout_fraction: float = 0.002
    dropout_blobs: float = 3.0
    min_depth_m: float = 0.4
    max_depth_m: float = 8.0
    quantize_mm: bool = True
    color_sigma: float = 2.0
    color_blur_px: float = 0.6

    def sigma_m(self, z_m, incidence_rad=None):
        """Axial standard deviation in metres for depths ``z_m`` (and incidence angles)."""
        z = np.asarray(z_m, dtype=np.float64)
        s = self.sigma_a_m + self.sigma_b_per_m * (z - self.sigma_z0_m) ** 2
        if incidence_rad is not None:
            th = np.minimum(np.asarray(incidence_rad, dtype=np.float64), math.radians(70))
            s = s + self.sigma_angle_m / np.sqrt(np.maximum(z, 1e-3)) * th ** 2 / (math.pi / 2 - th) ** 2
        return s


@dataclass(eq=False)
class SynthFrame:
    """One rendered frame and its ground truth.

    Attributes
    ----------
    frame : pcseg.io.Frame
        ``color`` (H, W, 3) uint8 RGB, ``depth_m`` (H, W) float32 (noisy unless rendered
        with ``noise=False``; 0 = hole), ``intrinsics``, ``pose`` (4, 4) camera-to-world,
        ``timestamp`` in seconds, ``name``.
    classes : (H, W) uint8
        Class id per pixel of the surface actually hit (see :data:`CLASS_NAMES`);
        defined also where the noisy depth has a hole.
    instances : (H, W) int32
        Instance id per pixel (0 = no surface).
    normals : (H, W, 3) float32
        Unit surface normals in camera coordinates, facing the camera; 0 where no surface.
    up_camera : (3,) float64
        Gravity-up unit vector in camera coordinates.
    depth_true_m : (H, W) float32
        Exact z depth of the surface hit; 0 where no surface.
    index : int
        Position in the sequence.
    """

    frame: Frame
    classes: np.ndarray
    instances: np.ndarray
    normals: np.ndarray
    up_camera: np.ndarray
    depth_true_m: np.ndarray
    index: int = 0

    @property
    def normals_world(self):
        """(H, W, 3) float32 normals in world coordinates."""
        return (self.normals @ self.frame.pose[:3, :3].T.astype(np.float32)).astype(np.float32)


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


def _check_room(room):
    if not isinstance(room, Room):
        raise InputError(f"room is a {type(room).__name__}; expected a pcseg.synth.Room "
                         "(see make_room)")


def _check_count(n, name):
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"{name} is {n!r}; expected a positive integer")
    return int(n)


def _check_pose(pose):
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InputError(f"pose has shape {pose.shape}; expected (4, 4) camera-to-world")
    if not np.all(np.isfinite(pose)):
        raise InputError("pose contains non-finite values; expected a finite rigid transform")
    if not np.allclose(pose[3], [0, 0, 0, 1], atol=1e-9):
        raise InputError(f"pose last row is {pose[3].tolist()}; expected [0, 0, 0, 1]")
    r = pose[:3, :3]
    err = np.abs(r.T @ r - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(r) < 0:
        raise InputError(f"pose rotation is not a proper rotation (|R^T R - I| = {err:.2g}, "
                         f"det = {np.linalg.det(r):.3g}); expected a rigid transform")
    return pose


def _albedo(room, points, classes, instances, hit):
    """Per-pixel base colour (H, W, 3) float64 in 0..1 with the procedural textures."""
    tex = room.texture
    f32 = np.float32
    alb = room.instance_colors.astype(f32)[instances]
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    off = tex["hash_offset"]

    # Smooth low-frequency variation, shared by all surfaces.
    wave = np.zeros(x.shape, f32)
    for f, p in zip(tex["wave_freq"], tex["wave_phase"]):
        wave += np.sin(points @ f.astype(f32) + f32(p))
    wave /= f32(len(tex["wave_phase"]))

    m = classes == FLOOR
    if m.any():
        a = tex["floor_axis_rad"]
        u = math.cos(a) * x[m] + math.sin(a) * y[m]
        v = -math.sin(a) * x[m] + math.cos(a) * y[m]
        if room.floor_pattern == "wood":
            w, length = tex["plank_width_m"], tex["plank_length_m"]
            k = np.floor(v / w)
            shift = _hash01(k, off) * length
            j = np.floor((u + shift) / length)
            tone = 0.82 + 0.36 * _hash01(k, j + off)
            grain = 1 + 0.06 * np.sin(2 * math.pi * (v * 45 + 1.5 * np.sin(u * 3 + k)))
            fv, fu = v / w - k, (u + shift) / length - j
            seam = (np.minimum(fv, 1 - fv) * w < 0.002) | (np.minimum(fu, 1 - fu) * length < 0.002)
            shade = tone * grain * np.where(seam, 0.55, 1.0)
        elif room.floor_pattern == "tiles":
            s = tex["tile_m"]
            i, j = np.floor(u / s), np.floor(v / s)
            fu, fv = u / s - i, v / s - j
            grout = (np.minimum(fu, 1 - fu) * s < 0.004) | (np.minimum(fv, 1 - fv) * s < 0.004)
            shade = (1 + 0.06 * ((i + j) % 2 - 0.5) + 0.05 * (_hash01(i, j + off) - 0.5))
            shade = np.where(grout, 0.6, shade)
        else:
            i, j = np.floor(u / 0.015), np.floor(v / 0.015)
            shade = 1 + 0.16 * (_hash01(i, j + off) - 0.5) + 0.05 * wave[m]
        alb[m] *= shade[:, None]

    m = classes == WALL
    if m.any():
        alb[m] *= (1 + 0.035 * wave[m])[:, None]
        if tex["skirting_m"] > 0:
            sk = m & (z < tex["skirting_m"])
            alb[sk] = tex["skirting_color"]

    m = classes == CEILING
    if m.any():
        alb[m] *= (1 + 0.01 * wave[m])[:, None]

    for b in room.boxes:
        m = instances == b.instance
        if not m.any():
            continue
        pat = tex["box_patterns"][b.instance]
        loc = b.world_to_local(points[m])
        if pat == "grain":
            shade = 1 + 0.07 * np.sin(2 * math.pi * (loc[:, 1] * 30 + 2 * np.sin(loc[:, 0] * 4)))
        elif pat == "drawers":
            pitch_m = 0.28
            fz = loc[:, 2] / pitch_m
            line = np.abs(fz - np.round(fz)) * pitch_m < 0.006
            shade = np.where(line & (loc[:, 2] < b.size_m[2] - 0.01), 0.5, 1.0)
        elif pat == "picture":
            f = tex["picture_freq"][b.instance]
            shade = 0.75 + 0.25 * np.sin(loc[:, 0] * f[0]) * np.cos(loc[:, 2] * f[1])
            frame_m = 0.03
            border = (np.abs(loc[:, 0]) > b.size_m[0] / 2 - frame_m) | \
                (loc[:, 2] < frame_m) | (loc[:, 2] > b.size_m[2] - frame_m)
            shade = np.where(border, 0.3, shade)
        else:
            shade = 1 + 0.02 * wave[m]
        alb[m] *= shade[:, None]
    alb[~hit] = 0.0
    return np.clip(alb, f32(0.0), f32(1.0))


def render_frame(room, pose, intrinsics, seed=0, noise=True, index=0, fps=30.0):
    """Ray-cast one RGB-D frame of ``room`` with exact labels.

    Parameters
    ----------
    room : Room
    pose : (4, 4) float
        Camera-to-world (camera x right, y down, z forward; world z up).
    intrinsics : pcseg.io.Intrinsics
        Image size and pinhole parameters.
    seed : int or numpy.random.Generator
        Seeds the depth and colour noise.
    noise : bool or NoiseModel
        ``True``: the default :class:`NoiseModel`; ``False``: exact depth (z of the
        surface hit, no holes, no range limits, no quantisation) and noise-free colour.
    index : int
        Sequence position, used for ``frame.name`` (``"%06d"``) and
        ``frame.timestamp = index / fps``.
    fps : float

    Returns
    -------
    SynthFrame
    """
    import open3d as o3d

    t0 = time.perf_counter()
    _check_room(room)
    pose = _check_pose(pose)
    if not isinstance(intrinsics, Intrinsics):
        raise InputError(f"intrinsics is a {type(intrinsics).__name__}; expected "
                         "pcseg.io.Intrinsics")
    if noise is True:
        model = NoiseModel()
    elif noise is False or noise is None:
        model = None
    elif isinstance(noise, NoiseModel):
        model = noise
    else:
        raise InputError(f"noise is {noise!r}; expected True, False or a NoiseModel")
    rng = _rng(seed, 2)
    w, h = intrinsics.width, intrinsics.height
    r_cw, origin = pose[:3, :3], pose[:3, 3]

    f32 = np.float32
    uu = ((np.arange(w, dtype=np.float64) - intrinsics.cx) / intrinsics.fx).astype(f32)
    vv = ((np.arange(h, dtype=np.float64) - intrinsics.cy) / intrinsics.fy).astype(f32)
    rot = r_cw.astype(f32)
    # World ray directions whose camera z component is 1, so t_hit is the z depth.
    d_world = (uu[None, :, None] * rot[:, 0] + vv[:, None, None] * rot[:, 1] + rot[:, 2])
    rays = np.empty((h, w, 6), f32)
    rays[..., :3] = origin
    rays[..., 3:] = d_world
    scene = room.scene()
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = ans["t_hit"].numpy()
    hit = np.isfinite(t_hit)
    prim = np.where(hit, ans["primitive_ids"].numpy(), 0).astype(np.intp)
    classes = np.where(hit, room.triangle_classes[prim], 0).astype(np.uint8)
    instances = np.where(hit, room.triangle_instances[prim], 0).astype(np.int32)
    z_true = np.where(hit, t_hit, f32(0))

    n_world = ans["primitive_normals"].numpy()
    n_world = n_world / np.maximum(np.sqrt(_dot(n_world, n_world)), f32(1e-12))[..., None]
    facing = _dot(n_world, d_world)
    n_world = np.where((facing > 0)[..., None], -n_world, n_world)
    n_world[~hit] = 0.0
    cos_inc = np.clip(-_dot(n_world, d_world) / np.sqrt(_dot(d_world, d_world)), 0.0, 1.0)
    points = origin.astype(f32) + d_world * z_true[..., None]
    t_cast = time.perf_counter()

    # Colour: Lambertian point light with shadows, a weak camera-side fill, ambient.
    shadow_rays = np.empty((h, w, 6), f32)
    shadow_rays[..., :3] = points + n_world * f32(1e-3)
    shadow_rays[..., 3:] = room.light_m.astype(f32) - shadow_rays[..., :3]
    to_light = shadow_rays[..., 3:]
    occluded = scene.test_occlusions(o3d.core.Tensor(shadow_rays), tnear=0.0,
                                     tfar=0.999).numpy().astype(bool)
    dist2_l = _dot(to_light, to_light)
    lam = np.clip(_dot(n_world, to_light) / np.sqrt(np.maximum(dist2_l, f32(1e-12))), 0.0, 1.0)
    shade = f32(0.32) + f32(0.85 * 9.0) * lam / (f32(9.0) + dist2_l) * ~occluded \
        + f32(0.12) * cos_inc
    color = _albedo(room, points, classes, instances, hit) * (shade * f32(255.0))[..., None]
    if model is not None and model.color_blur_px > 0:
        color = cv2.GaussianBlur(color, (0, 0), model.color_blur_px)
    if model is not None and model.color_sigma > 0:
        color += rng.standard_normal(color.shape, dtype=f32) * f32(model.color_sigma)
    color = np.clip(np.rint(color), 0, 255).astype(np.uint8)

    depth = z_true.copy()
    if model is not None:
        inc = np.arccos(cos_inc)
        sigma = model.sigma_m(z_true, inc).astype(f32)
        depth += rng.standard_normal(depth.shape, dtype=f32) * sigma
        bad = ~hit | (inc > math.radians(model.max_incidence_deg))
        if model.projector_baseline_m > 0:
            proj = origin + r_cw[:, 0] * model.projector_baseline_m
            to_pt = points - proj.astype(f32)
            dist_p = np.maximum(np.sqrt(_dot(to_pt, to_pt)), f32(1e-6))
            # Stop 4 mm short of the surface so that only a real occluder counts.
            proj_rays = np.empty((h, w, 6), f32)
            proj_rays[..., :3] = proj
            proj_rays[..., 3:] = to_pt * (f32(1.0) - f32(0.004) / dist_p)[..., None]
            shadowed = scene.test_occlusions(o3d.core.Tensor(proj_rays), tnear=0.0,
                                             tfar=1.0).numpy().astype(bool)
            facing_proj = _dot(n_world, to_pt) < 0
            bad |= hit & (shadowed | ~facing_proj)
        if model.edge_jump > 0:
            zz = np.where(hit, z_true, np.inf).astype(np.float32)
            nearest = cv2.erode(zz, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
            bad |= (zz - nearest) > model.edge_jump * zz
        if model.dropout_fraction > 0:
            bad |= rng.random(depth.shape) < model.dropout_fraction
        n_blobs = int(rng.poisson(model.dropout_blobs)) if model.dropout_blobs > 0 else 0
        if n_blobs:
            blob = np.zeros((h, w), np.uint8)
            scale = w / 640.0
            for _ in range(n_blobs):
                c = (int(rng.integers(w)), int(rng.integers(h)))
                axes = tuple(max(1, int(round(rng.uniform(1.5, 6.0) * scale))) for _ in range(2))
                cv2.ellipse(blob, c, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
            bad |= blob.astype(bool)
        bad |= (depth < model.min_depth_m) | (depth > model.max_depth_m)
        if model.quantize_mm:
            depth = (np.rint(depth.astype(np.float64) * 1000.0) / 1000.0).astype(f32)
        depth[bad] = 0.0

    normals_cam = n_world @ rot
    up_camera = r_cw.T @ room.up
    frame = Frame(color=color, depth_m=depth, intrinsics=intrinsics,
                  timestamp=index / float(fps), pose=pose.copy(), name=f"{index:06d}",
                  meta={"synthetic": True, "room_seed": room.seed, "noise": model is not None})
    log.debug("render_frame %dx%d: cast %.1f ms, total %.1f ms", w, h,
              1e3 * (t_cast - t0), 1e3 * (time.perf_counter() - t0))
    return SynthFrame(frame=frame, classes=classes, instances=instances, normals=normals_cam,
                      up_camera=up_camera, depth_true_m=z_true, index=index)


def make_sequence(seed, n_frames, width=640, height=480, room=None, noise=True, fps=30.0,
                  intrinsics=None, trajectory_options=None, **room_options):
    """Frames of a smooth handheld sweep through a random room.

    Parameters
    ----------
    seed : int
        Seeds the room (unless ``room`` is given), the trajectory and every frame's noise.
    n_frames : int
    width, height : int
        Image size; the Kinect intrinsics (:func:`kinect_intrinsics`) are scaled to it.
    room : Room, optional
        Use this room instead of ``make_room(seed, **room_options)``.
    noise : bool or NoiseModel
        See :func:`render_frame`.
    fps : float
        Frame rate (30 for a Kinect); sets the motion per frame and the timestamps.
    intrinsics : pcseg.io.Intrinsics, optional
        Overrides ``width``, ``height`` and the Kinect intrinsics.
    trajectory_options : dict, optional
        Passed to :func:`make_trajectory` (``speed_m_s``, ``yaw_rate_rad_s``,
        ``pitch_down_deg``).
    **room_options
        Passed to :func:`make_room`.

    Returns
    -------
    iterator of SynthFrame
        Lazily rendered; arguments are checked at the call.
    """
    seed_int = seed
    _rng(seed)  # validates
    if isinstance(seed, np.random.Generator):
        raise InputError("make_sequence needs an integer seed (it derives several streams)")
    n_frames = _check_count(n_frames, "n_frames")
    if intrinsics is None:
        _check_count(width, "width")
        _check_count(height, "height")
        intrinsics = kinect_intrinsics(width, height)
    elif not isinstance(intrinsics, Intrinsics):
        raise InputError(f"intrinsics is a {type(intrinsics).__name__}; expected pcseg.io.Intrinsics")
    if room is None:
        room = make_room(seed_int, **room_options)
    else:
        _check_room(room)
        if room_options:
            raise InputError(f"room options {sorted(room_options)} given together with a room")
    poses = make_trajectory(room, n_frames, seed_int, fps=fps, **(trajectory_options or {}))

    def frames():
        for i in range(n_frames):
            yield render_frame(room, poses[i], intrinsics, seed=_rng(seed_int, 3, i),
                               noise=noise, index=i, fps=fps)

    return frames()


# --------------------------------------------------------------------------------------
# Writing


def _imwrite(path, img):
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"could not write image {str(path)!r}")


def write_sequence(out_dir, frames, depth_scale=1000.0):
    """Write synthetic frames to disk, every file atomically.

    Layout::

        out_dir/color/000000.png       8-bit RGB
        out_dir/depth/000000.png       16-bit, depth * depth_scale (millimetres), 0 = hole
        out_dir/labels/000000.png      8-bit class id (CLASS_NAMES)
        out_dir/instances/000000.png   16-bit instance id
        out_dir/intrinsics.json        Open3D PinholeCameraIntrinsic JSON
        out_dir/trajectory.log         Redwood .log, camera-to-world per frame

    Files are numbered by position in ``frames``. ``trajectory.log`` holds, per frame,
    a line ``i i i+1`` (the Redwood trajectory convention, readable with
    ``open3d.io.read_pinhole_camera_trajectory``) and the 4 rows of the pose.

    Parameters
    ----------
    out_dir : str or Path
    frames : iterable of SynthFrame
        All of the same intrinsics, with poses.
    depth_scale : float
        Stored depth units per metre.

    Returns
    -------
    int
        Number of frames written.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"output {str(out)!r} exists and is not a folder")
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"depth_scale is {depth_scale}; expected a positive number of units per metre")
    intr, log_lines, n = None, [], 0
    for i, sf in enumerate(frames):
        if not isinstance(sf, SynthFrame):
            raise InputError(f"frame {i} is a {type(sf).__name__}; expected a SynthFrame")
        f = sf.frame
        if intr is None:
            intr = f.intrinsics
        elif f.intrinsics != intr:
            raise InputError(f"frame {i} has intrinsics {f.intrinsics}; expected the same as "
                             f"frame 0 ({intr})")
        if f.pose is None:
            raise InputError(f"frame {i} has no pose; expected a camera-to-world 4x4")
        raw = np.round(f.depth_m.astype(np.float64) * depth_scale)
        if raw.max() > 65535:
            raise InputError(f"frame {i} depth {f.depth_m.max():.3f} m does not fit 16 bits "
                             f"at depth_scale={depth_scale}")
        if sf.instances.min() < 0 or sf.instances.max() > 65535:
            raise InputError(f"frame {i} instance ids span {sf.instances.min()}.."
                             f"{sf.instances.max()}; expected 0..65535")
        name = f"{i:06d}.png"
        _imwrite(out / "color" / name, cv2.cvtColor(f.color, cv2.COLOR_RGB2BGR))
        _imwrite(out / "depth" / name, raw.astype(np.uint16))
        _imwrite(out / "labels" / name, sf.classes.astype(np.uint8))
        _imwrite(out / "instances" / name, sf.instances.astype(np.uint16))
        log_lines.append(f"{i} {i} {i + 1}")
        log_lines += [" ".join(f"{v:.10f}" for v in row) for row in f.pose]
        n += 1
    if n == 0:
        raise InputError("no frames to write; expected at least one SynthFrame")
    write_text(out / "intrinsics.json", json.dumps(intr.to_json(), indent=2) + "\n")
    write_text(out / "trajectory.log", "\n".join(log_lines) + "\n")
    log.info("wrote %d synthetic frames to %s", n, out)
    return n
