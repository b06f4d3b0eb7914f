"""Reading RGB-D input: one frame from its files, or a sequence in a dataset layout.

In data-flow order: :mod:`~pcseg.io.intrinsics` (:class:`Intrinsics`, the Open3D JSON
file), :mod:`~pcseg.io.images` (colour and depth files, stored depth samples to metres),
:mod:`~pcseg.io.frame` (:class:`Frame`, which accepts only float metres, and
:func:`load_frame`), and :mod:`~pcseg.io.layouts` (one module per dataset layout and the
registry :data:`FORMATS` behind :func:`open_sequence`). Everything read is validated once,
here; each problem raises :class:`pcseg.errors.InputError` naming the input and what was
expected.
"""

from __future__ import annotations

from pcseg.io.frame import MAX_DEPTH_M, Frame, check_frame, check_metres, load_frame
from pcseg.io.headers import DEFAULT_MAX_PIXELS, image_size, pixel_limit, set_max_pixels
from pcseg.io.images import (
                             COLOR_SUFFIXES,
                             DEPTH_SUFFIXES,
                             depth_to_metres,
                             read_color,
                             read_depth,
                             read_depth_raw,
                             swap_bytes,
)
from pcseg.io.intrinsics import Intrinsics, read_intrinsics
from pcseg.io.layouts import (
                             FORMATS,
                             FrameRef,
                             Layout,
                             Sequence,
                             associate_timestamps,
                             check_pose,
                             detect_format,
                             list_formats,
                             nyu_disparity_to_metres,
                             open_sequence,
                             quaternion_pose,
                             read_redwood_log,
                             sunrgbd_depth_mm,
)

__all__ = [
    # one frame
    "Intrinsics", "read_intrinsics",
    "COLOR_SUFFIXES", "DEPTH_SUFFIXES", "read_color", "read_depth_raw", "swap_bytes",
    "depth_to_metres", "read_depth",
    "DEFAULT_MAX_PIXELS", "image_size", "pixel_limit", "set_max_pixels",
    "MAX_DEPTH_M", "Frame", "check_frame", "check_metres", "load_frame",
    # sequences
    "FORMATS", "list_formats", "detect_format", "open_sequence", "Sequence", "FrameRef",
    "Layout", "associate_timestamps", "check_pose", "quaternion_pose", "read_redwood_log",
    "sunrgbd_depth_mm", "nyu_disparity_to_metres",
]
