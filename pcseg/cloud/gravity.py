"""The gravity (up) direction of a frame, and its floor and ceiling planes.

Indoors, most surfaces are either horizontal (floor, ceiling, table tops, seats) or
vertical (walls, cupboard fronts). Up is the direction that is parallel to the first kind
of normals and perpendicular to the second (Gupta, Arbelaez & Malik, CVPR 2013):

1. Start from a prior: the previous frame's up, or the camera's -y axis.
2. Split the normals into "parallel" (within ``tol`` of +-up) and "perpendicular"
   (within ``tol`` of the horizontal plane) and take as the new up the direction ``g``
   that maximises ``sum_par (n.g)^2 - sum_perp (n.g)^2`` (the top eigenvector of
   ``sum_par n n^T - sum_perp n n^T``), with ``tol`` shrinking from 45 to 10 degrees.
   Without any horizontal surface the walls alone fix up as the direction most
   perpendicular to their normals; with walls of a single direction only, the prior
   decides the remaining roll (and the estimate says so).
3. The sign is that of the prior (up points roughly along the camera's -y). In a
   Manhattan room the two horizontal axes fit the normals as well as up does: the
   iteration settles on the axis nearest the prior, so the prior must be within about
   45 degrees of the truth (a level-ish camera, or the previous frame's up).
4. Floor: the lowest well-supported horizontal plane below the camera that faces up and
   has (almost) nothing below it, fitted by RANSAC (:func:`pcseg.cloud.planes.fit_plane`).
   Ceiling: likewise the highest downward-facing plane above the camera.

Normals in pcseg face the camera, so an upward-facing horizontal surface is always below
the camera and a downward-facing one above it: floor and ceiling follow from the sign of
up. Heights are signed distances along up; the camera is at height 0 (its origin), floor
points have negative camera-relative heights.

Planes are ``(nx, ny, nz, d)`` with ``n . p + d = 0`` in camera coordinates and ``n`` a
unit normal pointing into the room (for the floor: up; for the ceiling: down), so
``n . p + d`` is the signed distance of ``p`` from the plane on the room side.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from pcseg.cloud.organized import cloud_arrays
from pcseg.cloud.planes import angle_deg, fit_plane
from pcseg.cloud.vectors import masked_rows, norms
from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.crf.features import Features

log = logging.getLogger(__name__)

CAMERA_UP = np.array([0.0, -1.0, 0.0])
_TOLERANCES_DEG = (45.0, 45.0, 30.0, 20.0, 15.0, 15.0, 10.0, 10.0)
_MAX_SAMPLES = 60_000


@dataclass
class GravityEstimate:
    """Up direction of one frame, with its floor and ceiling planes where visible.

    Attributes
    ----------
    up : (3,) float64
        Unit gravity-up vector in camera coordinates (x right, y down, z forward).
    floor_plane : (4,) float64 or None
        ``(n, d)`` with ``n . p + d = 0``, ``n`` pointing up; None if no floor is visible.
    ceiling_plane : (4,) float64 or None
        Likewise with ``n`` pointing down.
    method : str
        Evidence used, joined by ``+``: ``floor``, ``ceiling``, ``horizontal`` (other
        upward/downward-facing surfaces), ``walls``, ``prior``; or ``"prior only"`` /
        ``"camera axis"`` when nothing in the frame constrains up.
    confidence : float
        0..1: the share of normals that agree with the estimate (parallel or
        perpendicular to it within 10 degrees), reduced when up is only weakly
        constrained (walls of one direction only).
    ok : bool
        False when the frame alone does not determine up (no horizontal surface and at
        most one wall direction, or too few normals); ``up`` is then the prior's best
        guess and ``message`` says why.
    message : str
        One line for logs and summaries.
    n_horizontal, n_vertical : int
        Sampled normals parallel / perpendicular to up within 10 degrees.
    floor_inliers, ceiling_inliers : int
        RANSAC inliers of the plane fits (0 without a plane).
    extra : dict
        Diagnostics added to :meth:`to_json`: the up from the normals alone
        (``normals_up``), the floor's and ceiling's angles to it, the ``wall_spread``.
    """

    up: np.ndarray
    floor_plane: np.ndarray | None = None
    ceiling_plane: np.ndarray | None = None
    method: str = "camera axis"
    confidence: float = 0.0
    ok: bool = False
    message: str = ""
    n_horizontal: int = 0
    n_vertical: int = 0
    floor_inliers: int = 0
    ceiling_inliers: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def camera_height_m(self) -> float | None:
        """Height of the camera above the floor plane in metres, or None."""
        return None if self.floor_plane is None else float(self.floor_plane[3])

    @property
    def room_height_m(self) -> float | None:
        """Floor-to-ceiling distance along up in metres, or None."""
        if self.floor_plane is None or self.ceiling_plane is None:
            return None
        return float(self.floor_plane[3] + self.ceiling_plane[3])

    def height_m(self, points: ArrayLike) -> np.ndarray:
        """Signed height of points above the floor (or, without a floor, above the camera).

        Parameters
        ----------
        points : (..., 3) float
            Camera-frame points in metres.

        Returns
        -------
        (...) float32
        """
        points = np.asarray(points, dtype=np.float32)
        if self.floor_plane is not None:
            n, d = self.floor_plane[:3].astype(np.float32), np.float32(self.floor_plane[3])
            return points @ n + d
        return points @ self.up.astype(np.float32)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (angles in degrees, lengths in metres)."""
        def plane(p: np.ndarray | None) -> list[float] | None:
            return None if p is None else [float(v) for v in p]
        tilt = float(np.degrees(np.arccos(np.clip(-self.up[1], -1.0, 1.0))))
        return {"up": [float(v) for v in self.up], "ok": bool(self.ok), "method": self.method,
                "confidence": float(self.confidence), "message": self.message,
                "camera_tilt_from_vertical_deg": tilt,
                "floor_plane": plane(self.floor_plane), "ceiling_plane": plane(self.ceiling_plane),
                "camera_height_m": self.camera_height_m, "room_height_m": self.room_height_m,
                "n_horizontal": int(self.n_horizontal), "n_vertical": int(self.n_vertical),
                "floor_inliers": int(self.floor_inliers),
                "ceiling_inliers": int(self.ceiling_inliers), **self.extra}


def _unit(v, name):
    v = np.asarray(v, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise InputError(f"{name} is {v.tolist()}; expected a non-zero 3-vector")
    return v / np.linalg.norm(v)


def _sample(points, normals, valid, max_samples):
    idx = np.flatnonzero(valid.ravel())
    if idx.size > max_samples:
        idx = idx[np.linspace(0, idx.size - 1, max_samples).astype(np.int64)]
    return (np.take(points.reshape(-1, 3), idx, axis=0).astype(np.float64),
            np.take(normals.reshape(-1, 3), idx, axis=0).astype(np.float64))


def far_outliers(points: np.ndarray, valid: np.ndarray, factor: float = 3.0,
                 percentile: float = 90.0) -> np.ndarray:
    """Points far beyond the bulk of a frame: range above ``factor`` times its
    ``percentile``-th percentile.

    Invalid-depth sentinels that pass as depths (65535 in a 0.1 mm file is 6.5 m, in a
    file read with a large ``depth_max_m`` 65 m) are such points. They must not vote on
    where the floor is: a few percent of them below the floor would make the real floor
    look like a table top with points beneath it.

    Parameters
    ----------
    points : (..., 3) float, metres
    valid : (...) bool
    factor, percentile : float

    Returns
    -------
    (...) bool
        True for valid points that are far outliers.
    """
    r = norms(np.asarray(points, np.float32))
    valid = np.asarray(valid, bool)
    if not valid.any():
        return np.zeros(valid.shape, bool)
    limit = factor * float(np.percentile(r[valid], percentile))
    return valid & (r > limit)


def up_from_normals(normals: np.ndarray, prior: ArrayLike, prior_weight: float = 1e-3,
                    tolerances_deg: Sequence[float] = _TOLERANCES_DEG,
                    ) -> tuple[np.ndarray, dict[str, Any]]:
    """Up from normals alone: parallel to horizontal surfaces, perpendicular to vertical ones.

    Parameters
    ----------
    normals : (N, 3) float
        Unit normals.
    prior : (3,) float
        Start and tie-breaker; also fixes the sign.
    prior_weight : float
        Weight of the prior as a share of the normals used (it enters as one more
        "parallel" normal of that weight).
    tolerances_deg : sequence of float
        Schedule of the parallel / perpendicular tolerance.

    Returns
    -------
    up : (3,) float64
    info : dict
        ``n_par``, ``n_perp`` at the last tolerance and ``gap``: the eigenvalue gap of the
        last step without the prior, per normal used (0 when up is unconstrained).
    """
    g = _unit(prior, "prior")
    p = g.copy()
    info = {"n_par": 0, "n_perp": 0, "gap": 0.0}
    for tol in tolerances_deg:
        c = normals @ g
        par = np.abs(c) > np.cos(np.radians(tol))
        perp = np.abs(c) < np.sin(np.radians(tol))
        n_used = int(par.sum() + perp.sum())
        if n_used == 0:
            break
        # sum over parallel n n^T minus over perpendicular ones, as one weighted product
        # (no copies of the two subsets: 60 000 normals, 8 tolerances)
        wgt = par.astype(np.float64) - perp
        m = (normals * wgt[:, None]).T @ normals
        vals = np.linalg.eigvalsh(m)
        m_prior = m + prior_weight * n_used * np.outer(p, p)
        w, v = np.linalg.eigh(m_prior)
        new = v[:, -1]
        if new @ g < 0:
            new = -new
        g = new / np.linalg.norm(new)
        info = {"n_par": int(par.sum()), "n_perp": int(perp.sum()),
                "gap": float((vals[-1] - vals[-2]) / n_used)}
    if g @ p < 0:
        g = -g
    return g, info


def _peaks(values, weights, bin_m, min_weight):
    """Peaks of a weighted 1-D histogram (smoothed over 3 bins), as (centre, weight) pairs."""
    if values.size == 0:
        return []
    lo = values.min() - 2 * bin_m
    n_bins = int((values.max() - lo) / bin_m) + 3
    hist = np.bincount(((values - lo) / bin_m).astype(np.int64), weights=weights,
                       minlength=n_bins).astype(np.float64)
    smooth = np.convolve(hist, [1.0, 1.0, 1.0], mode="same")
    left = np.concatenate([[-1.0], smooth[:-1]])
    right = np.concatenate([smooth[1:], [-1.0]])
    peaks = np.flatnonzero((smooth >= left) & (smooth > right) & (smooth >= min_weight))
    return [(lo + (i + 0.5) * bin_m, float(smooth[i])) for i in peaks]


def _horizontal_plane(points, normals, up, side, min_points, band_m, clearance_fraction,
                      seed):
    """The floor (side=-1) or ceiling (side=+1) plane, or (None, 0, reason)."""
    h = points @ up
    c = normals @ up
    facing = (c < -np.cos(np.radians(12.0))) if side > 0 else (c > np.cos(np.radians(12.0)))
    cand = facing & (side * h > 0.2)
    if cand.sum() < min_points:
        return None, 0, f"{int(cand.sum())} candidate points"
    # Lowest (floor) or highest (ceiling) supported height peak.
    peaks = _peaks(side * h[cand], None, 0.02, min_points / 3.0)
    if not peaks:
        return None, 0, "no supported height peak"
    level, _ = max(peaks, key=lambda pk: pk[0])
    level *= side
    beyond = float((side * (h - level) > max(band_m, 0.1)).mean())
    if beyond > clearance_fraction:
        return None, 0, f"{100 * beyond:.1f}% of the points lie beyond the lowest plane"
    near = cand & (np.abs(h - level) < band_m)
    if near.sum() < min_points:
        return None, 0, f"{int(near.sum())} points on the plane"
    plane, inliers, _ = fit_plane(masked_rows(points, near), 0.02, 300, seed)
    n = plane[:3]
    # Orient into the room: up for the floor, down for the ceiling.
    if n @ up * side > 0:
        plane = -plane
    if angle_deg(plane[:3], -side * up) > 10.0:
        return None, 0, "the plane fit is tilted more than 10 degrees"
    return plane, int(inliers.sum()), "ok"


def estimate_gravity(cloud: OrganizedCloud | Features,
                     prior: ArrayLike | GravityEstimate | None = None,
                     prior_weight: float = 0.1, max_change_deg: float = 30.0,
                     min_plane_fraction: float = 0.002, floor_weight: float = 1.0,
                     ceiling_weight: float = 0.5, max_samples: int = _MAX_SAMPLES,
                     seed: int = 0) -> GravityEstimate:
    """Estimate the up direction and the floor and ceiling planes of one frame.

    Parameters
    ----------
    cloud : pcseg.cloud.organized.OrganizedCloud or pcseg.crf.features.Features
        Camera-frame points, unit normals facing the camera, and the valid mask.
    prior : (3,) float or GravityEstimate, optional
        Up of the previous frame of a sequence: the start of the iteration, the sign, and
        a pull of weight ``prior_weight`` that keeps the estimate stable. Default: the
        camera's -y axis, used only to start and to break ties.
    prior_weight : float
        Weight of an explicit prior as a share of the normals used.
    max_change_deg : float
        With an explicit prior, an estimate farther than this from it is rejected and
        the prior kept (``ok`` False).
    min_plane_fraction : float
        Smallest floor or ceiling, as a share of the sampled valid pixels.
    floor_weight, ceiling_weight : float
        The final up is the weighted mean of the up from all normals (weight 1), the
        floor plane's normal and the ceiling plane's reversed normal, where found. Real
        depth is slightly warped, so that walls and floor are rarely at exactly 90
        degrees; the floor's own plane is the better reference for heights.
    max_samples : int
        Normals used at most (an even subsample).
    seed : int
        Seed of the RANSAC plane fits.

    Returns
    -------
    GravityEstimate
    """
    points, normals, valid = cloud_arrays(cloud)
    if isinstance(prior, GravityEstimate):
        prior = prior.up
    explicit = prior is not None
    p = _unit(prior, "gravity prior") if explicit else CAMERA_UP.copy()
    if not (np.isfinite(prior_weight) and prior_weight >= 0):
        raise InputError(f"prior_weight is {prior_weight}; expected a number >= 0")
    far = far_outliers(points, valid)
    if far.any():
        log.debug("gravity: %d far outlier points left out", int(far.sum()))
    pts, nrm = _sample(points, normals, valid & ~far, max_samples)
    n_total = len(nrm)
    if n_total < 50:
        msg = f"only {n_total} valid normals; up assumed " + (
            "from the prior" if explicit else "along the camera's -y axis")
        log.warning("gravity: %s", msg)
        return GravityEstimate(p, method="prior only" if explicit else "camera axis",
                               ok=False, message=msg)
    up, info = up_from_normals(nrm, p, prior_weight if explicit else 1e-3)
    min_points = max(30, int(min_plane_fraction * n_total))
    floor, n_floor, floor_why = _horizontal_plane(pts, nrm, up, -1, min_points, 0.08, 0.02, seed)
    ceiling, n_ceil, ceil_why = _horizontal_plane(pts, nrm, up, +1, min_points, 0.08, 0.02, seed)
    extra = {"normals_up": [float(v) for v in up]}
    blend = up.copy()
    if floor is not None:
        extra["floor_to_normals_up_deg"] = angle_deg(floor[:3], up)
        blend += floor_weight * floor[:3]
    if ceiling is not None:
        extra["ceiling_to_normals_up_deg"] = angle_deg(-ceiling[:3], up)
        blend -= ceiling_weight * ceiling[:3]
    up = blend / np.linalg.norm(blend)

    c = nrm @ up
    n_par = int((np.abs(c) > np.cos(np.radians(10.0))).sum())
    n_perp = int((np.abs(c) < np.sin(np.radians(10.0))).sum())
    aligned = (n_par + n_perp) / n_total
    # Do the vertical normals span more than one direction?  (Spread of their horizontal
    # components: 0 for one wall direction, about 0.5 for walls at right angles.)
    vert = nrm[np.abs(c) < np.sin(np.radians(10.0))]
    spread = 0.0
    if len(vert) >= 10:
        hv = vert - np.outer(vert @ up, up)
        spread = float(np.linalg.eigvalsh(hv.T @ hv / len(hv))[-2])
    evidence = []
    if floor is not None:
        evidence.append("floor")
    if ceiling is not None:
        evidence.append("ceiling")
    if floor is None and ceiling is None and n_par >= min_points:
        evidence.append("horizontal")
    if n_perp >= min_points:
        evidence.append("walls")
    constrained = n_par >= min_points or (n_perp >= min_points and spread > 0.05)
    confidence = aligned * (1.0 if n_par >= min_points else min(1.0, spread / 0.15))
    ok = constrained and aligned > 0.2
    if explicit:
        evidence.append("prior")
    if not constrained:
        msg = ("walls of a single direction and no horizontal surface: the roll about the "
               "wall normal is not determined by the frame; up is the direction perpendicular "
               "to the walls closest to the " + ("prior" if explicit else "camera's -y axis")) \
            if n_perp >= min_points else "too few horizontal or vertical surfaces"
    elif aligned <= 0.2:
        msg = f"only {100 * aligned:.0f}% of the normals are horizontal or vertical"
    else:
        where = (f"floor {floor[3]:.2f} m below the camera" if floor is not None
                 else f"no floor visible ({floor_why})")
        msg = f"up from {' + '.join(evidence)}; {where}"
    if explicit and angle_deg(up, p) > max_change_deg:
        msg = (f"estimate {angle_deg(up, p):.1f} deg from the prior (more than "
               f"max_change_deg={max_change_deg}); keeping the prior")
        log.warning("gravity: %s", msg)
        return GravityEstimate(p, method="prior only", confidence=0.0, ok=False, message=msg,
                               n_horizontal=n_par, n_vertical=n_perp)
    est = GravityEstimate(up, floor, ceiling, "+".join(evidence) or "camera axis",
                          float(np.clip(confidence, 0.0, 1.0)), bool(ok), msg, n_par, n_perp,
                          n_floor, n_ceil, extra={**extra, "wall_spread": spread})
    (log.info if ok else log.warning)("gravity: up %s, %s", np.round(up, 3).tolist(), msg)
    return est
