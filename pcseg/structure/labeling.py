"""Structure labeling of one frame: gravity, the structure model, then ``label_frame``.

:func:`prepare_structure` estimates gravity and builds the
:class:`pcseg.structure.model.StructureModel` of a frame; :func:`label_structure` passes it
to :func:`pcseg.pipeline.frame.label_frame`. In a sequence, the model of the previous frame
is carried on instead (:meth:`pcseg.structure.model.StructureModel.for_frame`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pcseg.cloud.gravity import GravityEstimate, estimate_gravity
from pcseg.pipeline.frame import frame_inputs, label_frame
from pcseg.structure.model import StructureModel, structure_model
from pcseg.structure.params import StructureParams

if TYPE_CHECKING:
    from pcseg.io import Frame
    from pcseg.pipeline.config import LabelConfig
    from pcseg.pipeline.frame import FrameInputs, FrameResult


def prepare_structure(frame: Frame, config: LabelConfig | None = None, max_walls: int = 4,
                      prior: np.ndarray | GravityEstimate | None = None,
                      params: StructureParams | None = None,
                      inputs: FrameInputs | None = None,
                      ) -> tuple[StructureModel, GravityEstimate]:
    """Gravity and the :class:`StructureModel` of one frame, ready for ``label_frame``.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : pcseg.pipeline.config.LabelConfig, optional
        Its cloud and feature parameters are used, so that the features match those
        ``label_frame`` computes.
    max_walls : int
    prior : (3,) float or pcseg.cloud.gravity.GravityEstimate, optional
        Up of the previous frame.
    params : pcseg.structure.params.StructureParams, optional
    inputs : pcseg.pipeline.frame.FrameInputs, optional
        ``pcseg.pipeline.frame.frame_inputs(frame, config)``, when already computed.

    Returns
    -------
    model : StructureModel
    gravity : pcseg.cloud.gravity.GravityEstimate
    """
    _, features, _ = inputs if inputs is not None else frame_inputs(frame, config)
    gravity = estimate_gravity(features, prior=prior)
    return structure_model(features, gravity, max_walls=max_walls, params=params), gravity


def label_structure(frame: Frame, config: LabelConfig | None = None, max_walls: int = 4,
                    prior: np.ndarray | GravityEstimate | None = None,
                    params: StructureParams | None = None,
                    ) -> tuple[FrameResult, GravityEstimate]:
    """Label one frame with floor / ceiling / other / walls.

    Estimates gravity, builds the :class:`StructureModel` and passes it to
    :func:`pcseg.pipeline.frame.label_frame`.

    Parameters
    ----------
    frame : pcseg.io.Frame
    config : pcseg.pipeline.config.LabelConfig, optional
        ``rounds`` solve / colour re-estimation rounds are run.
    max_walls : int
    prior : (3,) float or pcseg.cloud.gravity.GravityEstimate, optional
        Up of the previous frame.
    params : pcseg.structure.params.StructureParams, optional

    Returns
    -------
    result : pcseg.pipeline.frame.FrameResult
        ``result.model`` is the final StructureModel.
    gravity : pcseg.cloud.gravity.GravityEstimate
    """
    inputs = frame_inputs(frame, config)
    model, gravity = prepare_structure(frame, config, max_walls, prior, params, inputs)
    return label_frame(frame, config, model=model, inputs=inputs), gravity
