"""Speed of the labeling as a user pays it (whole processes) and per stage, with its
baselines measured in the same run.

:func:`process_bench` is ``pcseg bench``: every label mode (:data:`PROCESS_MODES`) run as a
whole ``pcseg sequence`` (or ``pcseg map``) process on the 7-Scenes frames, the cost per
frame taken as ``(time for n frames - time for 1 frame) / (n - 1)``, so that start-up and
the first frame's k-means drop out (``pcseg map``: 4 frames instead of 1, two keyframes; its
cost is per input frame, of which it reads, labels and fuses only every ``--fuse-every``-th);
the first run with an empty kernel cache; peak memory; and single-scale alpha-expansion as
the baseline, all in the same run (:func:`process_table` is the markdown table it prints).

:func:`run_bench` is ``pcseg bench --stages``: it times the stages of
:func:`pcseg.pipeline.label_frame` on real and synthetic frames in sequence mode (warm
model, previous labels), whole sequences (:func:`sequence_times`), the solvers against
single-scale alpha-expansion (:func:`solver_comparison`), the organized normal map against
Open3D's KD-tree normals (:func:`normals_baseline`), pydensecrf2 when it is installed
(:func:`densecrf_baseline`) and, in the full run, solve time against K and pyramid levels
(:func:`scaling`). Every figure is a median over ``repeats`` runs (:func:`median_ms`);
:func:`results_table` is the results as the text ``pcseg bench`` prints.

The frames come from a checkout of the project, not from an installed package:
``data_samples/`` beside ``pcseg/`` (NYU frame 0001, three 7-Scenes frames) and, when it
is there, the 7-Scenes redkitchen sequence in ``shared/data/`` beside the checkout
(:data:`SAMPLES`, :data:`SHARED`).

Thread counts must be fixed before numpy, numba and Open3D start their thread pools, that
is before this module is imported: ``pcseg bench --threads`` sets the environment first.
"""

from __future__ import annotations

import logging
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import cv2
import numpy as np

from pcseg import compiled

if TYPE_CHECKING:
    from pcseg.cloud.organized import OrganizedCloud
    from pcseg.crf.energy import EnergyTerms
    from pcseg.crf.features import Features
    from pcseg.io import Frame
    from pcseg.pipeline import LabelConfig
    from pcseg.pipeline.frame import LabelModel

__all__ = ["ROOT", "SAMPLES", "SHARED", "PROCESS_MODES", "ProcessMode", "ProcessRun",
           "run_process", "process_bench", "process_table", "median_ms", "bench_frames",
           "stage_times",
           "sequence_times", "solver_comparison", "normals_baseline", "densecrf_baseline",
           "scaling", "run_bench", "results_table"]

# The command's name: the log lines read as before the measurements left the command.
log = logging.getLogger("pcseg.bench")

#: The project checkout this module runs from (``pcseg/evaluation/speed.py`` -> checkout).
ROOT = Path(__file__).resolve().parents[2]
#: The frames shipped with the project.
SAMPLES = ROOT / "data_samples"
#: Data sets beside the checkout (the 7-Scenes redkitchen sequence, when it is there).
SHARED = ROOT.parent / "shared" / "data"

T = TypeVar("T")


@dataclass(frozen=True)
class ProcessMode:
    """One row of the whole-process bench: a command and its options.

    Attributes
    ----------
    name : str
        The row's name.
    command : str
        ``"sequence"`` or ``"map"``.
    options : tuple of str
        Options after the input folder (``--out`` and ``--max-frames`` are added).
    frames : int
        Frames of the long run (the per-frame cost is its difference to a 1-frame run).
    baseline : bool
        The single-scale alpha-expansion baseline (not held to the camera-rate goal).
    short : int
        Frames of the short run (``pcseg map`` needs 2 keyframes: 4 frames hold two, 0 and
        N, for ``--fuse-every`` N of 2 or 3, and 36 of the 40 frames between the runs are a
        whole number of keyframe intervals).
    """

    name: str
    command: str
    options: tuple[str, ...]
    frames: int = 40
    baseline: bool = False
    short: int = 1


#: The rows of ``pcseg bench``: every label mode, then the baseline (fewer frames: slow).
PROCESS_MODES = (
    ProcessMode("segments, 3 levels", "sequence", ()),
    ProcessMode("segments, --warm-levels 1", "sequence", ("--warm-levels", "1")),
    ProcessMode("structure", "sequence", ("--labels", "structure")),
    ProcessMode("map (structure, TSDF)", "map", (), short=4),
    ProcessMode("map, every frame (--fuse-every 1)", "map", ("--fuse-every", "1"), short=4),
    ProcessMode("baseline: alpha-expansion, 1 level", "sequence",
                ("--solver", "expansion", "--levels", "1"), frames=10, baseline=True),
)


@dataclass(frozen=True)
class ProcessRun:
    """One finished process: wall time, CPU time (user + system), peak memory, exit status."""

    seconds: float
    cpu_s: float
    peak_rss_mb: float
    returncode: int
    stderr_tail: str


def run_process(argv: list[str], env: dict[str, str] | None = None,
                timeout_s: float = 1800.0, cpus: set[int] | None = None) -> ProcessRun:
    """Run ``argv`` to its end; its wall time and its own peak RSS (``wait4``).

    Parameters
    ----------
    argv : list of str
    env : dict, optional
        The environment (default: this process's).
    timeout_s : float
        Killed after this many seconds (returncode -9).
    cpus : set of int, optional
        The CPUs the process (and every thread it starts) may run on
        (``sched_setaffinity``); default: as this process.

    Returns
    -------
    ProcessRun
    """
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        pin = None if cpus is None else (lambda: os.sched_setaffinity(0, cpus))
        proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=err,
                                preexec_fn=pin)
        deadline = t0 + timeout_s
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                proc.kill()
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.01)
        seconds = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        tail = err.read().decode(errors="replace")[-2000:]
    # ru_maxrss is in KiB on Linux.
    return ProcessRun(seconds, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024,
                      proc.returncode, tail)


def _command_exists(command: str, env: dict[str, str]) -> bool:
    out = subprocess.run([sys.executable, "-m", "pcseg", command, "--help"], env=env,
                         capture_output=True, timeout=120)
    return out.returncode == 0


def process_bench(frames: int = 40, repeats: int = 3, threads: int = 1,
                  modes: tuple[ProcessMode, ...] = PROCESS_MODES,
                  source: Path | None = None) -> dict[str, Any]:
    """Every mode as a whole process: per-frame ms, first-run cost, peak RSS.

    Each mode runs ``repeats`` times on 1 frame (2 for ``pcseg map``) and on ``frames``
    frames (alternating, so that load on a shared machine hits both alike); the per-frame
    cost is the difference of the medians over the difference of the frame counts, in
    wall time (what a user waits) and in CPU time (user + system of the process: on a
    shared machine, the steadier figure). The first run is a short run with an empty
    kernel cache (``PCSEG_CACHE_DIR`` set to a new folder); its extra cost is its time
    minus the median warm short run. Offscreen rendering is off (``--no-render``): it
    happens once per run and would only add to the start-up. Every run is pinned to
    ``threads`` CPUs (``sched_setaffinity``), so that "one core" holds for the helper
    threads too (the sequence's read-ahead and PNG writer): on one core they overlap
    nothing, on more they would. Where this process may use more CPUs than that, the
    first run is also measured on all of them, against a warm short run on all of them:
    there a second process compiles half the kernels (:mod:`pcseg.precompile`).

    Parameters
    ----------
    frames : int
        Frames of the long runs (>= 2; a mode's own count when smaller).
    repeats : int
        Runs per median (>= 1).
    threads : int
        OMP / OpenBLAS / MKL / numba threads of the runs, and the number of CPUs they are
        pinned to (1 = one core).
    modes : tuple of ProcessMode
    source : Path, optional
        The sequence folder (default: 7-Scenes redkitchen beside the checkout, else the
        3 shipped frames).

    Returns
    -------
    dict
        ``threads``, ``cpus`` (those the runs were pinned to), ``all_cpus`` (how many
        this process may use), ``repeats``, ``source``,
        ``numba`` and ``modes``: by name,
        ``command`` (the long run's command line), ``frames``, ``short_frames``,
        ``per_frame_ms``, ``per_frame_cpu_ms``, ``short_s``, ``long_s`` (medians),
        ``first_run_s``, ``first_run_extra_s``, ``first_run_extra_cpu_s``, ``peak_rss_mb``,
        ``first_run_all_cpus_extra_s`` (where ``all_cpus`` > ``threads``)
        and ``baseline`` (and ``fuse_every`` for ``pcseg map``: 1 input frame in that many
        is labeled); or ``skipped`` with the reason.
    """
    source = source or _sequence_folder()
    env = {**os.environ}
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        env[var] = str(threads)
    env.pop("NUMBA_CACHE_DIR", None)
    every = set(os.sched_getaffinity(0))
    cpus = set(sorted(every)[:threads])
    out: dict[str, Any] = {"threads": threads, "cpus": sorted(cpus), "all_cpus": len(every),
                           "repeats": repeats,
                           "source": str(source), "numba": compiled.AVAILABLE, "modes": {}}
    with tempfile.TemporaryDirectory(prefix="pcseg-bench-") as tmp:
        runs = 0

        def argv(mode: ProcessMode, n: int) -> list[str]:
            nonlocal runs
            runs += 1
            return [sys.executable, "-m", "pcseg", mode.command, str(source), *mode.options,
                    "--max-frames", str(n), "--no-render", "--no-progress", "-q",
                    "--out", str(Path(tmp) / f"run{runs}")]

        caches = 0

        def empty_cache() -> dict[str, str]:
            """``env`` with a kernel cache folder of its own, still empty."""
            nonlocal caches
            caches += 1
            return {**env, "PCSEG_CACHE_DIR": str(Path(tmp) / f"cache{caches}")}

        for mode in modes:
            if not _command_exists(mode.command, env):
                out["modes"][mode.name] = {"skipped": f"no pcseg {mode.command} command"}
                continue
            n = min(frames, mode.frames)
            log.info("bench: %s (%d runs of %d and %d frames, then a first run)", mode.name,
                     repeats, mode.short, n)
            ones, longs = [], []
            for _ in range(repeats):
                ones.append(run_process(argv(mode, mode.short), env, cpus=cpus))
                longs.append(run_process(argv(mode, n), env, cpus=cpus))
            fresh = run_process(argv(mode, mode.short), empty_cache(), cpus=cpus)
            # A first run may use the other CPUs (pcseg.precompile's helper): measured on
            # all of them too, against a warm run on all of them.
            spread = []
            if len(every) > len(cpus):
                spread = [run_process(argv(mode, mode.short), env, cpus=every),
                          run_process(argv(mode, mode.short), empty_cache(), cpus=every)]
            failed = [r for r in (*ones, *longs, fresh, *spread) if r.returncode != 0]
            if failed:
                out["modes"][mode.name] = {"skipped": f"exit {failed[0].returncode}: "
                                           + failed[0].stderr_tail.strip()[-300:]}
                continue
            one = float(np.median([r.seconds for r in ones]))
            long = float(np.median([r.seconds for r in longs]))
            one_cpu = float(np.median([r.cpu_s for r in ones]))
            long_cpu = float(np.median([r.cpu_s for r in longs]))
            out["modes"][mode.name] = {
                "command": " ".join(["pcseg", mode.command, source.name, *mode.options,
                                     "--max-frames", str(n)]),
                "frames": n, "short_frames": mode.short,
                "per_frame_ms": (long - one) / (n - mode.short) * 1e3,
                "per_frame_cpu_ms": (long_cpu - one_cpu) / (n - mode.short) * 1e3,
                "short_s": one, "long_s": long, "first_run_s": fresh.seconds,
                "first_run_extra_s": fresh.seconds - one,
                "first_run_extra_cpu_s": fresh.cpu_s - one_cpu,
                "peak_rss_mb": max(r.peak_rss_mb for r in longs), "baseline": mode.baseline}
            if spread:
                out["modes"][mode.name]["first_run_all_cpus_extra_s"] = (
                    spread[1].seconds - spread[0].seconds)
            if mode.command == "map":
                out["modes"][mode.name]["fuse_every"] = _fuse_every(mode.options)
    return out


def _fuse_every(options: tuple[str, ...]) -> int:
    """The keyframe interval of a ``pcseg map`` command line (its option, else the default)."""
    if "--fuse-every" in options:
        return int(options[options.index("--fuse-every") + 1])
    from pcseg.pipeline.options import options_of
    return int(options_of("map")["fuse_every"].default)


def _pinned(results: dict[str, Any]) -> str:
    cpus = results.get("cpus")
    return f" pinned to {len(cpus)} CPU(s)" if cpus else ""


def process_table(results: dict[str, Any], goal_ms: float = 33.0,
                  first_run_goal_s: float = 5.0) -> str:
    """The results of :func:`process_bench` as a markdown table (for the README).

    Parameters
    ----------
    results : dict
        As :func:`process_bench` returns it (or read back from its JSON).
    goal_ms : float
        The camera-rate goal per frame the modes are set against.
    first_run_goal_s : float
        The most a first run may take beyond a warm one (wall time): met where a ✓ says so.

    Returns
    -------
    str
        A header line, the table, one line per skipped mode; no final newline.
    """
    spread = any("first_run_all_cpus_extra_s" in r for r in results["modes"].values())
    spread_head = (f" first-run extra on all {results['all_cpus']} CPUs (s) |" if spread
                   else "")
    lines = [f"Whole `pcseg` processes on {Path(results['source']).name}, "
             f"{results['threads']} thread(s){_pinned(results)}, medians of "
             f"{results['repeats']} runs; per "
             "frame = (time for n frames - time for k frames) / (n - k), k = 1 (4 for a map); "
             "CPU = user + system time of the process.", "",
             "| mode | ms / frame | CPU ms / frame | first run, empty cache (s) "
             "| first-run extra (s, CPU s) | peak RSS (MiB) |" + spread_head,
             "|---|---:|---:|---:|---:|---:|" + "---:|" * bool(spread_head)]
    base = next((r for r in results["modes"].values() if r.get("baseline") and
                 "skipped" not in r), None)
    notes, keyframes = [], []
    for name, r in results["modes"].items():
        if "skipped" in r:
            notes.append(f"{name}: skipped ({r['skipped']})")
            continue
        if r.get("fuse_every"):
            keyframes.append(f"{name}: per input frame; reads, labels and fuses 1 frame in "
                             f"{r['fuse_every']} (`--fuse-every {r['fuse_every']}`).")
        ms = f"{r['per_frame_ms']:.0f}"
        if base is not None and r is not base:
            ms += f" (x{r['per_frame_ms'] / base['per_frame_ms']:.2f} of the baseline)"
        if not r["baseline"]:
            ms += " ✓" if r["per_frame_ms"] <= goal_ms else f" (goal {goal_ms:.0f})"
        def met(extra_s: float, baseline: bool = r["baseline"]) -> str:
            return " ✓" if not baseline and extra_s <= first_run_goal_s else ""

        lines.append(f"| {name} | {ms} | {r['per_frame_cpu_ms']:.0f} | {r['first_run_s']:.1f} | "
                     f"{r['first_run_extra_s']:+.1f}, {r['first_run_extra_cpu_s']:+.1f}"
                     f"{met(r['first_run_extra_s'])} | {r['peak_rss_mb']:.0f} |"
                     + (f" {r['first_run_all_cpus_extra_s']:+.1f}"
                        f"{met(r['first_run_all_cpus_extra_s'])} |"
                        if "first_run_all_cpus_extra_s" in r else " |" * spread))
    notes = keyframes + notes
    return "\n".join(lines + ([""] + notes if notes else []))


def median_ms(func: Callable[[], T], repeats: int) -> tuple[float, T]:
    """Median wall time of ``func()`` over ``repeats`` calls, and its last result.

    Parameters
    ----------
    func : callable
        Called without arguments.
    repeats : int
        Calls (>= 1).

    Returns
    -------
    ms : float
        Median wall time in milliseconds.
    out : object
        What the last call returned.
    """
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), out


def _sequence_folder() -> Path:
    """The 7-Scenes redkitchen sequence beside the checkout, else the shipped 3 frames."""
    kitchen = SHARED / "sevenscenes_redkitchen"
    return kitchen if kitchen.is_dir() else SAMPLES / "sevenscenes_3"


def bench_frames(quick: bool) -> list[tuple[str, Frame, Callable[[], Frame] | None]]:
    """The frames to time: NYU 0001, a 7-Scenes frame, synthetic frames.

    Parameters
    ----------
    quick : bool
        Only the 640x480 synthetic frame (else 320x240, 640x480 and 1280x960).

    Returns
    -------
    frames : list of (name, Frame, read)
        ``read`` reads the frame from its files again (timed as the "read" stage), None
        for the synthetic frames.
    """
    from pcseg import synth
    from pcseg.io import load_frame, open_sequence
    nyu = SAMPLES / "nyu_0001"

    def read_nyu() -> Frame:
        return load_frame(nyu / "rgb.png", nyu / "depth_filled.png", nyu / "intrinsics.json",
                          depth_scale=10000)

    frames: list[tuple[str, Frame, Callable[[], Frame] | None]] = [
        ("nyu-0001 640x480", read_nyu(), read_nyu)]
    seq = open_sequence(_sequence_folder())
    frames.append(("7scenes 640x480", seq[0], lambda: seq[0]))
    sizes = [(640, 480)] if quick else [(320, 240), (640, 480), (1280, 960)]
    for w, h in sizes:
        f = next(iter(synth.make_sequence(0, 1, width=w, height=h))).frame
        frames.append((f"synth {w}x{h}", f, None))
    return frames


def stage_times(frame: Frame, read: Callable[[], Frame] | None, repeats: int,
                config: LabelConfig
                ) -> tuple[dict[str, float], EnergyTerms, OrganizedCloud, Features, LabelModel]:
    """Median time of each stage on one frame, in sequence mode.

    The frame is labeled once first; the stages are then timed with that model refitted
    and its labels as the previous frame's, as in a sequence after its first frame.

    Parameters
    ----------
    frame : Frame
    read : callable or None
        Reads the frame from its files (timed as "read"); None: no "read" row.
    repeats : int
        Runs per median.
    config : LabelConfig

    Returns
    -------
    row : dict of str -> float
        Milliseconds by stage name, in table order (solver levels as ``"  level N"``).
    terms : EnergyTerms
        The frame's terms, with the previous labels' tie.
    cloud : OrganizedCloud
    features : Features
    model : LabelModel
        The refitted model the stages used.
    """
    from pcseg.cloud.organized import organized_cloud
    from pcseg.crf import features as F
    from pcseg.crf.pyramid import build_pyramid
    from pcseg.crf.solvers import solve
    from pcseg.output import ply
    from pcseg.pipeline.frame import build_terms, label_frame

    first = label_frame(frame, config)
    model = first.model.refit(first.features, first.labels)
    prev = first.labels
    row: dict[str, float] = {}
    if read is not None:
        row["read"], _ = median_ms(read, repeats)
    row["organize+normals"], cloud = median_ms(
        lambda: organized_cloud(frame.depth_m, frame.intrinsics, config.bilateral_kernel_px,
                                normal_smooth_px=config.normal_smooth_px), repeats)

    def feats() -> tuple[np.ndarray, np.ndarray]:
        lab = F.lab_color(frame.color)
        lbp = F.lbp_codes(cv2.cvtColor(frame.color, cv2.COLOR_RGB2GRAY))
        return lab, lbp

    row["features"], _ = median_ms(feats, repeats)
    row["regions"], _ = median_ms(lambda: F.edge_regions(
        F.color_edges(frame.color) | (cloud.valid & (
            F.normal_edge_strength(cloud.normals, cloud.valid) > 0.1)), cloud.valid), repeats)
    fe = F.compute_features(frame.color, cloud, config.edges)
    row["energy terms"], terms = median_ms(lambda: build_terms(fe, model, config, prev), repeats)
    row["pyramid"], _ = median_ms(lambda: build_pyramid(terms, config.levels), repeats)
    row["solve"], res = median_ms(lambda: solve(terms, config.solver, config.levels,
                                                config.beta2, init=prev), repeats)
    for lvl, ms in res.level_ms.items():
        row[f"  level {lvl}"] = ms
    with tempfile.TemporaryDirectory() as tmp:
        row["export (ply)"], _ = median_ms(lambda: ply.write_ply(
            Path(tmp) / "c.ply", cloud.points, frame.color, cloud.normals, res.labels,
            res.labels, cloud.valid), repeats)
    row["total (no read/export)"] = sum(row[k] for k in ("organize+normals", "features",
                                                          "regions", "energy terms", "solve"))
    row["pipeline label_frame"], _ = median_ms(lambda: label_frame(
        frame, type(config)(**{**config.to_dict(), "rounds": 1}), model=model,
        prev_labels=prev, init=prev), repeats)
    row["  same, --warm-levels 1"], _ = median_ms(lambda: label_frame(
        frame, type(config)(**{**config.to_dict(), "rounds": 1, "warm_levels": 1}),
        model=model, prev_labels=prev, init=prev), repeats)
    return row, terms, cloud, fe, model


def sequence_times(n_frames: int, config: LabelConfig) -> dict[str, Any]:
    """Per-frame medians over consecutive real frames in sequence mode.

    The frames (7-Scenes redkitchen, or the 3 shipped ones) are read first, then labeled
    by :func:`pcseg.pipeline.label_sequence` with warped inter-frame cliques: the model
    and labels are carried from frame to frame, as ``pcseg sequence`` does. The first
    frame (k-means, several rounds) is left out of the medians.

    Parameters
    ----------
    n_frames : int
        Frames to label (at most the sequence's).
    config : LabelConfig
        Run as given and with ``warm_levels=1``.

    Returns
    -------
    dict
        ``frames`` (count), ``source`` (the sequence's name) and, for ``"3 levels"`` and
        ``"--warm-levels 1"``: ``label_frame_ms``, ``step_ms``, ``stages_ms`` (by stage),
        ``energy`` (medians) and ``flicker`` (mean).
    """
    from pcseg.io import open_sequence
    from pcseg.pipeline.sequence import label_sequence
    seq = open_sequence(_sequence_folder())
    frames = [seq[i] for i in range(min(n_frames, len(seq)))]
    out: dict[str, Any] = {"frames": len(frames), "source": seq.name}
    for name, warm in (("3 levels", None), ("--warm-levels 1", 1)):
        cfg = type(config)(**{**config.to_dict(), "warm_levels": warm})
        # Only the figures are kept, not the steps: holding every frame's results would
        # grow the process as a real run does not.
        rows = [(dict(s.result.timings_ms), s.ms, s.result.energy, s.flicker)
                for s in label_sequence(frames, cfg, clique_mode="warped")][1:]
        stages = {k: float(np.median([r[0].get(k, 0.0) for r in rows]))
                  for k in rows[0][0] if k != "class models"}
        out[name] = {"label_frame_ms": float(np.median([sum(r[0].values()) for r in rows])),
                     "step_ms": float(np.median([r[1] for r in rows])),
                     "stages_ms": stages,
                     "energy": float(np.median([r[2] for r in rows])),
                     "flicker": float(np.nanmean([r[3] for r in rows]))}
    return out


def solver_comparison(terms: EnergyTerms, repeats: int) -> dict[str, dict[str, float]]:
    """Energy and time of each solver on the same single-frame terms.

    From a cold start (no previous frame); multi-scale with the pipeline's default
    uncertain-pixel band. Alpha-expansion runs half as often (it is slow).

    Parameters
    ----------
    terms : EnergyTerms
        Without inter-frame ties.
    repeats : int

    Returns
    -------
    dict of str -> dict
        By solver: ``ms``, ``energy`` and both as a ratio to single-scale expansion
        (``time_ratio_vs_baseline``, ``energy_ratio_vs_baseline``).
    """
    from pcseg.crf.solvers import solve
    from pcseg.pipeline import LabelConfig
    band = LabelConfig().band_px
    rows = {}
    for name, solver, levels in (("icm multi-scale", "icm", 3),
                                 ("icm single-scale", "icm", 1),
                                 ("expansion multi-scale", "expansion", 3),
                                 ("expansion single-scale (baseline)", "expansion", 1)):
        reps = max(1, repeats // 2) if solver == "expansion" else repeats
        ms, res = median_ms(lambda solver=solver, levels=levels: solve(
            terms, solver, levels, band_px=band), reps)
        rows[name] = {"ms": ms, "energy": res.energy}
    base = rows["expansion single-scale (baseline)"]
    for r in rows.values():
        r["time_ratio_vs_baseline"] = r["ms"] / base["ms"]
        r["energy_ratio_vs_baseline"] = r["energy"] / base["energy"]
    return rows


def normals_baseline(frame: Frame, cloud: OrganizedCloud, repeats: int) -> dict[str, float]:
    """Legacy Open3D KD-tree normals against the organized normal map on the same points.

    Parameters
    ----------
    frame : Frame
    cloud : OrganizedCloud
        The frame's cloud (its valid points get KD-tree normals).
    repeats : int
        Runs of the organized map (half as many of the KD-tree).

    Returns
    -------
    dict of str -> float
        ``organized_ms``, ``legacy_estimate_normals_ms``, ``speedup`` and
        ``median_angle_between_deg``.
    """
    import open3d as o3d

    from pcseg.cloud.organized import organized_cloud
    pts = cloud.points[cloud.valid].astype(np.float64)

    def legacy() -> np.ndarray:
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
        pc.orient_normals_towards_camera_location(np.zeros(3))
        return np.asarray(pc.normals)

    organized_ms, _ = median_ms(lambda: organized_cloud(frame.depth_m, frame.intrinsics),
                                repeats)
    legacy_ms, n_legacy = median_ms(legacy, max(1, repeats // 2))
    cos = np.abs(np.einsum("nc,nc->n", n_legacy, cloud.normals[cloud.valid]))
    return {"organized_ms": organized_ms, "legacy_estimate_normals_ms": legacy_ms,
            "speedup": legacy_ms / organized_ms,
            "median_angle_between_deg": float(np.degrees(np.arccos(np.clip(np.median(cos), 0,
                                                                               1))))}


def densecrf_baseline(frame: Frame, terms: EnergyTerms, repeats: int) -> dict[str, Any]:
    """pydensecrf2 (5 mean-field steps) on the same unaries, if it is installed.

    Parameters
    ----------
    frame : Frame
        Its colours drive the bilateral kernel.
    terms : EnergyTerms
    repeats : int
        Twice the runs made.

    Returns
    -------
    dict
        ``available`` False and a ``note``; or ``available`` True, ``ms`` and ``energy``
        (pcseg's energy of the dense CRF's labels).
    """
    try:
        import pydensecrf.densecrf as dcrf
    except ImportError:
        return {"available": False, "note": "pydensecrf2 not installed (pip install pcseg[bench])"}
    h, w = terms.shape
    k = terms.n_labels
    u = terms.unary - terms.unary.min(axis=2, keepdims=True)
    u = np.ascontiguousarray(u.transpose(2, 0, 1).reshape(k, -1), dtype=np.float32)

    def run() -> np.ndarray:
        d = dcrf.DenseCRF2D(w, h, k)
        d.setUnaryEnergy(u)
        d.addPairwiseGaussian(sxy=3, compat=3)
        d.addPairwiseBilateral(sxy=60, srgb=10, rgbim=np.ascontiguousarray(frame.color),
                               compat=5)
        return np.argmax(np.array(d.inference(5)), axis=0).reshape(h, w)

    from pcseg.crf.energy import energy
    ms, labels = median_ms(run, max(1, repeats // 2))
    # Scored with pcseg's energy, to set it beside the CRF solvers' (its own model differs).
    return {"available": True, "ms": ms, "energy": energy(labels.astype(np.int32), terms)}


def scaling(frame: Frame, model_cfg: LabelConfig, repeats: int) -> dict[str, dict]:
    """Solve time against K and against pyramid levels; the cost of each energy term.

    Parameters
    ----------
    frame : Frame
        A 640x480 synthetic frame.
    model_cfg : LabelConfig
        Not used: the figures are for the default configuration with K varied.
    repeats : int

    Returns
    -------
    dict
        ``vs_K`` (K -> ms), ``vs_levels`` (levels -> ms), ``terms_ms`` (term -> ms).
    """
    from pcseg.cloud.organized import organized_cloud
    from pcseg.crf import models
    from pcseg.crf.energy import LabelTie, tie_unary
    from pcseg.crf.features import compute_features
    from pcseg.crf.pairwise import pairwise_weights
    from pcseg.crf.solvers import solve
    from pcseg.pipeline import LabelConfig, build_terms
    cloud = organized_cloud(frame.depth_m, frame.intrinsics)
    fe = compute_features(frame.color, cloud)
    out: dict[str, dict] = {"vs_K": {}, "vs_levels": {}, "terms_ms": {}}
    for k in (2, 3, 5, 8, 12):
        model, init = models.kmeans_init(fe.lab, fe.normals, fe.valid, k)
        terms = build_terms(fe, model, LabelConfig(segments=k))
        out["vs_K"][k], _ = median_ms(lambda terms=terms: solve(terms, "icm", 3), repeats)
    model, init = models.kmeans_init(fe.lab, fe.normals, fe.valid, 5)
    terms = build_terms(fe, model, LabelConfig())
    for levels in (1, 2, 3, 4, 5):
        out["vs_levels"][levels], _ = median_ms(
            lambda levels=levels: solve(terms, "icm", levels), repeats)
    out["terms_ms"]["unary (colour+normal Gaussians)"], _ = median_ms(
        lambda: model.unaries(fe), repeats)
    out["terms_ms"]["pairwise (region/LBP weights)"], _ = median_ms(
        lambda: pairwise_weights(fe, LabelConfig()), repeats)
    out["terms_ms"]["inter-frame tie (as unary)"], _ = median_ms(
        lambda: tie_unary(LabelTie(init, 3.0), 5), repeats)
    return out


def run_bench(threads: int, repeats: int, quick: bool) -> dict[str, Any]:
    """Every measurement of ``pcseg bench``.

    Sequence mode is measured first, while the process is fresh, as ``pcseg sequence``
    runs; then each frame of :func:`bench_frames`; then (not ``quick``) :func:`scaling`.

    Parameters
    ----------
    threads : int
        OpenCV's thread count (set here) and the count recorded; numpy's, numba's and
        Open3D's are the caller's to set before importing this module.
    repeats : int
        Runs per median (at most 3 when ``quick``).
    quick : bool
        640x480 frames only, 15 sequence frames instead of 40, no scaling figures.

    Returns
    -------
    results : dict
        ``threads``, ``repeats``, ``numba`` (compiled kernels in use), ``sequence``
        (:func:`sequence_times`), ``frames`` (by name: ``pixels``, ``stages_ms``,
        ``solvers``, ``normals``, ``densecrf``), ``scaling`` (not ``quick``) and
        ``peak_rss_mb``; JSON-serializable, and what :func:`results_table` reads.
    """
    from pcseg.pipeline import LabelConfig
    cv2.setNumThreads(threads)
    repeats = min(repeats, 3) if quick else repeats
    config = LabelConfig()
    results: dict[str, Any] = {"threads": threads, "repeats": repeats,
                               "numba": compiled.AVAILABLE, "frames": {}}
    log.info("bench: sequence mode")
    results["sequence"] = sequence_times(15 if quick else 40, config)
    for name, frame, read in bench_frames(quick):
        log.info("bench: %s", name)
        stages, terms, cloud, fe, model = stage_times(frame, read, repeats, config)
        results["frames"][name] = {
            "pixels": int(frame.depth_m.size), "stages_ms": stages,
            "solvers": solver_comparison(terms.with_ties([]), repeats),
            "normals": normals_baseline(frame, cloud, repeats),
            "densecrf": densecrf_baseline(frame, terms, repeats)}
    if not quick:
        from pcseg import synth
        f = next(iter(synth.make_sequence(0, 1))).frame
        results["scaling"] = scaling(f, config, repeats)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return results


def results_table(results: dict[str, Any]) -> str:
    """The results of :func:`run_bench` as the text table ``pcseg bench`` prints.

    Parameters
    ----------
    results : dict
        As :func:`run_bench` returns it (or read back from its JSON).

    Returns
    -------
    str
        Stage medians per frame, then per frame its solvers and baselines, sequence mode,
        the scaling figures when present, peak memory and the camera-rate budget; no
        final newline.
    """
    out = []
    frames = results["frames"]
    names = list(frames)
    stages = list(dict.fromkeys(s for f in frames.values() for s in f["stages_ms"]))
    out.append("median ms per stage (sequence mode: warm model, previous labels; "
               f"{results['threads']} thread(s), {results['repeats']} repeats)")
    out.append(f"{'stage':<26}" + "".join(f"{n:>20}" for n in names))
    for s in stages:
        out.append(f"{s:<26}" + "".join(
            f"{frames[n]['stages_ms'].get(s, float('nan')):>20.1f}" for n in names))
    for n in names:
        out.append(f"\nsolvers on {n}:")
        for sname, r in frames[n]["solvers"].items():
            out.append(f"  {sname:<36} {r['ms']:>9.1f} ms  energy {r['energy']:>14.1f}  "
                       f"time x{r['time_ratio_vs_baseline']:.3f}  "
                       f"energy x{r['energy_ratio_vs_baseline']:.5f}")
        nb = frames[n]["normals"]
        out.append(f"  normals: organized {nb['organized_ms']:.1f} ms vs legacy "
                   f"estimate_normals {nb['legacy_estimate_normals_ms']:.1f} ms "
                   f"(x{nb['speedup']:.1f} faster; median angle between "
                   f"{nb['median_angle_between_deg']:.1f} deg)")
        dc = frames[n]["densecrf"]
        out.append("  dense CRF (pydensecrf2, 5 mean-field steps): " + (
            f"{dc['ms']:.1f} ms, pcseg energy of its labels {dc['energy']:.1f}"
            if dc["available"] else dc["note"]))
    if "sequence" in results:
        sq = results["sequence"]
        out.append(f"\nsequence mode, {sq['frames']} consecutive frames of {sq['source']} "
                   "(warped cliques, ICM; medians over frames 2..n):")
        for name in ("3 levels", "--warm-levels 1"):
            r = sq[name]
            out.append(f"  {name:<16} label_frame {r['label_frame_ms']:6.1f} ms  whole step "
                       f"{r['step_ms']:6.1f} ms  (" + ", ".join(
                           f"{k} {v:.1f}" for k, v in r["stages_ms"].items())
                       + f")  energy {r['energy']:.0f}  flicker {100 * r['flicker']:.2f} %")
    if "scaling" in results:
        sc = results["scaling"]
        out.append("\nscaling (ICM multi-scale solve, 640x480 synthetic):")
        out.append("  vs K:      " + ", ".join(f"K={k}: {v:.1f} ms"
                                               for k, v in sc["vs_K"].items()))
        out.append("  vs levels: " + ", ".join(f"{k}: {v:.1f} ms"
                                               for k, v in sc["vs_levels"].items()))
        out.append("  terms:     " + ", ".join(f"{k} {v:.1f} ms"
                                               for k, v in sc["terms_ms"].items()))
        px = {n: f["stages_ms"]["total (no read/export)"] / f["pixels"] * 1e6
              for n, f in frames.items() if n.startswith("synth")}
        out.append("  ns per pixel (total): " + ", ".join(f"{n}: {v:.0f}"
                                                          for n, v in px.items()))
    budget = ""
    if "sequence" in results:
        budget = (f"; 33 ms budget vs sequence-mode label_frame "
                  f"{results['sequence']['3 levels']['label_frame_ms']:.1f} ms (whole step "
                  f"{results['sequence']['3 levels']['step_ms']:.1f} ms)")
    out.append(f"\npeak RSS {results['peak_rss_mb']:.0f} MiB; compiled kernels: "
               f"{results['numba']}{budget}")
    return "\n".join(out)
