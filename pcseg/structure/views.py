"""Inspection views of a structure labeling: camera, top (plan section) and side.

:func:`cutaway_mask` keeps the points each view should show (no ceiling from above, no
near wall from the side); :func:`render_structure_views` renders the three views in label
colours with one :class:`pcseg.output.render.CloudRenderer`; :func:`write_views` puts them
side by side with a legend strip (views.png) and writes the camera view alone
(render.png).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pcseg.cloud.gravity import GravityEstimate
from pcseg.cloud.vectors import masked_rows
from pcseg.errors import InputError, check_choice
from pcseg.output import render
from pcseg.output.palette import label_palette

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.io import Intrinsics
    from pcseg.output.render import CloudRenderer


def cutaway_mask(labels: np.ndarray, names: Sequence[str], cloud: OrganizedCloud, view: str,
                 gravity: GravityEstimate, max_angle_deg: float = 45.0) -> np.ndarray:
    """Points left in a cutaway ``top`` or ``side`` view, so that the room can be seen.

    ``top`` is a plan section: only points below the camera (below the eye-level cut of
    an architectural floor plan) are kept, and no ceiling. ``side`` drops the ceiling
    and wall labels whose mean normal is within ``max_angle_deg`` of the viewing
    direction (the near wall, whose back faces the viewer).

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
    cloud : pcseg.cloud.organized.OrganizedCloud
    view : {"top", "side"}
    gravity : pcseg.cloud.gravity.GravityEstimate
    max_angle_deg : float

    Returns
    -------
    (H, W) bool
    """
    check_choice("cutaway view", view, ("top", "side"))
    labels = np.asarray(labels)
    keep = cloud.valid & (labels >= 0)
    up = np.asarray(gravity.up, np.float32)
    if view == "top":
        keep &= cloud.points @ up < 0
        for k, name in enumerate(names):
            if name == "ceiling":
                keep &= labels != k
        return keep
    forward, _ = render.view_axes(view, gravity.up)
    cos = np.cos(np.radians(max_angle_deg))
    for k, name in enumerate(names):
        if name != "ceiling" and not str(name).startswith("wall"):
            continue
        sel = keep & (labels == k)
        if not sel.any():
            continue
        mean = masked_rows(cloud.normals, sel).astype(np.float64).mean(axis=0)
        if np.linalg.norm(mean) > 1e-6 and mean @ forward / np.linalg.norm(mean) > cos:
            keep &= ~sel
    return keep


def render_structure_views(labels: np.ndarray, names: Sequence[str], cloud: OrganizedCloud,
                           gravity: GravityEstimate, intrinsics: Intrinsics | None = None,
                           size: tuple[int, int] = (640, 480),
                           renderer: CloudRenderer | None = None) -> dict[str, np.ndarray]:
    """Camera, top and side views of the labeled cloud in label colours, one renderer.

    Parameters
    ----------
    labels : (H, W) int
        Label indices, -1 where invalid.
    names : sequence of str
    cloud : pcseg.cloud.organized.OrganizedCloud
    gravity : pcseg.cloud.gravity.GravityEstimate
    intrinsics : pcseg.io.Intrinsics, optional
        Of the frame, so that the camera view lines up with the photo.
    size : (int, int)
        Width and height of each view.
    renderer : pcseg.output.render.CloudRenderer, optional
        Reused if given (its size wins); otherwise one is created and closed here.

    Returns
    -------
    dict of str to (h, w, 3) uint8
        ``camera``; ``top``: looking down the gravity axis at the points below the
        camera (a plan section); ``side``: from the camera's right, near walls cut away
        (see :func:`cutaway_mask`).

    Raises
    ------
    InputError
        No labeled point.
    pcseg.output.render.RenderError
        No offscreen rendering here.
    """
    labels = np.asarray(labels)
    valid = cloud.valid & (labels >= 0)
    if not valid.any():
        raise InputError("no labeled point to render")
    palette = label_palette(len(names))
    own = renderer is None
    renderer = renderer or render.CloudRenderer(*size)
    try:
        images = {}
        for view in ("camera", "top", "side"):
            keep = valid if view == "camera" else cutaway_mask(labels, names, cloud, view,
                                                               gravity)
            if not keep.any():
                keep = valid
            images[view] = renderer.render(cloud.points[keep], palette[labels[keep]], view,
                                           intrinsics=intrinsics if view == "camera" else None,
                                           up=gravity.up)
        return images
    finally:
        if own:
            renderer.close()


def write_views(path: str | Path, labels: np.ndarray, names: Sequence[str],
                cloud: OrganizedCloud, gravity: GravityEstimate,
                intrinsics: Intrinsics | None = None, size: tuple[int, int] = (640, 480),
                renderer: CloudRenderer | None = None,
                camera_path: str | Path | None = None) -> np.ndarray:
    """views.png: :func:`render_structure_views` side by side with a legend strip, atomically.

    Parameters
    ----------
    path : str or Path
    labels, names, cloud, gravity, intrinsics, size, renderer
        As for :func:`render_structure_views`.
    camera_path : str or Path, optional
        Also write the camera view alone, with the legend (``render.png``).

    Returns
    -------
    (H, W, 3) uint8
        The picture written.
    """
    images = render_structure_views(labels, names, cloud, gravity, intrinsics, size, renderer)
    labels = np.asarray(labels)
    counts = np.bincount(labels[labels >= 0], minlength=len(names))
    total = max(int(counts.sum()), 1)
    texts = [f"{n} {100.0 * c / total:.1f}%" for n, c in zip(names, counts)]
    palette = label_palette(len(names))
    if camera_path is not None:
        render.write_render(camera_path, {"camera": images["camera"]}, legend=(names, palette))
    return render.write_render(path, images, legend=(texts, palette))
