"""Pictures of a labeled point cloud, rendered offscreen on the CPU with Open3D.

Open3D's ``OffscreenRenderer`` runs headless through Mesa's software Vulkan driver
(lavapipe). A missing driver aborts the process instead of raising, so
:class:`CloudRenderer` first creates a tiny renderer in a child process and turns a failure
into :class:`RenderError`. One renderer is then created and reused for every view: creating
renderers repeatedly in one process is slow and can crash.

Views, in the camera frame of the captured image (x right, y down, z forward):

``camera``
    Perspective view from the capturing camera (eye at the origin, looking along +z,
    up = -y), with the frame's intrinsics when given so that it lines up with the photo.
``top``
    Orthographic view looking down the gravity axis; the camera's viewing direction
    points up in the picture.
``side``
    Orthographic view along the horizontal direction perpendicular to the camera's
    viewing direction, from the camera's right; near is left, far is right.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import os
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io import Intrinsics
from pcseg.output.checks import FLOAT, UINT8, check_array
from pcseg.output.images import legend_panel, write_image

log = logging.getLogger(__name__)

__all__ = ["BACKGROUND_RGB", "DEFAULT_UP", "MAX_POINTS", "SYSTEM_PACKAGES", "VIEWS",
           "CloudRenderer", "RenderError", "legend_strip", "render_views", "view_axes",
           "write_render"]

VIEWS = ("camera", "top", "side")
DEFAULT_UP = (0.0, -1.0, 0.0)
BACKGROUND_RGB = (255, 255, 255)
MAX_POINTS = 300_000
SYSTEM_PACKAGES = ("libegl1", "libgl1", "libvulkan1", "mesa-vulkan-drivers")

_PROBE = "from open3d.visualization import rendering; rendering.OffscreenRenderer(16, 16)"
_MARGIN = 1.05  # fraction of the cloud's extent the view shows
_ROBUST_PCT = (0.5, 99.5)  # fit the view to these percentiles, ignoring stray points


class RenderError(RuntimeError):
    """Offscreen rendering is unavailable or failed."""


def _unavailable(reason: str) -> RenderError:
    return RenderError(
        f"offscreen rendering is unavailable ({reason}); Open3D's OffscreenRenderer needs "
        f"the system packages {' '.join(SYSTEM_PACKAGES)} (Debian/Ubuntu: apt-get install "
        f"{' '.join(SYSTEM_PACKAGES)}, or `make syslibs`)")


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@contextlib.contextmanager
def _stdout_to_log(notes: list[str]):
    """Standard output (file descriptor 1) into ``notes`` and the DEBUG log meanwhile.

    Creating a renderer makes Filament and Open3D print about ten start-up notes (the GLFW
    fallback to headless, the Vulkan device, Filament's feature levels) on the process's
    standard output, where they mix with a command's own output (``pcseg batch``'s table)
    and defeat ``-q``. Only fd 1: the Python log and progress bars of other threads go to
    fd 2 and are left alone.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no standard output to redirect
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            # C stdio keeps its own buffer for fd 1; flush it into the file, not after.
            with contextlib.suppress(OSError, AttributeError, TypeError):
                ctypes.CDLL(None).fflush(None)
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            for line in tmp.read().decode(errors="replace").splitlines():
                if line.strip():
                    notes.append(_ANSI.sub("", line).strip())
                    log.debug("renderer: %s", notes[-1])


@functools.cache
def _probe_failure() -> str | None:
    """Why a renderer cannot be created in a child process, or None if it can."""
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                              timeout=120)
    except subprocess.TimeoutExpired:
        return "creating a renderer timed out after 120 s"
    if proc.returncode == 0:
        return None
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    return f"a test renderer exited with code {proc.returncode}: {' | '.join(lines[-3:])}"


def _check_cloud(points: object, colors: object) -> tuple[np.ndarray, np.ndarray]:
    points = check_array("points", points, ("N", 3), FLOAT, "float")
    colors = check_array("colors", colors, (len(points), 3), UINT8, "uint8 RGB")
    keep = np.isfinite(points).all(axis=1)
    if not keep.any():
        raise InputError(f"points has {len(points)} rows and none is finite; expected a "
                         "non-empty cloud")
    return points[keep].astype(np.float32, copy=False), colors[keep]


def _unit(vector: object, name: str) -> np.ndarray:
    v = np.asarray(vector, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise InputError(f"{name} is {vector!r}; expected a non-zero 3-vector")
    return v / np.linalg.norm(v)


def view_axes(view: str, up: Sequence[float] | np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray]:
    """Viewing direction and picture-up direction of a ``top`` or ``side`` view.

    Parameters
    ----------
    view : {"top", "side"}
    up : (3,) float, optional
        Gravity-up direction in the camera frame; default (0, -1, 0).

    Returns
    -------
    forward, screen_up : (3,) float64
        Unit vectors in the camera frame.
    """
    g = _unit(DEFAULT_UP if up is None else up, "up")
    horizontal = np.array([0.0, 0.0, 1.0]) - g[2] * g  # camera's viewing direction, levelled
    if np.linalg.norm(horizontal) < 1e-6:  # camera looks straight up or down
        horizontal = np.array([1.0, 0.0, 0.0]) - g[0] * g
    horizontal /= np.linalg.norm(horizontal)
    if view == "top":
        return -g, horizontal
    return -np.cross(horizontal, g), g


def _fit_intrinsics(front: np.ndarray, width: int, height: int) -> np.ndarray:
    """Camera matrix that fits the directions of points in front of the camera."""
    ray = front[:, :2] / front[:, 2:]
    lo, hi = np.percentile(ray, _ROBUST_PCT, axis=0)
    span = np.maximum(hi - lo, 1e-6) * _MARGIN
    f = min(width / span[0], height / span[1])
    cx, cy = (np.array([width, height]) - 1) / 2 - f * (lo + hi) / 2
    return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])


class CloudRenderer:
    """One reusable offscreen renderer for pictures of point clouds.

    Parameters
    ----------
    width, height : int
        Picture size in pixels.
    point_size_px : float
        Drawn point size in pixels.
    background_rgb : (3,) int
        Background colour.

    Raises
    ------
    RenderError
        If offscreen rendering is unavailable here.

    Examples
    --------
    >>> with CloudRenderer(640, 480) as r:                       # doctest: +SKIP
    ...     images = {v: r.render(points, colors, v) for v in ("camera", "top")}
    """

    def __init__(self, width: int = 640, height: int = 480, point_size_px: float = 2.5,
                 background_rgb: Sequence[int] = BACKGROUND_RGB) -> None:
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise InputError(f"render size is {width}x{height}; expected positive integers")
        self.width, self.height = int(width), int(height)
        reason = _probe_failure()
        if reason:
            raise _unavailable(reason)
        notes: list[str] = []
        try:
            import open3d as o3d
            from open3d.visualization import rendering
            with _stdout_to_log(notes):
                self._renderer = rendering.OffscreenRenderer(self.width, self.height)
        except (ImportError, OSError, RuntimeError) as exc:
            raise _unavailable(" | ".join([str(exc), *notes[-3:]])) from exc
        self._o3d, self._rendering = o3d, rendering
        scene = self._renderer.scene
        scene.set_background([*(np.asarray(background_rgb, float) / 255.0), 1.0])
        scene.view.set_post_processing(False)  # no tone mapping: colours come out as given
        self._material = rendering.MaterialRecord()
        self._material.shader = "defaultUnlit"
        self._material.point_size = float(point_size_px)

    def __enter__(self) -> CloudRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the renderer."""
        self._renderer = None

    def render(self, points: np.ndarray, colors: np.ndarray, view: str = "camera",
               intrinsics: Intrinsics | None = None,
               up: Sequence[float] | np.ndarray | None = None,
               max_points: int = MAX_POINTS) -> np.ndarray:
        """Render a coloured cloud.

        Parameters
        ----------
        points : (N, 3) float
            Camera-frame points in metres; non-finite rows are dropped.
        colors : (N, 3) uint8
            RGB.
        view : {"camera", "top", "side"}
        intrinsics : pcseg.io.Intrinsics, optional
            Of the captured frame, for the ``camera`` view (rescaled to the picture size);
            without them the view is fitted to the cloud.
        up : (3,) float, optional
            Gravity-up direction in the camera frame for ``top`` and ``side``; default
            (0, -1, 0).
        max_points : int
            Larger clouds are subsampled evenly to this many points.

        Returns
        -------
        image : (height, width, 3) uint8
            RGB.
        """
        check_choice("view", view, VIEWS)
        if self._renderer is None:
            raise RenderError("the renderer is closed")
        points, colors = _check_cloud(points, colors)
        if len(points) > max_points:
            keep = np.linspace(0, len(points) - 1, int(max_points)).astype(np.int64)
            points, colors = points[keep], colors[keep]
        o3d = self._o3d
        cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(points)))
        cloud.point.colors = o3d.core.Tensor(colors.astype(np.float32) / 255.0)
        scene = self._renderer.scene
        scene.clear_geometry()
        scene.add_geometry("cloud", cloud, self._material)
        if view == "camera":
            self._camera_view(points, intrinsics)
        else:
            self._orthographic_view(points, *view_axes(view, up))
        image = np.array(self._renderer.render_to_image())
        if image.shape[:2] != (self.height, self.width):
            raise RenderError(f"the renderer returned an image of shape {image.shape}; "
                              f"expected ({self.height}, {self.width}, 3)")
        return image[:, :, :3]

    def _camera_view(self, points: np.ndarray, intrinsics: Intrinsics | None) -> None:
        front = points[points[:, 2] > 0]
        if not len(front):
            raise InputError("no point has z > 0; expected points in front of the camera")
        if intrinsics is None:
            k = _fit_intrinsics(front, self.width, self.height)
        elif not isinstance(intrinsics, Intrinsics):
            raise InputError(f"intrinsics is a {type(intrinsics).__name__}; expected "
                             "pcseg.io.Intrinsics")
        elif intrinsics.fy < 0:
            raise InputError(f"intrinsics fy is {intrinsics.fy}; expected the normalized "
                             "(positive fy) intrinsics the cloud was made with")
        else:
            k = intrinsics.scaled(self.width, self.height).matrix
        z = front[:, 2]
        camera = self._renderer.scene.camera
        camera.set_projection(k, float(z.min()) * 0.5, float(z.max()) * 2.0,
                              self.width, self.height)
        camera.look_at([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0])

    def _orthographic_view(self, points: np.ndarray, forward: np.ndarray,
                           screen_up: np.ndarray) -> None:
        right = np.cross(forward, screen_up)
        coords = points.astype(np.float64) @ np.stack([right, screen_up, forward]).T
        lo, hi = np.percentile(coords[:, :2], _ROBUST_PCT, axis=0)
        half = np.maximum((hi - lo) / 2 * _MARGIN, 1e-3)
        half = np.maximum(half, half[::-1] * [self.width / self.height,
                                              self.height / self.width])
        depth_lo, depth_hi = coords[:, 2].min(), coords[:, 2].max()
        eye = (right * (lo[0] + hi[0]) / 2 + screen_up * (lo[1] + hi[1]) / 2
               + forward * (depth_lo - 1))
        camera = self._renderer.scene.camera
        camera.set_projection(self._rendering.Camera.Projection.Ortho, -half[0], half[0],
                              -half[1], half[1], 0.5, float(depth_hi - depth_lo) + 2.0)
        camera.look_at(eye + forward, eye, screen_up)


def render_views(points: np.ndarray, colors: np.ndarray, views: Sequence[str] = ("camera",),
                 intrinsics: Intrinsics | None = None,
                 up: Sequence[float] | np.ndarray | None = None, width: int = 640,
                 height: int = 480) -> dict[str, np.ndarray]:
    """Render several views of a cloud with one renderer.

    Parameters
    ----------
    points : (N, 3) float
    colors : (N, 3) uint8
    views : sequence of {"camera", "top", "side"}
    intrinsics : pcseg.io.Intrinsics, optional
    up : (3,) float, optional
    width, height : int

    Returns
    -------
    images : dict of str to (height, width, 3) uint8
        By view name, in the order given.
    """
    for view in views:
        check_choice("view", view, VIEWS)
    with CloudRenderer(width, height) as renderer:
        return {v: renderer.render(points, colors, v, intrinsics=intrinsics, up=up)
                for v in views}


def legend_strip(names: Sequence[str], colors: np.ndarray, width: int) -> np.ndarray:
    """A white strip of colour swatches with names, for below a rendered picture.

    Parameters
    ----------
    names : sequence of str
    colors : (N, 3) uint8
        RGB, one per name.
    width : int
        Strip width in pixels.

    Returns
    -------
    strip : (h, width, 3) uint8
        RGB; ``h`` grows with the rows needed (22 px a row).
    """
    return legend_panel(names, colors, width)


def write_render(path: str | Path, images: dict[str, np.ndarray] | Sequence[np.ndarray],
                 legend: tuple[Sequence[str], np.ndarray] | None = None) -> np.ndarray:
    """Write pictures side by side, with an optional legend strip below, atomically.

    Parameters
    ----------
    path : str or Path
        PNG or JPEG.
    images : dict of str to (h, w, 3) uint8, or sequence of (h, w, 3) uint8
        RGB pictures; dict keys are written in their top-left corner.
    legend : (names, colors), optional
        For :func:`legend_strip`.

    Returns
    -------
    picture : (H, W, 3) uint8
        What was written (RGB).
    """
    captions = list(images) if isinstance(images, dict) else [None] * len(images)
    images = list(images.values()) if isinstance(images, dict) else list(images)
    if not images:
        raise InputError("no image to write; expected at least one rendered view")
    images = [check_array(f"image {i}", im, ("h", "w", 3), UINT8, "uint8 RGB")
              for i, im in enumerate(images)]
    height = max(im.shape[0] for im in images)
    tiles = []
    for image, caption in zip(images, captions):
        tile = np.full((height, image.shape[1], 3), BACKGROUND_RGB, np.uint8)
        tile[:image.shape[0]] = image
        if caption:
            cv2.putText(tile, str(caption), (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1,
                        cv2.LINE_AA)
        tiles.append(tile)
    picture = np.concatenate(tiles, axis=1)
    if legend is not None:
        picture = np.concatenate([picture, legend_strip(*legend, picture.shape[1])])
    write_image(path, picture)
    return picture
