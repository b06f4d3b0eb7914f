"""One frame and one sequence end to end.

- :mod:`pcseg.pipeline.config`: :class:`LabelConfig`, the labeling's parameters.
- :mod:`pcseg.pipeline.frame`: frame -> organized cloud -> features -> energy terms ->
  multi-scale solve -> :class:`FrameResult` (:func:`label_frame`).
- :mod:`pcseg.pipeline.sequence`: frames in order, each tied to the previous frame's
  labels, the class models carried along (:func:`label_sequence`).
- :mod:`pcseg.pipeline.modes`: the label modes (segments, or structure: gravity and the
  structure model before the solve).
- :mod:`pcseg.pipeline.options` and :mod:`pcseg.pipeline.jobs`: the declared options of
  ``pcseg label`` / ``pcseg sequence`` and the jobs that run them from an options mapping
  (imported on their own: they are what the commands and batch items call).
"""

from pcseg.pipeline.config import LabelConfig
from pcseg.pipeline.frame import (
    FrameInputs,
    FrameResult,
    LabelModel,
    build_terms,
    frame_inputs,
    label_frame,
)
from pcseg.pipeline.sequence import FrameStep, label_sequence, summarize_flicker

__all__ = ["LabelConfig", "FrameInputs", "FrameResult", "LabelModel", "build_terms",
           "frame_inputs", "label_frame", "FrameStep", "label_sequence", "summarize_flicker"]
