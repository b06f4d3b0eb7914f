"""The label modes: segments (unsupervised, or a trained model's classes) or structure.

In structure mode the frame's gravity is estimated and a
:class:`pcseg.structure.StructureModel` (floor, ceiling, one label per wall direction,
other) is built from the frame's own features before
:func:`pcseg.pipeline.label_frame` solves (:func:`mode_model`); in a sequence the first
frame's model is built so and then tracked from frame to frame by the camera motion,
refitted only when it stops explaining a frame (:func:`structure_model_maker`,
:mod:`pcseg.structure.tracking`), and its later frames are solved at
:data:`STRUCTURE_WARM_LEVELS` pyramid level(s) unless ``warm_levels`` is given
(:func:`sequence_config`). ``pcseg.label``, the
``pcseg label`` / ``pcseg sequence`` jobs and batch items all go through here.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

from pcseg.pipeline.config import LabelConfig
from pcseg.pipeline.frame import FrameInputs, LabelModel, frame_inputs

if TYPE_CHECKING:
    from pcseg.cloud.gravity import GravityEstimate
    from pcseg.io import Frame

__all__ = ["ModeModel", "STRUCTURE_WARM_LEVELS", "mode_model", "sequence_config",
           "structure_model_maker", "with_structure_prior"]

#: Pyramid levels of a structure-mode sequence frame that has the previous frame's labels,
#: when ``warm_levels`` is not given (issue 14). The tracked structure model and the
#: inter-frame cliques carry those frames: one level instead of three changed 0.07 % of
#: the later frames' classes on synthetic validation rooms 8-23 (40 frames each, strict
#: accuracy 99.437 -> 99.421 %). Segments mode keeps ``levels`` (the paper's).
STRUCTURE_WARM_LEVELS = 1


class ModeModel(NamedTuple):
    """The label model of one frame in a label mode, and what was computed for it."""

    model: LabelModel | None
    gravity: GravityEstimate | None
    inputs: FrameInputs
    timings_ms: dict[str, float]

    def n_labels(self, config: LabelConfig) -> int:
        """Labels the solve will use (the model's, or ``config.segments`` for k-means)."""
        return self.model.n_labels if self.model is not None else config.segments


def mode_model(frame: Frame, config: LabelConfig, labels: str = "segments",
               model: LabelModel | None = None, max_walls: int = 4) -> ModeModel:
    """The cloud, features and label model of a frame in a label mode, before solving.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : LabelConfig
    labels : {"segments", "structure"}
        Checked by the caller (:func:`pcseg.pipeline.options.check_labels_options`).
    model : LabelModel, optional
        A trained model (segments mode); None for k-means segments. In structure mode, a
        forest trained as a structure prior (:func:`with_structure_prior`), or None.
    max_walls : int
        Most wall directions in structure mode.

    Returns
    -------
    ModeModel
        Pass ``model`` and ``inputs`` on to :func:`pcseg.pipeline.label_frame`; in
        structure mode ``gravity`` is set and ``timings_ms`` holds
        ``"gravity+structure model"``.
    """
    inputs = frame_inputs(frame, config)
    gravity = None
    ms = {}
    if labels == "structure":
        from pcseg.structure import prepare_structure
        t0 = time.perf_counter()
        prior = model
        model, gravity = prepare_structure(frame, config, max_walls=max_walls, inputs=inputs)
        if prior is not None:
            model = with_structure_prior(model, prior)
        ms["gravity+structure model"] = (time.perf_counter() - t0) * 1e3
    return ModeModel(model, gravity, inputs, ms)


def sequence_config(config: LabelConfig, labels: str) -> LabelConfig:
    """The configuration a sequence is labeled with in a label mode.

    Parameters
    ----------
    config : LabelConfig
        From the options; ``warm_levels`` None when the user gave none.
    labels : {"segments", "structure"}

    Returns
    -------
    LabelConfig
        ``config`` itself, except in structure mode without ``warm_levels``: a copy with
        ``warm_levels`` = :data:`STRUCTURE_WARM_LEVELS` (so that summaries record the
        value used). An explicit ``warm_levels`` always wins.
    """
    if labels != "structure" or config.warm_levels is not None:
        return config
    return dataclasses.replace(config, warm_levels=STRUCTURE_WARM_LEVELS)


def with_structure_prior(model: LabelModel, prior: object) -> LabelModel:
    """The structure model with a trained forest's prior added to its unaries.

    Parameters
    ----------
    model : pcseg.structure.StructureModel
    prior : pcseg.crf.forest.ForestModel
        Trained as a structure prior (``pcseg train --structure-prior W``): its
        ``structure_prior_weight`` is the weight of its ``-log p`` terms.

    Returns
    -------
    pcseg.crf.forest.ForestPrior

    Raises
    ------
    InputError
        Any other model.
    """
    from pcseg.crf.forest import ForestModel, ForestPrior
    from pcseg.errors import InputError
    if not isinstance(prior, ForestModel) or prior.structure_prior_weight is None:
        what = (f"a forest of {prior.extra.get('label_kind', '?')} classes without a "
                "structure_prior_weight" if isinstance(prior, ForestModel)
                else f"a {type(prior).__name__}")
        raise InputError(f"--labels structure takes a --model only as a structure prior (a "
                         f"forest from pcseg train --structure-prior W); this model is {what}")
    return ForestPrior(model, prior)


def structure_model_maker(config: LabelConfig, max_walls: int, track: bool = True,
                          prior: object = None, max_turn_deg: float = 10.0
                          ) -> Callable[[Frame, FrameInputs], LabelModel]:
    """``make_model`` for :func:`pcseg.pipeline.label_sequence`: the structure model of the
    first frame's gravity.

    Parameters
    ----------
    config : LabelConfig
    max_walls : int
    track : bool
        Carry gravity and the planes by the camera motion from frame to frame, refitted
        only when they stop explaining a frame
        (:class:`pcseg.structure.tracking.TrackedStructureModel`); False: found again in
        every frame (:meth:`pcseg.structure.StructureModel.for_frame`).
    prior : optional
        A structure prior (:func:`with_structure_prior`).
    max_turn_deg : float, degrees
        With ``track``: refit once the camera has turned by more than this since the last
        refit (:class:`pcseg.structure.tracking.TrackedStructureModel`; ``math.inf``: only
        when the model stops explaining the frame, and every 30 frames).

    Returns
    -------
    make_model : callable
        ``make_model(frame, inputs) -> StructureModel``.
    """
    from pcseg.structure import prepare_structure
    from pcseg.structure.tracking import tracked

    def make_model(frame: Frame, inputs: FrameInputs) -> LabelModel:
        model = prepare_structure(frame, config, max_walls=max_walls, inputs=inputs)[0]
        model = tracked(model, inputs.features, max_turn_deg=max_turn_deg) if track else model
        return model if prior is None else with_structure_prior(model, prior)

    return make_model
