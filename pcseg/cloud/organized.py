"""Organized point clouds: depth image -> (H, W) grid of 3D points and normals.

Uses Open3D's tensor image API (``filter_bilateral``, ``create_vertex_map``,
``create_normal_map``), which keeps the pixel grid: invalid pixels stay in place with a
False validity flag, so that labels computed on the grid map straight back onto points.

Orienting and masking the normals, and the fused orient-smooth-orient pass, have a numba
kernel beside their numpy reference; :mod:`pcseg.compiled` chooses between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import open3d as o3d

from pcseg.compiled import dispatch, kernel
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.io import Intrinsics


@dataclass
class OrganizedCloud:
    """3D points and normals on the pixel grid.

    Attributes
    ----------
    points : (H, W, 3) float32, metres
        Camera coordinates (x right, y down, z forward); 0 where invalid.
    normals : (H, W, 3) float32
        Unit normals oriented towards the camera (``dot(n, p) < 0``); 0 where invalid.
    valid : (H, W) bool
        Pixels with a depth measurement and a defined normal.
    """

    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.valid.shape


def organized_cloud(depth_m: np.ndarray, intrinsics: Intrinsics, bilateral_kernel_px: int = 5,
                    bilateral_sigma_depth_m: float = 0.05,
                    bilateral_sigma_space_px: float = 3.0,
                    normal_smooth_px: int = 9) -> OrganizedCloud:
    """Back-project a depth image into an organized cloud with normals.

    Parameters
    ----------
    depth_m : (H, W) float32, metres
        0 where there is no measurement.
    intrinsics : pcseg.io.Intrinsics
        For the same image size.
    bilateral_kernel_px : int
        Side of the bilateral filter window applied to depth before back-projection
        (0 disables the filter). Smoothing depth makes the normals far less noisy.
    bilateral_sigma_depth_m : float
        Range sigma of the bilateral filter; neighbours farther than a few sigmas in
        depth (other surfaces, holes) do not contribute.
    bilateral_sigma_space_px : float
        Spatial sigma of the bilateral filter.
    normal_smooth_px : int
        Side of the window over which the normals of valid pixels are averaged (0 or 1
        disables it). Kinect depth is quantised, so neighbour-difference normals of a wall
        3 m away scatter by 25-30 degrees; a 9 px window brings that to about 11.

    Returns
    -------
    OrganizedCloud
    """
    depth_m = np.ascontiguousarray(depth_m, dtype=np.float32)
    if depth_m.ndim != 2:
        raise InputError(f"depth has shape {depth_m.shape}; expected (H, W)")
    h, w = depth_m.shape
    if (intrinsics.width, intrinsics.height) != (w, h):
        raise InputError(f"intrinsics are for {intrinsics.width}x{intrinsics.height} but depth "
                         f"is {w}x{h}")
    # from_numpy shares depth_m's memory (Open3D only reads it): no copy.
    image = o3d.t.geometry.Image(o3d.core.Tensor.from_numpy(depth_m))
    if bilateral_kernel_px:
        if bilateral_kernel_px not in (3, 5, 7):
            raise InputError(f"bilateral_kernel_px is {bilateral_kernel_px}; valid choices: "
                             "0, 3, 5, 7")
        image = image.filter_bilateral(int(bilateral_kernel_px), float(bilateral_sigma_depth_m),
                                       float(bilateral_sigma_space_px))
    K = o3d.core.Tensor(intrinsics.matrix, dtype=o3d.core.float64)
    vertex_map = image.create_vertex_map(K, invalid_fill=0.0)
    normal_map = vertex_map.create_normal_map(invalid_fill=0.0)
    points = vertex_map.as_tensor().numpy()
    normals = normal_map.as_tensor().numpy()
    points = np.ascontiguousarray(points.reshape(h, w, 3), dtype=np.float32)
    normals = np.ascontiguousarray(normals.reshape(h, w, 3), dtype=np.float32)
    # The maps are this call's own buffers (the arrays keep their tensors alive): the
    # compiled path overwrites them in place.
    return cloud_from_maps(points, normals, depth_m, normal_smooth_px)


def _cloud_from_maps_numba(points: np.ndarray, normals: np.ndarray, depth_m: np.ndarray,
                           normal_smooth_px: int) -> OrganizedCloud:
    if not (normal_smooth_px and normal_smooth_px > 1):
        return orient_and_mask(points, normals, depth_m > 0)
    # In place, so the cloud allocates no further (H, W, 3) arrays, whose first touch
    # costs about as much as the arithmetic.
    valid = np.empty(depth_m.shape, dtype=bool)
    window = int(normal_smooth_px)
    w = depth_m.shape[1]
    h = depth_m.shape[0]
    padded = np.zeros((w + window, 3), np.float64)
    box = np.empty((w, 3), np.float32)
    _smoothed_cloud_kernel(points.reshape(h, 3 * w), normals.reshape(h, 3 * w), depth_m,
                           window, valid, np.zeros((window + 1, 3 * w), np.float32), padded,
                           padded[window // 2:window // 2 + w].reshape(-1), box,
                           box.reshape(-1), np.empty(3 * w, np.float32), np.empty(w, bool))
    return OrganizedCloud(points, normals, valid)


@dispatch(_cloud_from_maps_numba)
def cloud_from_maps(points: np.ndarray, normals: np.ndarray, depth_m: np.ndarray,
                    normal_smooth_px: int) -> OrganizedCloud:
    """The cloud of a vertex map and its raw normal map: oriented, normalised and masked
    normals (:func:`orient_and_mask`), averaged over a window (:func:`smooth_normals`),
    then oriented, normalised and masked again by ``depth_m > 0``: with averaging, a
    pixel with depth is valid when any pixel of its window has a raw normal.

    Parameters
    ----------
    points : (H, W, 3) float32, C-contiguous
    normals : (H, W, 3) float32, C-contiguous
        Any length or sign; zero or non-finite where undefined.
    depth_m : (H, W) float32
        0 where there is no measurement.
    normal_smooth_px : int
        Side of the averaging window (0 or 1: no averaging).

    Returns
    -------
    OrganizedCloud
        The compiled path overwrites ``points`` and ``normals`` and returns them.
    """
    has_depth = depth_m > 0
    cloud = orient_and_mask(points, normals, has_depth)
    if normal_smooth_px and normal_smooth_px > 1:
        # Every pixel with depth takes the averaged normal of its window, also where its
        # own raw normal is undefined (beside a depth hole, on the last row and column):
        # a pixel with depth must not drop out of the labeling for want of a neighbour.
        cloud = orient_and_mask(np.where(has_depth[..., None], points, 0.0),
                                smooth_normals(cloud.normals, normal_smooth_px), has_depth)
    return cloud


def smooth_normals(normals: np.ndarray, window_px: int) -> np.ndarray:
    """Average oriented normals over a square window (invalid pixels hold 0 and add nothing).

    Parameters
    ----------
    normals : (H, W, 3) float32
        Unit normals, 0 where invalid.
    window_px : int

    Returns
    -------
    (H, W, 3) float32
        Not normalised; :func:`orient_and_mask` normalises.
    """
    return cv2.boxFilter(normals, -1, (int(window_px), int(window_px)), normalize=False,
                         borderType=cv2.BORDER_CONSTANT)


@kernel
def _orient_normalize_kernel(p, n, depth_valid, op, on, out_valid):
    """Normalise normals, flip those facing away from the camera, zero invalid pixels.

    Points ``p``, normals ``n`` and the outputs ``op``, ``on`` are (H, W, 3) float32
    C-contiguous arrays as (H, 3W) rows, views the caller makes (``.reshape`` in a kernel
    compiles numba's reshape on its own on a first run).
    """
    h, w = depth_valid.shape
    inf = np.float32(np.inf)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for r in range(h):
        # Branch-free, flat indices, and np.divide rather than `/` (numba checks every `/`
        # for a zero divisor, a branch that stops the loop vectorising). n / -norm equals
        # -(n / norm) exactly, so the sign is applied after the division.
        for c in range(w):
            j = 3 * c
            px, py, pz = p[r, j], p[r, j + 1], p[r, j + 2]
            nx, ny, nz = n[r, j], n[r, j + 1], n[r, j + 2]
            norm = np.sqrt(nx * nx + ny * ny + nz * nz)
            ok = (depth_valid[r, c] & (norm > 1e-6) & (norm < inf) & (abs(px) < inf)
                  & (abs(py) < inf) & (abs(pz) < inf))
            out_valid[r, c] = ok
            norm = norm if ok else one
            sign = -one if nx * px + ny * py + nz * pz > 0 else one
            op[r, j] = px if ok else zero
            op[r, j + 1] = py if ok else zero
            op[r, j + 2] = pz if ok else zero
            on[r, j] = sign * np.divide(nx, norm) if ok else zero
            on[r, j + 1] = sign * np.divide(ny, norm) if ok else zero
            on[r, j + 2] = sign * np.divide(nz, norm) if ok else zero


def _orient_and_mask_numba(points: np.ndarray, normals: np.ndarray,
                           depth_valid: np.ndarray) -> OrganizedCloud:
    out_p = np.empty(points.shape, np.float32)
    out_n = np.empty(points.shape, np.float32)
    out_v = np.empty(depth_valid.shape, bool)
    h, w = depth_valid.shape
    _orient_normalize_kernel(np.ascontiguousarray(points, np.float32).reshape(h, 3 * w),
                             np.ascontiguousarray(normals, np.float32).reshape(h, 3 * w),
                             np.ascontiguousarray(depth_valid), out_p.reshape(h, 3 * w),
                             out_n.reshape(h, 3 * w), out_v)
    return OrganizedCloud(out_p, out_n, out_v)


@dispatch(_orient_and_mask_numba)
def orient_and_mask(points: np.ndarray, normals: np.ndarray,
                    depth_valid: np.ndarray) -> OrganizedCloud:
    """Orient normals towards the camera, normalise them and build the validity mask.

    Parameters
    ----------
    points : (H, W, 3) float32
    normals : (H, W, 3) float32
        Any length or sign; zero or non-finite where undefined.
    depth_valid : (H, W) bool

    Returns
    -------
    OrganizedCloud
    """
    norm = np.linalg.norm(normals, axis=2)
    valid = depth_valid & np.isfinite(norm) & (norm > 1e-6) & np.isfinite(points).all(axis=2)
    normals = np.where(valid[..., None], normals / np.where(valid, norm, 1.0)[..., None], 0.0)
    # Normals facing away from the camera (dot(n, p) > 0) are flipped: a surface is seen
    # from its front, and the sign must be consistent for the normal unaries to compare.
    facing_away = np.einsum("hwc,hwc->hw", normals, points) > 0
    normals[facing_away] *= -1
    points = np.where(valid[..., None], points, 0.0).astype(np.float32)
    return OrganizedCloud(points, normals.astype(np.float32), valid)


@kernel
def _orient_row_kernel(points, normals, valid, out_normals):
    """One row of :func:`_orient_normalize_kernel`, in place: ``valid`` (W,) bool goes in as the
    depth mask and comes out as the final mask, ``points`` (3W,) is zeroed where invalid,
    ``normals`` (3W,) float32 in, ``out_normals`` (3W,) float32 out.

    Same arithmetic as :func:`_orient_normalize_kernel`. Rows are flat (an (W, 3) view would not
    vectorise), and each array is read and written through a single argument, so that
    no runtime overlap check sends the loop to its scalar version.
    """
    inf = np.float32(np.inf)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for c in range(valid.shape[0]):
        j = 3 * c
        px, py, pz = points[j], points[j + 1], points[j + 2]
        nx, ny, nz = normals[j], normals[j + 1], normals[j + 2]
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        ok = (valid[c] & (norm > 1e-6) & (norm < inf) & (abs(px) < inf) & (abs(py) < inf)
              & (abs(pz) < inf))
        valid[c] = ok
        norm = norm if ok else one
        sign = -one if nx * px + ny * py + nz * pz > 0 else one
        points[j] = px if ok else zero
        points[j + 1] = py if ok else zero
        points[j + 2] = pz if ok else zero
        out_normals[j] = sign * np.divide(nx, norm) if ok else zero
        out_normals[j + 1] = sign * np.divide(ny, norm) if ok else zero
        out_normals[j + 2] = sign * np.divide(nz, norm) if ok else zero


@kernel(opt=3)  # faster at level 3 for little more compile (issue 14)
def _smoothed_cloud_kernel(p, n, depth, window, valid, ring, padded, vsum, box, box_flat,
                           row_points, row_valid):
    """Orient, normalise and mask the normals, sum them over a ``window`` x ``window``
    box, then orient, normalise and mask the sums; in place.

    Equals :func:`_orient_normalize_kernel` (mask ``depth > 0``), ``cv2.boxFilter(...,
    normalize=False, borderType=cv2.BORDER_CONSTANT)`` on its normals, then
    :func:`_orient_normalize_kernel` again (mask ``depth > 0`` again), in one pass over the
    rows. The points ``p`` (H, W, 3) float32, as (H, 3W) rows, are zeroed where invalid;
    the normals ``n``, likewise, hold the raw normals and receive the smoothed unit
    normals; ``valid`` (H, W) bool receives the mask.

    Scratch from the caller (a numpy allocation in a kernel is compiled on its own on a
    first run, issue 14): ``ring`` (window + 1, 3W) float32 zeros, ``padded``
    (W + window, 3) float64 zeros, ``box`` (W, 3) float32, ``row_points`` (3W,) float32,
    ``row_valid`` (W,) bool; ``vsum`` is ``padded[window // 2:window // 2 + W]`` and
    ``box_flat`` is ``box``, both as flat views (the caller makes every view: ``.reshape``
    in a kernel compiles numba's reshape on its own).
    """
    h, w = depth.shape
    w3 = 3 * w
    before = window // 2
    after = window - 1 - before
    # ring: the oriented normals of the last window + 1 rows; row i - window leaves the
    # vertical sum when row i enters, so both must still be held.
    slots = window + 1
    half = w // 2
    # padded: the vertical sums with their zero borders. Float64 like OpenCV's box filter
    # on float32: adding and removing rows leaves drift far below float32 resolution.
    # The raw pass masks a copy of the row (row_points): a pixel with depth but no raw
    # normal keeps its point and its depth mask, and takes the averaged normal of its
    # window.
    for i in range(h + after):
        # The leaving row is indexed, not viewed (each view is lowered on its own).
        old = (i - window) % slots
        if i < h:
            new = ring[i % slots]
            for c in range(w):
                valid[i, c] = depth[i, c] > 0
                row_valid[c] = valid[i, c]
            for j in range(w3):
                row_points[j] = p[i, j]
            _orient_row_kernel(row_points, n[i], row_valid, new)
            for j in range(w3):
                vsum[j] += np.float64(new[j]) - np.float64(ring[old, j])
        else:
            for j in range(w3):
                vsum[j] -= ring[old, j]
        # Raw row i has been read, so output row r = i - after (all of whose window is
        # now summed) may overwrite its normals.
        r = i - after
        if r >= 0:
            # box[c] = sum_{k < window} padded[c + k] per channel, rounded to float32
            # (written out here: a kernel of its own cost a first run about 0.1 s more,
            # issue 14). A running sum is one long chain of dependent additions; the two
            # halves of the row run side by side so that two chains per channel overlap.
            # Offsets into ``padded`` and ``box``, not slice views of them: each view is
            # lowered as an array of its own.
            a0 = a1 = a2 = b0 = b1 = b2 = 0.0
            for k in range(window):
                a0 += padded[k, 0]
                a1 += padded[k, 1]
                a2 += padded[k, 2]
                b0 += padded[half + k, 0]
                b1 += padded[half + k, 1]
                b2 += padded[half + k, 2]
            for c in range(half):
                box[c, 0] = a0
                box[c, 1] = a1
                box[c, 2] = a2
                box[half + c, 0] = b0
                box[half + c, 1] = b1
                box[half + c, 2] = b2
                a0 += padded[c + window, 0] - padded[c, 0]
                a1 += padded[c + window, 1] - padded[c, 1]
                a2 += padded[c + window, 2] - padded[c, 2]
                b0 += padded[half + window + c, 0] - padded[half + c, 0]
                b1 += padded[half + window + c, 1] - padded[half + c, 1]
                b2 += padded[half + window + c, 2] - padded[half + c, 2]
            if w - half > half:
                box[2 * half, 0] = b0
                box[2 * half, 1] = b1
                box[2 * half, 2] = b2
            _orient_row_kernel(p[r], box_flat, valid[r], n[r])


def cloud_arrays(cloud: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points, normals and valid mask of an organized cloud, checked.

    Parameters
    ----------
    cloud : OrganizedCloud or pcseg.crf.features.Features
        Anything with ``points``, ``normals`` and ``valid``.

    Returns
    -------
    points, normals : (H, W, 3) float32
    valid : (H, W) bool

    Raises
    ------
    InputError
        ``cloud`` lacks one of the three, or their shapes disagree.
    """
    try:
        points, normals, valid = cloud.points, cloud.normals, cloud.valid
    except AttributeError:
        raise InputError(f"expected an OrganizedCloud or Features with points, normals and "
                         f"valid; got a {type(cloud).__name__}") from None
    points, normals, valid = np.asarray(points), np.asarray(normals), np.asarray(valid, bool)
    if points.ndim != 3 or points.shape[2] != 3 or normals.shape != points.shape or \
            valid.shape != points.shape[:2]:
        raise InputError(f"cloud points {points.shape}, normals {normals.shape} and valid "
                         f"{valid.shape}; expected (H, W, 3), (H, W, 3) and (H, W)")
    return points, normals, valid
