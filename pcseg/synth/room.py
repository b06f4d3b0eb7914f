"""A random furnished room as one labelled triangle mesh (:func:`make_room`).

A room (floor, ceiling, walls, furniture boxes and pictures on the walls) is built as a
triangle mesh whose triangles carry a class id and an instance id
(:mod:`pcseg.synth.classes`); :mod:`pcseg.synth.render` ray-casts it.

Conventions
-----------
World frame
    Right-handed, **z up**, metres. The floor is the plane ``z = 0``, the ceiling is
    ``z = room.height_m``; the room's footprint is a convex polygon in the xy plane,
    roughly centred on the origin. :attr:`Room.up` is ``(0, 0, 1)``.
Planes
    :attr:`Room.planes` maps the instance id of each planar surface (floor, ceiling,
    every wall) to ``(nx, ny, nz, d)`` with ``n . p + d = 0``, ``n`` a unit normal
    pointing into the room.
Instances
    0 none, 1 floor, 2 ceiling, then one id per wall (in footprint order), then one id
    per box (furniture, objects on furniture, pictures on walls).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from pcseg.errors import InputError
from pcseg.synth.classes import CEILING, CEILING_INSTANCE, FLOOR, FLOOR_INSTANCE, OTHER, WALL
from pcseg.synth.seeds import generator

if TYPE_CHECKING:
    import open3d as o3d

log = logging.getLogger(__name__)

ROOM_SHAPES = ("random", "rect", "polygon")
FLOOR_PATTERNS = ("wood", "tiles", "carpet")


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
    def top_z_m(self) -> float:
        """Height of the top face."""
        return self.base_z_m + self.size_m[2]

    def corners_xy(self) -> np.ndarray:
        """(4, 2) float64 footprint corners, counter-clockwise."""
        return _obb_corners(self.center_xy_m, self.size_m[:2], self.yaw_rad)

    def world_to_local(self, points_m: np.ndarray) -> np.ndarray:
        """World points in box coordinates.

        Parameters
        ----------
        points_m : (..., 3) float
            World coordinates.

        Returns
        -------
        (..., 3) float64
            Origin at the footprint centre, x and y along the box's local axes, z above
            the base.
        """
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
        Class id per triangle (see :data:`pcseg.synth.CLASS_NAMES`).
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
    planes: dict[int, np.ndarray]
    up: np.ndarray
    footprint_m: np.ndarray
    height_m: float
    wall_instances: np.ndarray
    boxes: list[Box]
    light_m: np.ndarray
    free_center_m: np.ndarray
    free_radius_m: float
    floor_pattern: str
    texture: dict[str, object]
    seed: int | None = None
    _scene: object = field(default=None, init=False, repr=False)

    def __getstate__(self) -> dict:
        # The ray-casting scene is a cache and cannot be pickled; rebuild it on demand.
        state = self.__dict__.copy()
        state["_scene"] = None
        return state

    @property
    def n_instances(self) -> int:
        """Number of instance ids, including 0."""
        return len(self.instance_classes)

    def scene(self) -> o3d.t.geometry.RaycastingScene:
        """The (cached) :class:`open3d.t.geometry.RaycastingScene` of the mesh."""
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(self.vertices_m, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(self.triangles, dtype=np.uint32)))
            self._scene = scene
        return self._scene

    def mesh(self, instance: int | None = None) -> o3d.geometry.TriangleMesh:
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

    def contains_xy(self, xy_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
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


def make_room(seed: int | np.random.Generator, shape: str = "random",
              size_m: tuple[float, float] | np.ndarray | None = None,
              height_m: float | None = None, n_furniture: int | None = None,
              n_objects: int | None = None, n_pictures: int | None = None,
              floor_pattern: str | None = None) -> Room:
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
    rng = generator(seed, 0)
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
                size = np.array([rng.uniform(0.5, 1.6), rng.uniform(0.3, 0.6),
                                 rng.uniform(0.7, 2.1)])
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
            size = np.array([rng.uniform(0.08, 0.35), rng.uniform(0.08, 0.35),
                             rng.uniform(0.05, 0.4)])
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
            size = np.array([rng.uniform(0.3, 1.0), rng.uniform(0.015, 0.04),
                             rng.uniform(0.25, 0.8)])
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
