"""Organized point clouds: depth image -> (H, W) grid of 3D points and normals.

Uses Open3D's tensor image API (``filter_bilateral``, ``create_vertex_map``,
``create_normal_map``), which keeps the pixel grid: invalid pixels stay in place with a
False validity flag, so that labels computed on the grid map straight back onto points.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import open3d as o3d

from pcseg import kernels
from pcseg.errors import InputError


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
    def shape(self):
        return self.valid.shape


def organized_cloud(depth_m, intrinsics, bilateral_kernel_px=5, bilateral_sigma_depth_m=0.05,
                    bilateral_sigma_space_px=3.0, normal_smooth_px=9):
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
            raise InputError(f"bilateral_kernel_px is {bilateral_kernel_px}; valid choices: 0, 3, 5, 7")
        image = image.filter_bilateral(int(bilateral_kernel_px), float(bilateral_sigma_depth_m),
                                       float(bilateral_sigma_space_px))
    K = o3d.core.Tensor(intrinsics.matrix, dtype=o3d.core.float64)
    vertex_map = image.create_vertex_map(K, invalid_fill=0.0)
    normal_map = vertex_map.create_normal_map(invalid_fill=0.0)
    points = vertex_map.as_tensor().numpy()
    normals = normal_map.as_tensor().numpy()
    points = np.ascontiguousarray(points.reshape(h, w, 3), dtype=np.float32)
    normals = np.ascontiguousarray(normals.reshape(h, w, 3), dtype=np.float32)
    smooth = bool(normal_smooth_px and normal_smooth_px > 1)
    if kernels.AVAILABLE and smooth:
        # The maps are this call's own buffers (the arrays keep their tensors alive): the
        # kernel overwrites them in place, so the cloud allocates no further (H, W, 3)
        # arrays, whose first touch costs about as much as the arithmetic.
        valid = np.empty((h, w), dtype=bool)
        kernels.smoothed_cloud(points, normals, depth_m, int(normal_smooth_px), valid)
        return OrganizedCloud(points, normals, valid)
    cloud = orient_and_mask(points, normals, depth_m > 0)
    if smooth:
        cloud = orient_and_mask(cloud.points, smooth_normals(cloud.normals, normal_smooth_px),
                                cloud.valid)
    return cloud


def smooth_normals(normals, window_px):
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


def orient_and_mask(points, normals, depth_valid):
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
    if kernels.AVAILABLE:
        out_p = np.empty(points.shape, np.float32)
        out_n = np.empty(points.shape, np.float32)
        out_v = np.empty(depth_valid.shape, bool)
        kernels.orient_normalize(np.ascontiguousarray(points, np.float32),
                                 np.ascontiguousarray(normals, np.float32),
                                 np.ascontiguousarray(depth_valid), out_p, out_n, out_v)
        return OrganizedCloud(out_p, out_n, out_v)
    norm = np.linalg.norm(normals, axis=2)
    valid = depth_valid & np.isfinite(norm) & (norm > 1e-6) & np.isfinite(points).all(axis=2)
    normals = np.where(valid[..., None], normals / np.where(valid, norm, 1.0)[..., None], 0.0)
    # Normals facing away from the camera (dot(n, p) > 0) are flipped: a surface is seen
    # from its front, and the sign must be consistent for the normal unaries to compare.
    facing_away = np.einsum("hwc,hwc->hw", normals, points) > 0
    normals[facing_away] *= -1
    points = np.where(valid[..., None], points, 0.0).astype(np.float32)
    return OrganizedCloud(points, normals.astype(np.float32), valid)
