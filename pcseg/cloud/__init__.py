"""3D geometry of one frame: the organized cloud, its gravity direction, plane fits.

Modules, in data-flow order: :mod:`~pcseg.cloud.organized` (depth image -> (H, W) grid of
camera-frame points and camera-facing normals, :class:`OrganizedCloud`),
:mod:`~pcseg.cloud.gravity` (the up direction from the normals, with the floor and
ceiling planes: :class:`GravityEstimate`) and :mod:`~pcseg.cloud.planes` (the
deterministic RANSAC :func:`fit_plane` and :func:`angle_deg`, used by gravity and by
:mod:`pcseg.structure`).
"""

from __future__ import annotations

from pcseg.cloud.gravity import (
    CAMERA_UP,
    GravityEstimate,
    estimate_gravity,
    far_outliers,
    up_from_normals,
)
from pcseg.cloud.organized import (
    OrganizedCloud,
    cloud_from_maps,
    organized_cloud,
    orient_and_mask,
    smooth_normals,
)
from pcseg.cloud.planes import angle_deg, fit_plane

__all__ = [
    "OrganizedCloud", "organized_cloud", "cloud_from_maps", "orient_and_mask",
    "smooth_normals",
    "CAMERA_UP", "GravityEstimate", "estimate_gravity", "far_outliers", "up_from_normals",
    "angle_deg", "fit_plane",
]
