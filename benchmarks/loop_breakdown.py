"""Where a frame of ``pcseg sequence`` goes: the library calls, pcseg's kernels, the rest.

Runs ``pcseg sequence`` in this process on a 7-Scenes sequence (beside the checkout, else
the 3 shipped frames), pinned to one CPU, with a CPU timer (``time.thread_time``, so that
a reader or writer thread's work counts once, in its own thread) around every call of an
OpenCV function, of the Open3D image methods the pipeline uses and of every pcseg kernel
called from Python. A frame's cost is the difference of a long and a one-frame run over the frames
between them, after a warm-up run that compiles every kernel; "the rest" is the process's
CPU time minus both (pcseg's Python and numpy code, numba's call overhead, the timers).

    .venv/bin/python benchmarks/loop_breakdown.py
    .venv/bin/python benchmarks/loop_breakdown.py --labels structure --frames 40 --repeats 3

It shows how much of the 33 ms goal of issue 14 the library calls alone take on the
machine it runs on; nothing in it is a target.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import cv2
import open3d as o3d

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT.parent / "shared" / "data" / "sevenscenes_redkitchen"
SHIPPED = ROOT / "data_samples" / "sevenscenes_3"

#: The Open3D image methods the frame pipeline calls (every OpenCV function is timed).
O3D_CALLS = ("filter_bilateral", "create_vertex_map", "create_normal_map")

_totals: dict[tuple[str, str], float] = defaultdict(float)


def _timed(group: str, name: str, func):
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        t0 = time.thread_time()
        try:
            return func(*args, **kwargs)
        finally:
            _totals[group, name] += time.thread_time() - t0
    return wrapper


def _instrument() -> None:
    """Timers around the library calls and the kernels that Python calls (not those that
    other kernels call: their callers hold them directly, and a caller compiled later
    would find a wrapper instead)."""
    from numba.core.dispatcher import Dispatcher

    builtin = type(cv2.imdecode)  # OpenCV's functions (its classes are types)
    for name in dir(cv2):
        func = getattr(cv2, name)
        if isinstance(func, builtin):
            setattr(cv2, name, _timed("OpenCV", name, func))
    image = o3d.t.geometry.Image
    for name in O3D_CALLS:
        setattr(image, name, _timed("Open3D", name, getattr(image, name)))
    modules = [m for n, m in list(sys.modules.items())
               if n.startswith("pcseg") and m is not None]
    kernels = {id(v): v for m in modules for v in vars(m).values() if isinstance(v, Dispatcher)}
    called_by_kernels = {n for k in kernels.values() for n in k.py_func.__code__.co_names}
    wrapped = {i: _timed("pcseg kernels", k.py_func.__name__, k) for i, k in kernels.items()
               if k.py_func.__name__ not in called_by_kernels}
    for m in modules:
        for attr, v in list(vars(m).items()):
            if id(v) in wrapped and isinstance(v, Dispatcher):
                setattr(m, attr, wrapped[id(v)])


def _run(main, source: Path, options: list[str], n: int, out: Path) -> tuple[float, dict]:
    _totals.clear()
    t0 = time.process_time()
    rc = main([str(source), *options, "--max-frames", str(n), "--no-render", "--no-progress",
               "-q", "--out", str(out), "--overwrite"])
    if rc:
        raise SystemExit(f"pcseg sequence exited with {rc}")
    return time.process_time() - t0, dict(_totals)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, help="sequence folder (default: 7-Scenes "
                        "redkitchen beside the checkout, else the 3 shipped frames)")
    parser.add_argument("--labels", default="segments", help="segments or structure")
    parser.add_argument("--frames", type=int, default=40, help="frames of the long run")
    parser.add_argument("--repeats", type=int, default=3, help="pairs of runs (medians)")
    args = parser.parse_args(argv)
    source = args.source or (SEVEN if SEVEN.is_dir() else SHIPPED)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        os.environ[var] = "1"
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cv2.setNumThreads(1)
    from pcseg.apps.sequence import main as sequence
    from pcseg.io import open_sequence

    options = ["--labels", args.labels]
    n = min(args.frames, len(open_sequence(source)))
    if n < 2:
        raise SystemExit(f"{source} has {n} frame(s); the breakdown needs 2 or more")
    per_frame: dict[tuple[str, str], list[float]] = defaultdict(list)
    totals: list[float] = []
    with tempfile.TemporaryDirectory(prefix="pcseg-breakdown-") as tmp:
        out = Path(tmp) / "run"
        # The warm-up compiles every kernel (the warp at the second frame).
        _run(sequence, source, options, min(n, 3), out)
        _instrument()
        for _ in range(args.repeats):
            one_s, one = _run(sequence, source, options, 1, out)
            many_s, many = _run(sequence, source, options, n, out)
            totals.append((many_s - one_s) / (n - 1) * 1e3)
            for key in set(one) | set(many):
                per_frame[key].append((many.get(key, 0.0) - one.get(key, 0.0)) / (n - 1) * 1e3)
    rows = {k: statistics.median(v) for k, v in per_frame.items()}
    total = statistics.median(totals)
    print(f"pcseg sequence {source.name} --labels {args.labels}: CPU ms per frame "
          f"(frames 2-{n}, medians of {args.repeats}, one core)\n")
    print("| group | call | ms / frame |\n|---|---|---:|")
    shown = 0.0
    for group in ("OpenCV", "Open3D", "pcseg kernels"):
        items = sorted(((v, k[1]) for k, v in rows.items() if k[0] == group), reverse=True)
        for v, name in items:
            print(f"| {group} | {name} | {v:.2f} |")
        s = sum(v for v, _ in items)
        shown += s
        print(f"| **{group}** | all | **{s:.1f}** |")
    print(f"| **the rest** | pcseg's Python and numpy, numba's calls | **{total - shown:.1f}** |")
    print(f"| **total** | | **{total:.1f}** |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
