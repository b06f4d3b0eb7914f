"""Plane fits in camera coordinates: a deterministic RANSAC plane refined by least squares,
and the angle between two directions (plane normals, up vectors).

Planes are ``(nx, ny, nz, d)`` with ``n . p + d = 0`` and ``n`` a unit normal; used by the
floor and ceiling of :mod:`pcseg.cloud.gravity` and by the walls and region planes of
:mod:`pcseg.structure`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pcseg.cloud.vectors import masked_rows
from pcseg.errors import InputError


def angle_deg(a: ArrayLike, b: ArrayLike) -> float:
    """Angle between two vectors in degrees.

    Parameters
    ----------
    a, b : (3,) float
        Need not be unit vectors.

    Returns
    -------
    float
        In [0, 180].
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c = float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def fit_plane(points: ArrayLike, distance_threshold_m: float = 0.02, iterations: int = 300,
              seed: int = 0,
              max_score_points: int = 4000) -> tuple[np.ndarray, np.ndarray, float]:
    """RANSAC plane refined by least squares on its inliers (deterministic).

    Open3D's ``segment_plane`` draws its samples on several threads, so its result
    changes from run to run even with a seed; this vectorised numpy RANSAC repeats
    exactly. Candidate planes through random point triples are scored on an even
    subsample of at most ``max_score_points`` points; the best one is refined twice by
    least squares on its inliers among all points.

    Parameters
    ----------
    points : (N, 3) float
        At least 3 points, metres.
    distance_threshold_m : float
        Inlier distance.
    iterations : int
        Candidate planes.
    seed : int
    max_score_points : int

    Returns
    -------
    plane : (4,) float64
        ``(n, d)``, ``n . p + d = 0``, oriented so that ``d >= 0`` (the camera, at the
        origin, is on the side ``n`` points to).
    inliers : (N,) bool
    rms_m : float
        RMS distance of the inliers to the refined plane.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise InputError(f"plane fit got points of shape {points.shape}; expected (N >= 3, 3)")
    if not distance_threshold_m > 0:
        raise InputError(f"distance_threshold_m is {distance_threshold_m}; expected > 0")
    rng = np.random.default_rng(seed)
    n_pts = len(points)
    # np.take: the same rows as fancy indexing, about 4 times faster on (N, 3) points.
    score = points if n_pts <= max_score_points else np.take(
        points, np.linspace(0, n_pts - 1, max_score_points).astype(np.int64), axis=0)
    tri = np.take(score, rng.integers(0, len(score), size=(int(iterations), 3)), axis=0)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    ok = length > 1e-12
    if ok.any():
        normal, tri = normal[ok] / length[ok, None], tri[ok]
        offset = -np.einsum("ij,ij->i", normal, tri[:, 0])
        # In place, and counted without a bool-to-int sum: the same counts (with the eigh
        # below, a refit's 11 plane fits on a 7-Scenes frame take 31 ms instead of 45).
        dist = score @ normal.T
        dist += offset
        np.abs(dist, out=dist)
        counts = np.count_nonzero(dist <= distance_threshold_m, axis=0)
        best = int(np.argmax(counts))
        n, d = normal[best], offset[best]
        inliers = np.abs(points @ n + d) <= distance_threshold_m
    else:
        inliers = np.ones(n_pts, bool)
    for _ in range(2):
        if inliers.sum() < 3:
            inliers = np.ones(n_pts, bool)
        sel = masked_rows(points, inliers)
        centroid = sel.mean(axis=0)
        centred = sel - centroid
        # The least-variance direction: the eigenvector of the 3x3 scatter matrix (the
        # last right singular vector of the centred points, without an (N, 3) SVD).
        n = np.linalg.eigh(centred.T @ centred)[1][:, 0]
        d = -float(n @ centroid)
        new = np.abs(points @ n + d) <= distance_threshold_m
        if new.sum() >= 3:
            inliers = new
    if d < 0:
        n, d = -n, -d
    rms = float(np.sqrt(np.mean((masked_rows(points, inliers) @ n + d) ** 2)))
    return np.concatenate([n, [d]]), inliers, rms
