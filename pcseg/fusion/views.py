"""Offscreen pictures of a labeled map (views.png): perspective, top and side, from one
renderer (:func:`render_map_views`, :func:`write_map_views`).

The map is in its own frame (z up). The perspective view looks from above one corner of
the map towards its centre; top looks down z; side looks along the map's y axis. Points
above the cameras' height by more than ``cutaway_m`` (the ceiling) are left out of the
perspective and top views so that the room can be seen from above.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pcseg.output.palette import label_palette
from pcseg.output.render import CloudRenderer, write_render

__all__ = ["MAP_VIEWS", "render_map_views", "write_map_views", "perspective_camera"]

MAP_VIEWS = ("perspective", "top", "side")


def perspective_camera(points: np.ndarray) -> np.ndarray:
    """(4, 4) camera-from-map transform of a camera above a corner looking at the centre.

    The camera frame is the renderer's: x right, y down, z forward.
    """
    p = np.asarray(points, np.float64)
    lo, hi = np.percentile(p, 2, axis=0), np.percentile(p, 98, axis=0)
    center = (lo + hi) / 2
    span = np.maximum(hi - lo, 0.5)
    eye = center + np.array([-0.9 * span[0], -0.9 * span[1], 0.5 * span[2] + 1.5])
    f = center - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= max(np.linalg.norm(r), 1e-12)
    d = np.cross(f, r)
    m = np.eye(4)
    m[:3, :3] = np.stack([r, d, f])
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def render_map_views(points: np.ndarray, colors: np.ndarray, camera_top_m: float,
                     cutaway_m: float = 0.3, width: int = 640, height: int = 480,
                     views: Sequence[str] = MAP_VIEWS) -> dict[str, np.ndarray]:
    """Render views of a map with one renderer.

    Parameters
    ----------
    points : (N, 3) float32, metres
        Map frame (z up).
    colors : (N, 3) uint8
    camera_top_m : float
        Height of the highest camera.
    cutaway_m : float
    width, height : int
    views : sequence of {"perspective", "top", "side"}

    Returns
    -------
    dict of str -> (height, width, 3) uint8

    Raises
    ------
    pcseg.output.render.RenderError
        When offscreen rendering is unavailable.
    """
    p = np.asarray(points, np.float32)
    c = np.asarray(colors, np.uint8)
    low = p[:, 2] <= camera_top_m + cutaway_m
    if low.sum() < 10:
        low = np.ones(len(p), bool)
    up = np.array([0.0, 0.0, 1.0])
    out = {}
    with CloudRenderer(width, height) as renderer:
        for view in views:
            if view == "perspective":
                m = perspective_camera(p[low])
                cam = (p[low].astype(np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
                out[view] = renderer.render(cam, c[low], "camera")
            elif view == "top":
                # Rotated so that the map's y axis points up in the picture, as in the plan.
                q = np.stack([p[low, 1], -p[low, 0], p[low, 2]], axis=1)
                out[view] = renderer.render(q, c[low], "top", up=up)
            else:
                out[view] = renderer.render(p, c, "side", up=up)
    return out


def write_map_views(path: str | Path, points: np.ndarray, labels: np.ndarray,
                    names: Sequence[str], camera_top_m: float, width: int = 640,
                    height: int = 480) -> np.ndarray:
    """Write views.png: the map coloured by label, three views side by side, a legend.

    Parameters
    ----------
    path : str or Path
    points : (N, 3) float32
        Map frame.
    labels : (N,) int32
    names : sequence of str
    camera_top_m : float
    width, height : int
        Of each view.

    Returns
    -------
    (H, W, 3) uint8
        The picture written.
    """
    palette = label_palette(max(len(names), 1))
    lab = np.asarray(labels)
    ok = lab >= 0
    colors = palette[np.clip(lab[ok], 0, len(palette) - 1)]
    images = render_map_views(np.asarray(points)[ok], colors, camera_top_m, width=width,
                              height=height)
    return write_render(path, images, (list(names), palette[:len(names)]))
