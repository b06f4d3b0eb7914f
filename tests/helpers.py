"""Paths and helpers shared by the tests (imported as ``tests.helpers``)."""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data_samples"
NYU = SAMPLES / "nyu_0001"
SHARED = ROOT.parent / "shared" / "data"

# The NYU sample frame as ``pcseg label`` input options.
NYU_ARGS = ["--color", str(NYU / "rgb.png"), "--depth", str(NYU / "depth_filled.png"),
            "--depth-scale", "10000", "--intrinsics", str(NYU / "intrinsics.json")]


def pcseg(*args, timeout=300, cwd=ROOT):
    """Run the installed ``pcseg`` command as a user would (``python -m pcseg``)."""
    return subprocess.run([sys.executable, "-m", "pcseg", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


@functools.cache
def nyu_frame():
    """NYU labeled frame 0001 at 640x480 (read once per test session)."""
    from pcseg.io import load_frame
    return load_frame(NYU / "rgb.png", NYU / "depth_filled.png", NYU / "intrinsics.json",
                      depth_scale=10000)


def random_terms(h, w, k, seed=0, invalid_frac=0.1):
    """Random finest-level energy terms of an ``h`` x ``w`` grid with ``k`` labels."""
    import numpy as np

    from pcseg.crf.energy import EnergyTerms
    rng = np.random.default_rng(seed)
    valid = rng.random((h, w)) > invalid_frac
    unary = rng.random((h, w, k)).astype(np.float32) * 4
    wr = (rng.random((h, w - 1)) * (valid[:, :-1] & valid[:, 1:])).astype(np.float32)
    wd = (rng.random((h - 1, w)) * (valid[:-1] & valid[1:])).astype(np.float32)
    return EnergyTerms(unary, wr, wd, valid)


def small_sequence(folder, frames=4, width=160, odd=()):
    """A ``folders`` sequence of the NYU frame at ``width`` x 3/4 ``width``, shifted a pixel a
    frame; frames whose index is in ``odd`` are written at half that size.

    Returns the options of ``pcseg sequence`` that read it (input, format, globs, depth
    scale, intrinsics) as a dict of job option names.
    """
    import json

    import cv2
    import numpy as np

    folder = Path(folder)
    (folder / "rgb").mkdir(parents=True, exist_ok=True)
    (folder / "depth").mkdir(exist_ok=True)
    f = nyu_frame()
    height = width * 3 // 4
    for k in range(frames):
        w, h = (width // 2, height // 2) if k in odd else (width, height)
        color = cv2.resize(np.roll(f.color, k, axis=1), (w, h), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(np.roll(f.depth_m, k, axis=1), (w, h),
                           interpolation=cv2.INTER_NEAREST)
        cv2.imwrite(str(folder / "rgb" / f"{k:03d}.png"), color[:, :, ::-1])
        cv2.imwrite(str(folder / "depth" / f"{k:03d}.png"), (depth * 1000).astype(np.uint16))
    intr = f.intrinsics.scaled(width, height)
    (folder / "cam.json").write_text(json.dumps(
        {"width": width, "height": height,
         "intrinsic_matrix": [intr.fx, 0, 0, 0, intr.fy, 0, intr.cx, intr.cy, 1]}))
    return {"input": str(folder), "format": "folders", "color_glob": "rgb/*.png",
            "depth_glob": "depth/*.png", "depth_scale": 1000.0,
            "intrinsics": str(folder / "cam.json")}


def sequence_args(options):
    """``small_sequence``'s options as ``pcseg sequence`` arguments."""
    args = [options["input"]]
    for name in ("format", "color_glob", "depth_glob", "depth_scale", "intrinsics"):
        args += ["--" + name.replace("_", "-"), str(options[name])]
    return args


def synth_capture(folder, n_frames=16, seed=3, width=160, fps=2.0):
    """A small synthetic capture written to ``folder`` (a rectangular room, true poses,
    no depth noise); returns ``(folder, room)``, the room for ground truth."""
    from pcseg import synth
    room = synth.make_room(seed, shape="rect")
    frames = synth.make_sequence(seed, n_frames, width=width, height=width * 3 // 4, fps=fps,
                                 room=room, noise=False)
    synth.write_sequence(folder, frames)
    return Path(folder), room


def map_truth(lmap, room):
    """How a labeled map agrees with its synthetic room, by the nearest room triangle of
    each map vertex: ``agreement`` (share of vertices whose label's structure class is
    the triangle's), ``owners`` (each ground-truth wall seen by at least 100 vertices ->
    the name of the label most of them carry), ``vertex_class`` and ``gt_instance`` (per
    vertex)."""
    from types import SimpleNamespace

    import numpy as np
    import open3d as o3d

    from pcseg.fusion import transform_points_back
    from pcseg.synth import CEILING, FLOOR, OTHER, WALL
    world = transform_points_back(lmap.alignment.map_from_world, lmap.points)
    ans = room.scene().compute_closest_points(o3d.core.Tensor(world.astype(np.float32)))
    tri = ans["primitive_ids"].numpy()
    gt_class, gt_instance = room.triangle_classes[tri], room.triangle_instances[tri]
    ids = {"floor": FLOOR, "ceiling": CEILING, "other": OTHER}
    cls = np.array([ids.get(n, WALL) for n in lmap.names])
    owners = {}
    for inst in np.unique(gt_instance):
        m = gt_instance == inst
        if room.instance_classes[inst] == WALL and m.sum() >= 100:
            owners[int(inst)] = lmap.names[int(np.bincount(lmap.labels[m]).argmax())]
    vertex_class = cls[lmap.labels]
    return SimpleNamespace(agreement=float((vertex_class == gt_class).mean()), owners=owners,
                           vertex_class=vertex_class, gt_instance=gt_instance)
