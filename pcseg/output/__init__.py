"""What a labeled frame becomes on disk: pictures, labeled PLY clouds, offscreen renders.

The modules, in data-flow order: :mod:`~pcseg.output.checks` (shape and dtype checks of
the arrays given to the writers), :mod:`~pcseg.output.palette` (a label's colour and name)
-> :mod:`~pcseg.output.images` (16-bit label PNG, colour overlay with legend, sequence
timeline), :mod:`~pcseg.output.components` (connected regions of a label map) ->
:mod:`~pcseg.output.ply` (cloud.ply and one PLY per region), :mod:`~pcseg.output.render`
(offscreen pictures of the labeled cloud) -> :mod:`~pcseg.output.frame_files` (every file
of one labeled frame, summary.json last). Every file is written atomically through
:mod:`pcseg.atomic`.
"""

from __future__ import annotations

from pcseg.output.components import label_components
from pcseg.output.frame_files import (
    Pictures,
    frame_summary,
    read_prev_labels,
    save_frame,
    write_camera_render,
    write_label_files,
    write_pictures,
)
from pcseg.output.images import (
    IMAGE_SUFFIXES,
    labels_to_png_array,
    legend_panel,
    overlay_image,
    timeline_image,
    write_image,
    write_labels_png,
    write_overlay,
)
from pcseg.output.palette import INVALID_RGB, colorize, label_name, label_palette
from pcseg.output.ply import PLY_DTYPE, write_ply, write_region_plys
from pcseg.output.render import (
    VIEWS,
    CloudRenderer,
    RenderError,
    legend_strip,
    render_views,
    view_axes,
    write_render,
)

__all__ = [
    # palette
    "INVALID_RGB", "colorize", "label_name", "label_palette",
    # images
    "IMAGE_SUFFIXES", "labels_to_png_array", "legend_panel", "overlay_image", "timeline_image",
    "write_image", "write_labels_png", "write_overlay",
    # components, ply
    "label_components", "PLY_DTYPE", "write_ply", "write_region_plys",
    # render
    "VIEWS", "CloudRenderer", "RenderError", "legend_strip", "render_views", "view_axes",
    "write_render",
    # frame_files
    "Pictures", "frame_summary", "read_prev_labels", "save_frame", "write_camera_render",
    "write_label_files", "write_pictures",
]
