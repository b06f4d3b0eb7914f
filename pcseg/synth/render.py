"""Ray-casting one synthetic RGB-D frame with exact labels (:func:`render_frame`).

Frames are ray-cast with Open3D's :class:`open3d.t.geometry.RaycastingScene`, shaded
(Lambertian point light with shadows, the procedural textures of
:mod:`pcseg.synth.textures`) and, optionally, corrupted with the Kinect-like
:class:`pcseg.synth.NoiseModel`.

Conventions
-----------
Depth
    ``z`` along the optical axis in metres (not the ray length); 0 = no measurement.
Normals
    :attr:`SynthFrame.normals` are unit surface normals in **camera** coordinates,
    oriented towards the camera; :attr:`SynthFrame.normals_world` gives them in world
    coordinates. :attr:`SynthFrame.up_camera` is gravity-up in camera coordinates.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import cv2
import numpy as np

from pcseg.errors import InputError
from pcseg.io import Frame, Intrinsics
from pcseg.synth.checks import check_pose, check_room
from pcseg.synth.noise import NoiseModel
from pcseg.synth.room import Room
from pcseg.synth.seeds import generator
from pcseg.synth.textures import albedo

log = logging.getLogger(__name__)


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
        Class id per pixel of the surface actually hit (see :data:`pcseg.synth.CLASS_NAMES`);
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
    def normals_world(self) -> np.ndarray:
        """(H, W, 3) float32 normals in world coordinates."""
        return (self.normals @ self.frame.pose[:3, :3].T.astype(np.float32)).astype(np.float32)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def render_frame(room: Room, pose: np.ndarray, intrinsics: Intrinsics,
                 seed: int | np.random.Generator = 0, noise: bool | NoiseModel = True,
                 index: int = 0, fps: float = 30.0) -> SynthFrame:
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
    check_room(room)
    pose = check_pose(pose)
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
    rng = generator(seed, 2)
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
    color = albedo(room, points, classes, instances, hit) * (shade * f32(255.0))[..., None]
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
