"""Synthetic sequences: frames along a trajectory (:func:`make_sequence`) and their files
(:func:`write_sequence`).

Typical use::

    from pcseg import synth
    for sf in synth.make_sequence(seed=3, n_frames=30, width=320, height=240):
        sf.frame.depth_m, sf.classes, sf.instances, sf.normals, sf.up_camera
    synth.write_sequence("out/synth3", synth.make_sequence(3, 30))
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np

from pcseg.atomic import atomic_path, write_text
from pcseg.errors import InputError
from pcseg.io import Intrinsics
from pcseg.synth.camera import kinect_intrinsics, make_trajectory
from pcseg.synth.checks import check_count, check_room
from pcseg.synth.noise import NoiseModel
from pcseg.synth.render import SynthFrame, render_frame
from pcseg.synth.room import Room, make_room
from pcseg.synth.seeds import generator

log = logging.getLogger(__name__)


def make_sequence(seed: int, n_frames: int, width: int = 640, height: int = 480,
                  room: Room | None = None, noise: bool | NoiseModel = True,
                  fps: float = 30.0, intrinsics: Intrinsics | None = None,
                  trajectory_options: dict[str, object] | None = None,
                  **room_options: object) -> Iterator[SynthFrame]:
    """Frames of a smooth handheld sweep through a random room.

    Parameters
    ----------
    seed : int
        Seeds the room (unless ``room`` is given), the trajectory and every frame's noise.
    n_frames : int
    width, height : int
        Image size; the Kinect intrinsics (:func:`kinect_intrinsics`) are scaled to it.
    room : Room, optional
        Use this room instead of ``make_room(seed, **room_options)``.
    noise : bool or NoiseModel
        See :func:`render_frame`.
    fps : float
        Frame rate (30 for a Kinect); sets the motion per frame and the timestamps.
    intrinsics : pcseg.io.Intrinsics, optional
        Overrides ``width``, ``height`` and the Kinect intrinsics.
    trajectory_options : dict, optional
        Passed to :func:`make_trajectory` (``speed_m_s``, ``yaw_rate_rad_s``,
        ``pitch_down_deg``).
    **room_options
        Passed to :func:`make_room`.

    Returns
    -------
    iterator of SynthFrame
        Lazily rendered; arguments are checked at the call.
    """
    seed_int = seed
    generator(seed)  # validates
    if isinstance(seed, np.random.Generator):
        raise InputError("make_sequence needs an integer seed (it derives several streams)")
    n_frames = check_count(n_frames, "n_frames")
    if intrinsics is None:
        check_count(width, "width")
        check_count(height, "height")
        intrinsics = kinect_intrinsics(width, height)
    elif not isinstance(intrinsics, Intrinsics):
        raise InputError(f"intrinsics is a {type(intrinsics).__name__}; expected "
                         "pcseg.io.Intrinsics")
    if room is None:
        room = make_room(seed_int, **room_options)
    else:
        check_room(room)
        if room_options:
            raise InputError(f"room options {sorted(room_options)} given together with a room")
    poses = make_trajectory(room, n_frames, seed_int, fps=fps, **(trajectory_options or {}))

    def frames() -> Iterator[SynthFrame]:
        for i in range(n_frames):
            yield render_frame(room, poses[i], intrinsics, seed=generator(seed_int, 3, i),
                               noise=noise, index=i, fps=fps)

    return frames()


def _imwrite(path: Path, img: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"could not write image {str(path)!r}")


def write_sequence(out_dir: str | Path, frames: Iterable[SynthFrame],
                   depth_scale: float = 1000.0) -> int:
    """Write synthetic frames to disk, every file atomically.

    Layout::

        out_dir/color/000000.png       8-bit RGB
        out_dir/depth/000000.png       16-bit, depth * depth_scale (millimetres), 0 = hole
        out_dir/labels/000000.png      8-bit class id (pcseg.synth.CLASS_NAMES)
        out_dir/instances/000000.png   16-bit instance id
        out_dir/intrinsics.json        Open3D PinholeCameraIntrinsic JSON
        out_dir/trajectory.log         Redwood .log, camera-to-world per frame

    Files are numbered by position in ``frames``. ``trajectory.log`` holds, per frame,
    a line ``i i i+1`` (the Redwood trajectory convention, readable with
    ``open3d.io.read_pinhole_camera_trajectory``) and the 4 rows of the pose.

    Parameters
    ----------
    out_dir : str or Path
    frames : iterable of SynthFrame
        All of the same intrinsics, with poses.
    depth_scale : float
        Stored depth units per metre.

    Returns
    -------
    int
        Number of frames written.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"output {str(out)!r} exists and is not a folder")
    if not (np.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"depth_scale is {depth_scale}; expected a positive number of units "
                         "per metre")
    intr, log_lines, n = None, [], 0
    for i, sf in enumerate(frames):
        if not isinstance(sf, SynthFrame):
            raise InputError(f"frame {i} is a {type(sf).__name__}; expected a SynthFrame")
        f = sf.frame
        if intr is None:
            intr = f.intrinsics
        elif f.intrinsics != intr:
            raise InputError(f"frame {i} has intrinsics {f.intrinsics}; expected the same as "
                             f"frame 0 ({intr})")
        if f.pose is None:
            raise InputError(f"frame {i} has no pose; expected a camera-to-world 4x4")
        raw = np.round(f.depth_m.astype(np.float64) * depth_scale)
        if raw.max() > 65535:
            raise InputError(f"frame {i} depth {f.depth_m.max():.3f} m does not fit 16 bits "
                             f"at depth_scale={depth_scale}")
        if sf.instances.min() < 0 or sf.instances.max() > 65535:
            raise InputError(f"frame {i} instance ids span {sf.instances.min()}.."
                             f"{sf.instances.max()}; expected 0..65535")
        name = f"{i:06d}.png"
        _imwrite(out / "color" / name, cv2.cvtColor(f.color, cv2.COLOR_RGB2BGR))
        _imwrite(out / "depth" / name, raw.astype(np.uint16))
        _imwrite(out / "labels" / name, sf.classes.astype(np.uint8))
        _imwrite(out / "instances" / name, sf.instances.astype(np.uint16))
        log_lines.append(f"{i} {i} {i + 1}")
        log_lines += [" ".join(f"{v:.10f}" for v in row) for row in f.pose]
        n += 1
    if n == 0:
        raise InputError("no frames to write; expected at least one SynthFrame")
    write_text(out / "intrinsics.json", json.dumps(intr.to_json(), indent=2) + "\n")
    write_text(out / "trajectory.log", "\n".join(log_lines) + "\n")
    log.info("wrote %d synthetic frames to %s", n, out)
    return n

