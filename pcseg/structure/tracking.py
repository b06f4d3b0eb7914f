"""Structure carried through a sequence by the camera motion instead of found again.

Gravity, the floor and ceiling planes and the wall planes are fixed in the room, so from
one frame to the next they move only by the camera motion (from the poses or odometry):
:func:`moved_gravity` and :func:`moved_wall` carry them. :class:`TrackedStructureModel`
is a :class:`pcseg.structure.StructureModel` that, at each new frame
(:meth:`TrackedStructureModel.track`), moves its geometry by the motion and checks that it
still explains the frame: the mean over valid pixels of the least geometric cost
(:func:`explained_cost`, computed on a regular sample of the pixels only,
:func:`sampled_cost`) must not grow by more than ``max_cost_growth`` over its value
at the last refit. Otherwise (and when the motion failed, every ``max_age`` frames, and
once the camera has turned by more than ``max_turn_deg`` since the last refit in frames of
at least ``min_turn_step_deg`` each, so that surfaces coming into view are picked up) it is
refitted as
:meth:`pcseg.structure.StructureModel.for_frame` does: gravity with the tracked up as the
prior, the walls found and matched. Label indices are kept either way.

Why the turn: a wall that comes into view is ``other`` to the tracked geometry (it has no
plane yet), and where the last refit saw mostly furniture, which is ``other`` by geometry
too, the mean cost hardly moves, so only ``max_age`` would pick the wall up: 30 frames, 10 s
of a 3 fps capture. On the synthetic validation sequences (rooms 8-23, 40 frames at 3 fps,
about 8 degrees of turn a frame, 4 walls), the mean per-frame strict accuracy is 0.947
without the turn test, 0.968 at 30 degrees, 0.969 at 20, 0.984 at 10 and 0.975 when every
frame is refitted. At 30 fps (rooms 8-15, 120 frames, 8 walls) counting every frame's turn
refitted 56 -> 75 times for 0.9902 -> 0.9896, so frames under ``min_turn_step_deg`` do
not count: the same refits and labels as without the test there; at 10 fps (60 frames)
0.9892 -> 0.9899.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.structure.model import StructureModel, geometric_unaries
from pcseg.structure.walls import Wall

if TYPE_CHECKING:
    from pcseg.crf.features import Features
    from pcseg.temporal import Motion

__all__ = ["moved_plane", "moved_gravity", "moved_wall", "rotation_deg", "explained_cost",
           "sampled_cost", "TrackedStructureModel", "tracked"]

log = logging.getLogger(__name__)


def moved_plane(plane: np.ndarray, transform: np.ndarray) -> np.ndarray:
    """A plane ``(n, d)`` (``n . p + d = 0``) in the coordinates of ``transform``'s target.

    Parameters
    ----------
    plane : (4,) float
    transform : (4, 4) float
        Rigid map of points, ``p' = R p + t``.

    Returns
    -------
    (4,) float64
        ``(R n, d - (R n) . t)``.
    """
    rot, t = np.asarray(transform, np.float64)[:3, :3], np.asarray(transform, np.float64)[:3, 3]
    n = rot @ np.asarray(plane[:3], np.float64)
    return np.concatenate([n, [float(plane[3]) - float(n @ t)]])


def moved_gravity(gravity: GravityEstimate, transform: np.ndarray) -> GravityEstimate:
    """``gravity`` (up, floor and ceiling planes) carried by a camera motion.

    Parameters
    ----------
    gravity : GravityEstimate
        Of the previous frame.
    transform : (4, 4) float
        Previous-camera to current-camera coordinates
        (:attr:`pcseg.temporal.Motion.transform`).

    Returns
    -------
    GravityEstimate
        ``method`` and ``message`` say it was tracked; the counts are the previous ones.
    """
    rot = np.asarray(transform, np.float64)[:3, :3]
    up = rot @ np.asarray(gravity.up, np.float64)
    up /= max(np.linalg.norm(up), 1e-12)
    floor = None if gravity.floor_plane is None else moved_plane(gravity.floor_plane, transform)
    ceiling = None if gravity.ceiling_plane is None else \
        moved_plane(gravity.ceiling_plane, transform)
    method = gravity.method if gravity.method.endswith("(tracked)") else \
        f"{gravity.method} (tracked)"
    return replace(gravity, up=up, floor_plane=floor, ceiling_plane=ceiling, method=method,
                   message="tracked from the previous frame by the camera motion",
                   extra=dict(gravity.extra))


def moved_wall(wall: Wall, transform: np.ndarray) -> Wall:
    """A wall direction and its planes carried by a camera motion (as :func:`moved_gravity`)."""
    rot = np.asarray(transform, np.float64)[:3, :3]
    planes = np.array([moved_plane(p, transform) for p in wall.planes]).reshape(-1, 4)
    return Wall(wall.name, rot @ np.asarray(wall.direction, np.float64), planes, wall.area_m2)


def rotation_deg(transform: np.ndarray) -> float:
    """The angle of a rigid motion's rotation.

    Parameters
    ----------
    transform : (4, 4) float
        ``p' = R p + t``.

    Returns
    -------
    float, degrees
        In [0, 180]: ``arccos((trace(R) - 1) / 2)``.
    """
    rot = np.asarray(transform, np.float64)[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))))


def explained_cost(geometric: np.ndarray, valid: np.ndarray, step_px: int = 4) -> float:
    """How well a structure geometry explains a frame: the mean least cost of its pixels.

    Parameters
    ----------
    geometric : (H, W, K) float32
        :func:`pcseg.structure.geometric_unaries` of the frame.
    valid : (H, W) bool
    step_px : int
        Every ``step_px``-th pixel of every ``step_px``-th row: the mean of a regular
        sample is as good a check and costs 1 / step_px^2 of the whole frame's.

    Returns
    -------
    float
        Mean over the sampled valid pixels of ``min_k G(s, k)`` (0 without any).
    """
    g, v = geometric[::step_px, ::step_px], valid[::step_px, ::step_px]
    n = int(np.count_nonzero(v))
    if n == 0:
        return 0.0
    # The least cost label by label (numpy's min over a short last axis is slow per
    # pixel: 0.8 ms of the 1.3 ms a tracked frame's check took).
    least = g[..., 0].copy()
    for k in range(1, g.shape[2]):
        np.minimum(least, g[..., k], out=least)
    return float(least[v].sum(dtype=np.float64) / n)


class _Sample(NamedTuple):
    """Points, normals and valid mask of a regular sample of a frame's pixels."""

    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray


def sampled_cost(features: Features, gravity: GravityEstimate, walls: list[Wall],
                 params, step_px: int = 4) -> float:
    """:func:`explained_cost` of a geometry, computed on the sampled pixels alone.

    The geometric costs are per pixel, so those of every ``step_px``-th pixel of every
    ``step_px``-th row are the same whether the whole frame is computed or only them;
    this costs 1 / step_px^2 of the frame's.

    Parameters
    ----------
    features : pcseg.crf.features.Features
    gravity : GravityEstimate
    walls : list of Wall
    params : pcseg.structure.params.StructureParams
    step_px : int

    Returns
    -------
    float
        ``explained_cost(geometric_unaries(features, ...), features.valid, step_px)``.
    """
    sample = _Sample(*(np.ascontiguousarray(a[::step_px, ::step_px])
                       for a in (features.points, features.normals, features.valid)))
    geom = geometric_unaries(sample, gravity, walls, params)
    return explained_cost(geom, sample.valid, step_px=1)


@dataclass
class TrackedStructureModel(StructureModel):
    """A :class:`pcseg.structure.StructureModel` that follows the camera through a sequence.

    Attributes
    ----------
    reference_cost : float
        :func:`explained_cost` of the frame it was last refitted on.
    age : int
        Frames tracked since that refit.
    max_cost_growth : float
        Refit when :func:`explained_cost` exceeds ``reference_cost * (1 + growth)``.
    max_age : int
        Refit at least every this many frames.
    refits : int
        Refits so far (the first frame's fit not counted).
    max_turn_deg : float, degrees
        Refit once the camera's rotations since the last refit add up to more than this.
    turned_deg : float, degrees
        Those rotations so far (each motion's rotation angle, summed).
    min_turn_step_deg : float, degrees
        A frame's rotation counts towards ``turned_deg`` only from this angle on: a dense
        capture (7-Scenes and Redwood at 30 fps: 0.3 and 0.7 degrees a frame in the
        median, at most 1.6) sees a wall come into view over many frames, where refitting
        on the turn changed nothing but the time.
    """

    reference_cost: float = 0.0
    age: int = 0
    max_cost_growth: float = 0.15
    max_age: int = 30
    refits: int = 0
    max_turn_deg: float = 10.0
    turned_deg: float = 0.0
    min_turn_step_deg: float = 2.0

    def track(self, features: Features, motion: Motion | None = None) -> TrackedStructureModel:
        """This model in the next frame: moved by ``motion``, refitted when it must be.

        Parameters
        ----------
        features : pcseg.crf.features.Features
            Of the new frame.
        motion : pcseg.temporal.Motion, optional
            From the previous frame; None or failed: refitted.

        Returns
        -------
        TrackedStructureModel
            Moved, its geometric costs computed only on the check's sample of pixels
            (``label_frame``'s unaries compute the frame's in the same pass as the
            colour's); or refitted, with the frame's geometric costs cached.
        """
        moved = motion is not None and motion.ok
        turn = rotation_deg(motion.transform) if moved else 0.0
        turn = turn if turn >= self.min_turn_step_deg else 0.0
        if moved and self.age < self.max_age and self.turned_deg + turn <= self.max_turn_deg:
            gravity = moved_gravity(self.gravity, motion.transform)
            walls = [moved_wall(w, motion.transform) for w in self.walls]
            cost = sampled_cost(features, gravity, walls, self.params)
            if cost <= self.reference_cost * (1.0 + self.max_cost_growth):
                return replace(self, gravity=gravity, walls=walls, age=self.age + 1,
                               turned_deg=self.turned_deg + turn, _cache={})
            log.debug("structure no longer explains the frame (cost %.3f vs %.3f): refit",
                      cost, self.reference_cost)
        refitted = StructureModel.for_frame(self, features)
        return tracked(refitted, features, max_cost_growth=self.max_cost_growth,
                       max_age=self.max_age, refits=self.refits + 1,
                       max_turn_deg=self.max_turn_deg,
                       min_turn_step_deg=self.min_turn_step_deg)


def tracked(model: StructureModel, features: Features, max_cost_growth: float = 0.15,
            max_age: int = 30, refits: int = 0,
            max_turn_deg: float = 10.0,
            min_turn_step_deg: float = 2.0) -> TrackedStructureModel:
    """``model`` (fitted on ``features``) as a :class:`TrackedStructureModel`.

    Parameters
    ----------
    model : StructureModel
    features : pcseg.crf.features.Features
        The frame it was fitted on (its geometric unaries become the reference).
    max_cost_growth, max_age, refits, max_turn_deg, min_turn_step_deg
        See :class:`TrackedStructureModel`.

    Returns
    -------
    TrackedStructureModel
    """
    base = {f.name: getattr(model, f.name) for f in fields(StructureModel)}
    out = TrackedStructureModel(**base, max_cost_growth=max_cost_growth, max_age=max_age,
                                refits=refits, max_turn_deg=max_turn_deg,
                                min_turn_step_deg=min_turn_step_deg)
    geom = out.geometric_unaries(features)
    out.reference_cost = explained_cost(geom, features.valid)
    return out
