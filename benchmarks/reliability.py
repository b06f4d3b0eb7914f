"""Hostile cases against the ``pcseg`` commands, each a subprocess with a timeout: the table.

Every class of issue 12 is tried as a new user (and a hostile manifest author) would:
mixed runs in one output folder, frame numbering and order, resume that trusts stale
results, work before checks and unbounded work, crashes and tracebacks, input accepted
silently, and kills / interrupts at moments spread over a run of ``label``, ``sequence``
and ``batch``. Each case is one or more ``python -m pcseg ...`` processes run in a fresh
folder; its outcome is the first that applies of:

- ``hang``: a step ran past its timeout;
- ``crash``: a step died of a signal it was not sent, or a native stack dump;
- ``traceback``: a Python traceback on stderr;
- ``data lost``: a file that was there before (the user's, a complete earlier output) is
  gone or changed when it should not be;
- ``mixed or partial folder``: an output folder that holds files of two runs, or of an
  unfinished run without saying so (summary.json missing, not ``complete`` /
  ``interrupted``, files it does not list, fewer label files than frames);
- ``wrong result``: a step that should have been refused succeeded (accepted silently),
  a rerun that kept a stale result, labels that differ from an uninterrupted run,
  Infinity / NaN in a JSON output;
- ``other failure``: an exit status or a message that is not the expected one (an error
  of more than one line, exit 1 where 0 or 2 was due);
- ``clear error``: refused with exit 2 and one line, as expected;
- ``correct result``: done (or interrupted cleanly) and the folder checks pass.

Inputs are small (frames downsampled to 160 x 120, 4-frame sequences, one segment level
less) so that the ~160 cases take a few minutes on two cores. Usage::

    python benchmarks/reliability.py                # markdown table, per-class table
    python benchmarks/reliability.py --json out.json --workers 2
    python benchmarks/reliability.py --only kill --list    # names of the cases
    python benchmarks/reliability.py --mounts       # + read-only / full tmpfs (root)
    python benchmarks/reliability.py --ray          # + SIGTERM under --engine ray

The case list is deterministic (seeded); kill moments are fractions of the measured
duration of an uninterrupted run of the same command.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import random
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data_samples"
NYU = SAMPLES / "nyu_0001"
SEVEN = SAMPLES / "sevenscenes_3"

OUTCOMES = ["clear error", "correct result", "wrong result", "other failure", "traceback",
            "hang", "crash", "mixed or partial folder", "data lost"]
CLASSES = ["control", "mixed folders", "numbering and order", "stale resume",
           "unbounded work", "crashes and tracebacks", "accepted silently", "kill / interrupt",
           "fuzz"]
NOISE = ("INFO ", "DEBUG ", "WARNING ", "[Open3D", "FEngine", "Vulkan", "Using 'soft'",
         "Backend feature", "Selected physical", "\x1b[")
FAST = ["--segments", "3", "--levels", "2", "--rounds", "1", "--no-render"]


# --------------------------------------------------------------------------- steps and cases

@dataclass
class Step:
    """One ``python -m pcseg ARGS`` process of a case.

    ``expect``: ``ok`` (exit 0), ``error`` (exit 2, one line), ``fail`` (exit 1, one
    line), ``interrupt`` (exit 130 / 143 with one line, or killed by the signal sent, or
    0 when it finished first), ``any`` (0, 1 or 2, one line when not 0).
    """

    args: list
    expect: str = "ok"
    signal: int | None = None
    after_s: float | None = None
    rlimits: dict = field(default_factory=dict)
    timeout_s: float | None = None
    cwd: Path | None = None
    before: Callable[[], None] | None = None


@dataclass
class Result:
    rc: int | None
    stderr: str
    seconds: float
    timed_out: bool = False


@dataclass
class Case:
    name: str
    klass: str
    build: Callable[[Path], list[Step]]
    check: Callable[[Path, list[Result]], str | None] | None = None
    needs: str | None = None  # "mounts" or "ray": opt-in
    outcome: str = ""
    detail: str = ""
    seconds: float = 0.0


def _arg(a) -> str | bytes:
    return a if isinstance(a, bytes) else str(a)


def run_step(step: Step, cwd: Path, timeout_s: float) -> Result:
    if step.before:
        step.before()
    limits = dict(step.rlimits)

    def preexec():
        os.setsid()  # its own process group: a kill reaches the workers too
        # A shell's background job ignores SIGINT, and so would the child: then Python
        # installs no KeyboardInterrupt and the SIGINT cases would test nothing.
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        for name, value in limits.items():
            resource.setrlimit(getattr(resource, name), (value, value))

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "pcseg", *map(_arg, step.args)],
                            cwd=step.cwd or cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, preexec_fn=preexec, env=env)
    err_chunks: list[bytes] = []
    reader = threading.Thread(target=lambda: err_chunks.append(proc.stderr.read()), daemon=True)
    reader.start()
    timed_out = False
    if step.signal is not None:
        try:
            proc.wait(timeout=step.after_s or 0.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, step.signal)
    try:
        proc.wait(timeout=step.timeout_s or timeout_s)
    except subprocess.TimeoutExpired:
        timed_out = True
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    if step.signal == signal.SIGKILL:
        # SIGKILL reaches only the process; its workers (batch) would linger otherwise
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
    reader.join(timeout=10)
    err = b"".join(err_chunks).decode("utf-8", "replace")
    return Result(proc.returncode, err, time.monotonic() - t0, timed_out)


def message_lines(stderr: str) -> list[str]:
    """stderr without log records and Open3D's start-up chatter."""
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.lstrip().startswith(NOISE)
            and not ln.startswith(("  ", "\t"))]


def step_outcome(step: Step, r: Result) -> tuple[str | None, str]:
    """The outcome a step forces (hang, crash, traceback, wrong, other), or None."""
    if r.timed_out:
        return "hang", f"no exit after {r.seconds:.0f} s"
    if "Traceback (most recent call last)" in r.stderr or "Fatal Python error" in r.stderr:
        tail = [ln for ln in r.stderr.splitlines() if ln.strip()][-1:]
        return "traceback", tail[0][:200] if tail else ""
    sent = step.signal
    if r.rc is not None and r.rc < 0 and -r.rc != sent:
        return "crash", f"killed by signal {-r.rc}"
    if r.rc in (134, 139) or "*** SIG" in r.stderr or "Stack trace" in r.stderr:
        return "crash", f"exit {r.rc}"
    lines = message_lines(r.stderr)
    one = len(lines) <= 1
    text = lines[-1][:200] if lines else ""
    if step.expect == "ok":
        if r.rc != 0:
            return "other failure", f"exit {r.rc}: {text}"
    elif step.expect == "error":
        if r.rc == 0:
            return "wrong result", "accepted (exit 0)"
        if r.rc != 2 or not one or not lines:
            return "other failure", f"exit {r.rc}, {len(lines)} lines: {text}"
    elif step.expect == "fail":
        if r.rc not in (1, 2) or not one:
            return "other failure", f"exit {r.rc}, {len(lines)} lines: {text}"
    elif step.expect == "interrupt":
        if r.rc in (130, 143):
            if not one:
                return "other failure", f"exit {r.rc}, {len(lines)} lines: {text}"
        elif not (r.rc == 0 or (r.rc is not None and r.rc < 0 and -r.rc == sent)):
            return "other failure", f"exit {r.rc} after signal {sent}: {text}"
    elif step.expect == "any":
        if r.rc not in (0, 1, 2) or (r.rc and not one):
            return "other failure", f"exit {r.rc}, {len(lines)} lines: {text}"
    return None, ""


def non_finite_json(folder: Path) -> str | None:
    for path in folder.rglob("*.json"):
        try:
            text = path.read_text(errors="replace")
        except OSError:
            continue
        if "Infinity" in text or "NaN" in text:
            return f"{path.name} holds Infinity or NaN"
    return None


def run_case(case: Case, base: Path, timeout_s: float) -> Case:
    d = Path(tempfile.mkdtemp(prefix=case.name.replace("/", "_")[:40] + "-", dir=base))
    t0 = time.monotonic()
    try:
        steps = case.build(d)
        results = []
        for step in steps:
            r = run_step(step, d, timeout_s)
            results.append(r)
            outcome, detail = step_outcome(step, r)
            if outcome:
                case.outcome, case.detail = outcome, f"step {len(results)}: {detail}"
                return case
        if case.check:
            verdict = case.check(d, results)
            if verdict:
                case.outcome, _, case.detail = verdict.partition(": ")
                return case
        bad = non_finite_json(d)
        if bad:
            case.outcome, case.detail = "wrong result", bad
            return case
        last = steps[-1].expect
        case.outcome = "clear error" if last == "error" else "correct result"
        rc = results[-1].rc
        case.detail = f"exit {rc}" + (f": {message_lines(results[-1].stderr)[-1][:160]}"
                                      if rc and message_lines(results[-1].stderr) else "")
    except Exception as exc:  # the harness itself: reported, never hidden
        case.outcome, case.detail = "other failure", f"harness: {type(exc).__name__}: {exc}"
    finally:
        case.seconds = time.monotonic() - t0
        shutil.rmtree(d, ignore_errors=True)
    return case


# --------------------------------------------------------------------------- inputs

def png_header(width: int, height: int, bit_depth: int = 8, color_type: int = 2) -> bytes:
    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(b"\0" * 65536)) + chunk(b"IEND", b""))


def cam_json(path: Path, w: int, h: int, fx: float, fy: float, cx: float, cy: float,
             k22: float = 1.0, skew: float = 0.0) -> Path:
    path.write_text(json.dumps({"width": w, "height": h, "intrinsic_matrix":
                                [fx, 0, 0, skew, fy, 0, cx, cy, k22]}))
    return path


class Inputs:
    """The small read-only inputs every case shares (made once)."""

    def __init__(self, root: Path):
        self.root = root
        f = root / "frame"
        f.mkdir(parents=True)
        color = cv2.imread(str(NYU / "rgb.png"))
        depth = cv2.imread(str(NYU / "depth_filled.png"), cv2.IMREAD_UNCHANGED)
        self.color, self.depth = f / "c.png", f / "d.png"
        cv2.imwrite(str(self.color), cv2.resize(color, (160, 120), interpolation=cv2.INTER_AREA))
        cv2.imwrite(str(self.depth), depth[2::4, 2::4])
        self.cam = cam_json(f / "cam.json", 160, 120, 518.8579 / 4, 519.4696 / 4,
                            (325.5824 + 0.5) / 4 - 0.5, (253.7362 + 0.5) / 4 - 0.5)
        self.frame = ["--color", self.color, "--depth", self.depth, "--depth-scale", "10000",
                      "--intrinsics", self.cam]
        # a 4-frame 7-Scenes sequence at 160 x 120 in the folders layout
        self.seq_frames = []
        for k in range(4):
            src = k % 3
            c = cv2.imread(str(SEVEN / f"frame-00000{src}.color.jpg"))
            dd = cv2.imread(str(SEVEN / f"frame-00000{src}.depth.png"), cv2.IMREAD_UNCHANGED)
            self.seq_frames.append((cv2.resize(c, (160, 120), interpolation=cv2.INTER_AREA),
                                    dd[2::4, 2::4]))
        self.seq = self.make_seq(root / "seq")
        self.seq_cam = cam_json(root / "seq_cam.json", 160, 120, 585 / 4, 585 / 4,
                                320.5 / 4 - 0.5, 240.5 / 4 - 0.5)

    def make_seq(self, folder: Path, n: int = 4) -> Path:
        (folder / "rgb").mkdir(parents=True)
        (folder / "depth").mkdir()
        for k, (c, dd) in enumerate(self.seq_frames[:n]):
            cv2.imwrite(str(folder / "rgb" / f"{k:06d}.png"), c)
            cv2.imwrite(str(folder / "depth" / f"{k:06d}.png"), dd)
        return folder

    def seq_args(self, folder: Path | None = None) -> list:
        return [folder or self.seq, "--format", "folders", "--color-glob", "rgb/*.png",
                "--depth-glob", "depth/*.png", "--depth-scale", "1000", "--intrinsics",
                self.seq_cam, "--no-progress", *FAST]

    def make_tum(self, folder: Path, shuffled: bool = False, outside: Path | None = None
                 ) -> Path:
        (folder / "rgb").mkdir(parents=True)
        (folder / "depth").mkdir()
        rgb, dep = [], []
        for k, (c, dd) in enumerate(self.seq_frames[:3]):
            t = 1305031102.0 + k / 30
            cv2.imwrite(str(folder / "rgb" / f"{t:.6f}.png"), c)
            cv2.imwrite(str(folder / "depth" / f"{t:.6f}.png"), (dd.astype(np.uint32) * 5)
                        .clip(0, 65535).astype(np.uint16))
            rgb.append(f"{t:.6f} rgb/{t:.6f}.png")
            dep.append(f"{t:.6f} depth/{t:.6f}.png")
        if outside is not None:  # the first colour image lives outside the folder
            outside.mkdir(parents=True, exist_ok=True)
            shutil.move(folder / rgb[0].split()[1], outside / "x.png")
            rel = os.path.relpath(outside / "x.png", folder)
            rgb[0] = f"{rgb[0].split()[0]} {rel}"
        if shuffled:
            rgb = [rgb[1], rgb[0], rgb[2]]
            dep = [dep[2], dep[0], dep[1]]
        (folder / "rgb.txt").write_text("# color images\n" + "\n".join(rgb) + "\n")
        (folder / "depth.txt").write_text("# depth maps\n" + "\n".join(dep) + "\n")
        return folder


# --------------------------------------------------------------------------- folder checks

def summary(out: Path) -> dict | None:
    try:
        return json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def _listed(value, names: set) -> None:
    if isinstance(value, str):
        names.add(value.split("/")[0])
    elif isinstance(value, dict):
        for v in value.values():
            _listed(v, names)
    elif isinstance(value, list):
        for v in value:
            _listed(v, names)


def leftovers(out: Path) -> list[str]:
    return [p.name for p in out.parent.glob(f".{out.name}.pcseg-*")]


def frame_folder(out: Path, absent_ok: bool = True) -> str | None:
    """None when ``out`` is absent (if allowed) or one complete run of pcseg label."""
    if not out.exists():
        return None if absent_ok else "mixed or partial folder: no output"
    s = summary(out)
    if s is None:
        return "mixed or partial folder: no readable summary.json"
    if s.get("status") != "complete":
        return f"mixed or partial folder: status {s.get('status')!r}"
    listed = {"summary.json"}
    _listed(s.get("outputs", {}), listed)
    extra = sorted(p.name for p in out.iterdir() if p.name not in listed)
    if extra:
        return f"mixed or partial folder: not in the summary: {', '.join(extra[:4])}"
    regions = s.get("outputs", {}).get("regions")
    if (out / "regions").is_dir():
        n = len(list((out / "regions").iterdir()))
        if not isinstance(regions, list) or len(regions) != n:
            return f"mixed or partial folder: {n} region files, summary lists " \
                   f"{len(regions) if isinstance(regions, list) else 'none'}"
    return None


def sequence_folder(out: Path, absent_ok: bool = True) -> str | None:
    if not out.exists():
        return None if absent_ok else "mixed or partial folder: no output"
    s = summary(out)
    if s is None:
        return "mixed or partial folder: no readable summary.json"
    if s.get("status") not in ("complete", "interrupted"):
        return f"mixed or partial folder: status {s.get('status')!r}"
    frames = s.get("frames", [])
    n_labels = len(list((out / "labels").glob("*.png"))) if (out / "labels").is_dir() else 0
    if n_labels != len(frames):
        return f"mixed or partial folder: {n_labels} label files for {len(frames)} frames"
    return None


def tree_hash(folder: Path, pattern: str = "*.png") -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob(pattern)) if p.is_file()}


def snapshot(folder: Path) -> dict[str, str]:
    return tree_hash(folder, "*") if folder.exists() else {}


def intact(d: Path, name: str, before: dict) -> str | None:
    now = snapshot(d / name)
    if now != before:
        return f"data lost: {name}/ changed ({len(before)} files before, {len(now)} after)"
    return None


# --------------------------------------------------------------------------- the cases

def make_cases(inp: Inputs, durations: dict[str, float], seed: int = 0) -> list[Case]:
    rng = random.Random(seed)
    cases: list[Case] = []
    F, S = inp.frame, inp.seq_args

    def add(name, klass, build, check=None, needs=None):
        cases.append(Case(name, klass, build, check, needs))

    def steps(*s):
        return lambda d: list(s)

    # ---- control: valid runs give complete folders
    add("control/label", "control", steps(Step(["label", *F, *FAST, "--out", "out"])),
        lambda d, r: frame_folder(d / "out", absent_ok=False))
    add("control/label-per-region", "control",
        steps(Step(["label", *F, *FAST, "--per-region", "--min-region-points", "50",
                    "--out", "out"])), lambda d, r: frame_folder(d / "out", absent_ok=False))
    add("control/label-structure", "control",
        steps(Step(["label", *F, "--labels", "structure", "--levels", "2", "--no-render",
                    "--out", "out"])), lambda d, r: frame_folder(d / "out", absent_ok=False))
    add("control/sequence", "control", steps(Step(["sequence", *S(), "--out", "out"])),
        lambda d, r: sequence_folder(d / "out", absent_ok=False))
    add("control/tum", "control",
        lambda d: [Step(["sequence", inp.make_tum(d / "tum"), "--no-progress", *FAST,
                         "--out", "out"])],
        lambda d, r: sequence_folder(d / "out", absent_ok=False))

    # ---- mixed runs in one folder
    def rerun_check(d, r):
        return frame_folder(d / "out", absent_ok=False) or (
            f"mixed or partial folder: leftovers {leftovers(d / 'out')}"
            if leftovers(d / "out") else None)

    add("mixed/per-region-then-without", "mixed folders", steps(
        Step(["label", *F, *FAST, "--segments", "8", "--per-region", "--min-region-points",
              "20", "--out", "out"]),
        Step(["label", *F, *FAST, "--segments", "2", "--out", "out"])), rerun_check)
    add("mixed/structure-then-segments", "mixed folders", steps(
        Step(["label", *F, "--labels", "structure", "--levels", "2", "--no-render",
              "--out", "out"]),
        Step(["label", *F, *FAST, "--out", "out"])),
        lambda d, r: rerun_check(d, r) or (
            "mixed or partial folder: structure files survived"
            if (d / "out" / "structure.glb").exists() or (d / "out" / "legend.json").exists()
            else None))
    add("mixed/same-run-twice", "mixed folders", steps(
        Step(["label", *F, *FAST, "--out", "out"]), Step(["label", *F, *FAST, "--out", "out"])),
        rerun_check)
    add("mixed/sequence-fewer-frames", "mixed folders", steps(
        Step(["sequence", *S(), "--every", "1", "--out", "out"]),
        Step(["sequence", *S(), "--max-frames", "2", "--out", "out"])),
        lambda d, r: sequence_folder(d / "out", absent_ok=False) or (
            "mixed or partial folder: frames/ of the earlier run survived"
            if (d / "out" / "frames").exists() else None))

    def user_folder(d: Path, name: str = "mine") -> dict:
        (d / name).mkdir(exist_ok=True)
        (d / name / "notes.txt").write_text("my notes\n")
        (d / name / "photo.png").write_bytes(inp.color.read_bytes())
        return snapshot(d / name)

    snap: dict[str, dict] = {}

    def user_out(d):
        snap[str(d)] = user_folder(d)
        return [Step(["label", *F, *FAST, "--out", "mine"], expect="error")]
    add("mixed/non-pcseg-out-refused", "mixed folders", user_out,
        lambda d, r: intact(d, "mine", snap[str(d)]))

    def user_out_overwrite(d):
        user_folder(d)
        return [Step(["label", *F, *FAST, "--overwrite", "--out", "mine"])]
    add("mixed/non-pcseg-out-overwrite", "mixed folders", user_out_overwrite,
        lambda d, r: frame_folder(d / "mine", absent_ok=False))

    def cwd_out(d):
        snap[str(d)] = user_folder(d)
        return [Step(["label", *F, *FAST, "--out", "."], expect="error", cwd=d / "mine")]
    add("mixed/out-is-cwd-with-files", "mixed folders", cwd_out,
        lambda d, r: intact(d, "mine", snap[str(d)]))

    def out_file(d):
        (d / "out").write_text("not a folder")
        return [Step(["label", *F, *FAST, "--out", "out"], expect="error")]
    add("mixed/out-is-a-file", "mixed folders", out_file,
        lambda d, r: None if (d / "out").read_text() == "not a folder" else "data lost: out")

    def out_under_file(d):
        (d / "f").write_text("x")
        return [Step(["label", *F, *FAST, "--out", "f/out"], expect="error")]
    add("mixed/out-under-a-file", "mixed folders", out_under_file)

    def out_is_input(d):
        seq = inp.make_seq(d / "seq")
        snap[str(d)] = snapshot(seq)
        return [Step(["sequence", *S(seq), "--out", seq], expect="error")]
    add("mixed/sequence-out-is-its-input", "mixed folders", out_is_input,
        lambda d, r: intact(d, "seq", snap[str(d)]))

    def out_inside_input(d):
        seq = inp.make_seq(d / "seq")
        return [Step(["sequence", *S(seq), "--out", seq / "out"], expect="any"),
                Step(["sequence", *S(seq), "--out", seq / "out"], expect="any")]
    add("mixed/sequence-out-inside-input", "mixed folders", out_inside_input,
        lambda d, r: sequence_folder(d / "seq" / "out"))

    def empty_out(d):
        (d / "out").mkdir()
        return [Step(["label", *F, *FAST, "--out", "out"])]
    add("mixed/empty-existing-out", "mixed folders", empty_out,
        lambda d, r: frame_folder(d / "out", absent_ok=False))

    # ---- numbering and order
    def corrupt_middle(d):
        seq = inp.make_seq(d / "seq")
        (seq / "rgb" / "000001.png").write_bytes(b"\x89PNG garbage")
        return [Step(["sequence", *S(seq), "--out", "out"])]

    def names_are(expected):
        def check(d, r):
            bad = sequence_folder(d / "out", absent_ok=False)
            if bad:
                return bad
            stems = sorted(p.stem for p in (d / "out" / "labels").glob("*.png"))
            if not all(any(e in s for e in expected) for s in stems) or len(stems) != len(
                    expected):
                return f"wrong result: label files {stems}; expected the frames {expected}"
            return None
        return check
    add("numbering/corrupt-middle-frame", "numbering and order", corrupt_middle,
        names_are(["000000", "000002", "000003"]))

    def smaller_middle(d):
        seq = inp.make_seq(d / "seq")
        c, dd = inp.seq_frames[2]
        cv2.imwrite(str(seq / "rgb" / "000002.png"), c[:60, :80])
        cv2.imwrite(str(seq / "depth" / "000002.png"), dd[:60, :80])
        return [Step(["sequence", *S(seq), "--out", "out"])]
    add("numbering/smaller-middle-frame", "numbering and order", smaller_middle,
        lambda d, r: names_are(["000000", "000001", "000003"])(d, r) or (
            None if len((summary(d / "out") or {}).get("skipped", [])) == 1
            else "wrong result: the smaller frame is not counted as skipped"))
    add("numbering/start-2", "numbering and order",
        steps(Step(["sequence", *S(), "--start", "2", "--out", "out"])),
        names_are(["000002", "000003"]))

    def tum_unordered(d):
        return [Step(["sequence", inp.make_tum(d / "tum", shuffled=True), "--no-progress",
                      *FAST, "--out", "out"])]

    def time_ordered(d, r):
        bad = sequence_folder(d / "out", absent_ok=False)
        if bad:
            return bad
        ts = [f.get("timestamp") for f in summary(d / "out").get("frames", [])]
        if ts != sorted(ts):
            return f"wrong result: frames labeled out of time order {ts}"
        if "order" not in r[-1].stderr.lower() and "sort" not in r[-1].stderr.lower():
            return "wrong result: no warning that the list was not in time order"
        return None
    add("numbering/tum-list-not-in-time-order", "numbering and order", tum_unordered,
        time_ordered)

    def all_bad(d):
        seq = inp.make_seq(d / "seq")
        for p in (seq / "rgb").iterdir():
            p.write_bytes(os.urandom(200))
        return [Step(["sequence", *S(seq), "--out", "out"], expect="error")]
    add("numbering/all-frames-bad", "numbering and order", all_bad,
        lambda d, r: "mixed or partial folder: output written" if (d / "out").exists() else None)

    def missing_depth(d):
        seq = inp.make_seq(d / "seq")
        (seq / "depth" / "000001.png").unlink()
        return [Step(["sequence", *S(seq), "--out", "out"], expect="any")]
    add("numbering/missing-depth-file", "numbering and order", missing_depth,
        lambda d, r: sequence_folder(d / "out"))

    # ---- stale resume (batch)
    def manifest(d: Path, rows: list[dict], name: str = "m.jsonl") -> Path:
        path = d / name
        path.write_text("".join(json.dumps(r) + "\n" for r in rows))
        return path

    def records(out: Path, item: str) -> list[dict]:
        try:
            lines = (out / "results.jsonl").read_text().splitlines()
        except OSError:
            return []
        recs = []
        for ln in lines:
            with contextlib.suppress(ValueError):
                rec = json.loads(ln)
                if rec.get("id") == item:
                    recs.append(rec)
        return recs

    seq_row = {"kind": "sequence", "format": "folders", "color_glob": "rgb/*.png",
               "depth_glob": "depth/*.png", "depth_scale": 1000, "intrinsics": str(inp.seq_cam),
               "segments": 3, "levels": 2, "rounds": 1, "no_render": True}
    frame_row = {"color": str(inp.color), "depth": str(inp.depth), "depth_scale": 10000,
                 "intrinsics": str(inp.cam), "segments": 3, "levels": 2, "rounds": 1,
                 "no_render": True}
    B = ["--no-progress", "--workers", "1"]

    def reran(item: str, before: int):
        def check(d, r):
            n = len(records(d / "out", item))
            if n <= before:
                return "wrong result: the rerun kept the stale result"
            return None
        return check

    def outside_tum(d):
        tum = inp.make_tum(d / "tum", outside=d / "other")
        m = manifest(d, [{"id": "t", "input": str(tum), "kind": "sequence", **FASTROW}])

        def change():
            c = cv2.imread(str(d / "other" / "x.png"))
            cv2.imwrite(str(d / "other" / "x.png"), 255 - c)
        return [Step(["batch", m, "--out", "out", *B]),
                Step(["batch", m, "--out", "out", *B], before=change)]
    FASTROW = {"segments": 3, "levels": 2, "rounds": 1, "no_render": True}
    add("resume/tum-entry-outside-input-changed", "stale resume", outside_tum, reran("t", 1))

    def outside_glob(d):
        seq = inp.make_seq(d / "seq")
        (d / "in").mkdir()
        m = manifest(d, [{"id": "g", "input": str(d / "in"), **seq_row,
                          "color_glob": str(seq / "rgb" / "*.png"),
                          "depth_glob": str(seq / "depth" / "*.png")}])

        def change():
            c = cv2.imread(str(seq / "rgb" / "000000.png"))
            cv2.imwrite(str(seq / "rgb" / "000000.png"), 255 - c)
        return [Step(["batch", m, "--out", "out", *B], expect="any"),
                Step(["batch", m, "--out", "out", *B], expect="any", before=change)]

    def glob_check(d, r):
        if not records(d / "out", "g"):
            return None if all(x.rc == 2 for x in r) else "other failure: no record"
        return reran("g", 1)(d, r)
    add("resume/absolute-glob-outside-input-changed", "stale resume", outside_glob, glob_check)

    def corrupt_after_done(d):
        seq = inp.make_seq(d / "seq")
        m = manifest(d, [{"id": "s", "input": str(seq), **seq_row}])

        def corrupt():
            for p in (seq / "rgb").iterdir():
                p.write_bytes(b"garbage")
        return [Step(["batch", m, "--out", "out", *B]),
                Step(["batch", m, "--out", "out", *B], expect="fail", before=corrupt)]

    def no_done_folder(d, r):
        recs = records(d / "out", "s")
        if not recs or recs[-1].get("status") != "failed":
            return "wrong result: the corrupt rerun is not recorded failed"
        item_json = d / "out" / "items" / "s" / "item.json"
        if item_json.exists() and '"done"' in item_json.read_text():
            return "mixed or partial folder: items/s/ still says done"
        return None
    add("resume/done-item-input-turns-corrupt", "stale resume", corrupt_after_done,
        no_done_folder)

    def out_in_input(d):
        seq = inp.make_seq(d / "seq")
        m = manifest(d, [{"id": "s", "input": str(seq), **seq_row}])
        return [Step(["batch", m, "--out", seq / "batch-out", *B], expect="any"),
                Step(["batch", m, "--out", seq / "batch-out", *B], expect="any")]

    def kept_second(d, r):
        n = len(records(d / "seq" / "batch-out", "s"))
        if r[0].rc == 2:
            return None  # refused: fine
        return None if n == 1 else f"wrong result: {n} runs; the second should keep"
    add("resume/batch-out-inside-input", "stale resume", out_in_input, kept_second)

    def options_changed(d):
        m1 = manifest(d, [{"id": "f", **frame_row}], "a.jsonl")
        m2 = manifest(d, [{"id": "f", **frame_row, "segments": 4}], "b.jsonl")
        return [Step(["batch", m1, "--out", "out", *B]), Step(["batch", m2, "--out", "out", *B])]
    add("resume/options-changed-reruns", "stale resume", options_changed, reran("f", 1))

    def unchanged(d):
        m = manifest(d, [{"id": "f", **frame_row}])
        return [Step(["batch", m, "--out", "out", *B]), Step(["batch", m, "--out", "out", *B])]
    add("resume/unchanged-is-kept", "stale resume", unchanged,
        lambda d, r: None if len(records(d / "out", "f")) == 1
        else "wrong result: an unchanged item ran again")

    # ---- unbounded work and ranges: refused before any work
    bad_label = [
        ("--rounds", "1e9"), ("--rounds", "1000000000"), ("--rounds", "0"),
        ("--segments", "100000"), ("--segments", "0"), ("--levels", "1000"), ("--levels", "0"),
        ("--warm-levels", "0"), ("--warm-levels", "99"), ("--beta", "1e300"),
        ("--beta", "nan"), ("--beta", "inf"), ("--beta", "-1"), ("--beta2", "inf"),
        ("--beta3", "-0.5"), ("--eps", "nan"), ("--seed", "-1"),
        ("--seed", str(2 ** 64)), ("--depth-scale", "0"), ("--depth-scale", "-5"),
        ("--depth-scale", "nan"), ("--depth-scale", "1e300"), ("--depth-max", "0"),
        ("--depth-max", "1e300"), ("--depth-max", "nan"), ("--min-region-points", "0"),
        ("--max-walls", "0"), ("--max-walls", "1000"), ("--max-pixels", "0"),
        ("--solver", "magic"), ("--labels", "everything"),
    ]
    for flag, value in bad_label:
        add(f"range/label{flag}={value}", "unbounded work",
            steps(Step(["label", *F, *FAST, flag, value, "--out", "out"], expect="error",
                        timeout_s=60)))
    bad_sequence = [("--later-rounds", "1e8"), ("--later-rounds", "100000000"),
                    ("--max-frames", "0"), ("--start", "-1"), ("--every", "-1"),
                    ("--clique", "everything"), ("--format", "nope"),
                    ("--rounds", "1000000000")]
    for flag, value in bad_sequence:
        add(f"range/sequence{flag}={value}", "unbounded work",
            steps(Step(["sequence", *S(), flag, value, "--out", "out"], expect="error",
                       timeout_s=60)))
    bad_rows = [{"rounds": 1e18}, {"rounds": "1e18"}, {"segments": 10 ** 9},
                {"beta": "inf"}, {"beta": 1e300}, {"seed": -1}, {"later_rounds": 10 ** 8,
                                                                 "input": str(inp.seq)},
                {"levels": True}]
    for k, row in enumerate(bad_rows):
        def bad_manifest(d, row=row):
            r = {"id": "x", **frame_row, **row}
            if "input" in row:
                r = {"id": "x", **seq_row, **row}
            return [Step(["batch", manifest(d, [r]), "--out", "out", *B], expect="error",
                         timeout_s=60)]
        add(f"range/manifest-{k}-{next(iter(row))}", "unbounded work", bad_manifest,
            lambda d, r: "mixed or partial folder: output written"
            if (d / "out" / "items").exists() and any((d / "out" / "items").iterdir()) else None)

    huge = [("color png 30000x30000", "color", "c.png", png_header(30000, 30000)),
            ("depth png 46341x46341", "depth", "d.png", png_header(46341, 46341, 16, 0)),
            ("color pgm header", "color", "c.ppm", b"P6\n100000 100000\n255\n" + b"\0" * 100),
            ("depth pgm header", "depth", "d.pgm", b"P5\n70000 70000\n65535\n" + b"\0" * 100),
            ("color jpeg SOF", "color", "c.jpg",
             b"\xff\xd8\xff\xc0\x00\x11\x08\xff\xff\xff\xff\x03" + b"\0" * 64),
            ("depth npy header", "depth", "d.npy",
             b"\x93NUMPY\x01\x00v\x00{'descr': '<f4', 'fortran_order': False, 'shape': "
             b"(100000, 100000), }" + b" " * 50 + b"\n")]
    for label, which, name, data in huge:
        def huge_case(d, which=which, name=name, data=data):
            (d / name).write_bytes(data)
            files = {"color": inp.color, "depth": inp.depth, which: d / name}
            return [Step(["label", "--color", files["color"], "--depth", files["depth"],
                          "--depth-scale", "1000", "--intrinsics", inp.cam, *FAST, "--out",
                          "out"], expect="error", timeout_s=60,
                         rlimits={"RLIMIT_AS": 6 * 2 ** 30})]
        add(f"unbounded/{label}", "unbounded work", huge_case)
    add("unbounded/max-pixels-below-the-frame", "unbounded work",
        steps(Step(["label", *F, *FAST, "--max-pixels", "1000", "--out", "out"],
                   expect="error")))

    def special_input(kind):
        def build(d):
            if kind == "fifo":
                (d / "seq").mkdir()
                os.mkfifo(d / "seq" / "rgb.txt")
                target = d / "seq"
            elif kind == "symlink-root":
                os.symlink("/", d / "root")
                target = d / "root"
            else:
                target = Path(kind)
            m = manifest(d, [{"id": "x", "input": str(target), "kind": "sequence",
                              **FASTROW}])
            return [Step(["batch", m, "--out", "out", *B], expect="any", timeout_s=60)]
        return build

    def refused_fast(d, r):
        if r[-1].rc == 0:
            return "wrong result: a whole-system or special input was accepted"
        if r[-1].seconds > 45:
            return f"wrong result: took {r[-1].seconds:.0f} s to refuse"
        return None
    for kind in ("/", "/proc", "/usr", "/dev", "symlink-root", "fifo"):
        add(f"unbounded/batch-input-{kind.strip('/') or 'root'}", "unbounded work",
            special_input(kind), refused_fast)
    add("unbounded/batch-timeout-1s", "unbounded work",
        lambda d: [Step(["batch", manifest(d, [{"id": "s", "input": str(inp.seq), **seq_row}]),
                         "--out", "out", *B, "--timeout", "1"], expect="fail")],
        lambda d, r: None if (records(d / "out", "s") or [{}])[-1].get("status") == "failed"
        else "wrong result: the item did not fail on its timeout")

    # ---- models and intrinsics accepted silently before
    def model_file(d: Path, classes) -> Path:
        base = {"id": 0, "name": "a", "color_mean": [50, 0, 0], "color_std": [10, 10, 10],
                "normal_mean": [0, -1, 0], "normal_std": [0.2, 0.2, 0.2]}
        data = {"format": "pcseg-class-model", "version": 1,
                "features": {"color": "lab", "normal": "camera-unit"},
                "classes": [{**base, **c} for c in classes]}
        (d / "m.json").write_text(json.dumps(data))
        return d / "m.json"
    bad_models = [("sigma-1e-300", [{"color_std": [1e-300] * 3}, {"id": 1}]),
                  ("bool-means", [{"color_mean": [True, False, True]}, {"id": 1}]),
                  ("id-not-integer", [{"id": "floor"}, {"id": 1}]),
                  ("id-float", [{"id": 1.5}, {"id": 2}]),
                  ("100000-classes", [{"id": k} for k in range(100000)]),
                  ("normal-std-zero", [{"normal_std": [0, 0, 0]}, {"id": 1}]),
                  ("huge-mean", [{"color_mean": [1e308, 0, 0]}, {"id": 1}])]
    for label, classes in bad_models:
        add(f"silent/model-{label}", "accepted silently",
            lambda d, classes=classes: [Step(["label", *F, *FAST, "--model",
                                              model_file(d, classes), "--out", "out"],
                                             expect="error")])

    def nested(d, name, text):
        (d / name).write_text(text)
        return d / name
    deep = "[" * 200000 + "]" * 200000
    add("crash/model-deeply-nested", "crashes and tracebacks",
        lambda d: [Step(["label", *F, *FAST, "--model", nested(d, "m.json", deep), "--out",
                         "out"], expect="error")])
    add("crash/intrinsics-deeply-nested", "crashes and tracebacks",
        lambda d: [Step(["label", "--color", inp.color, "--depth", inp.depth, "--depth-scale",
                         "10000", "--intrinsics", nested(d, "cam.json", deep), *FAST,
                         "--out", "out"], expect="error")])
    add("crash/manifest-deeply-nested", "crashes and tracebacks",
        lambda d: [Step(["batch", nested(d, "m.json", deep), "--out", "out", *B],
                        expect="error")])
    bad_cams = [("cx-1e6", (160, 120, 130, 130, 1e6, 60)),
                ("fx-1e-9", (160, 120, 1e-9, 130, 80, 60)),
                ("fy-0", (160, 120, 130, 0, 80, 60)),
                ("fx-negative", (160, 120, -130, 130, 80, 60)),
                ("fov-179", (160, 120, 0.5, 0.5, 80, 60)),
                ("aspect-100", (160, 120, 130, 13000, 80, 60)),
                ("cy-negative", (160, 120, 130, 130, 80, -500))]
    for label, vals in bad_cams:
        add(f"silent/intrinsics-{label}", "accepted silently",
            lambda d, vals=vals: [Step(["label", "--color", inp.color, "--depth", inp.depth,
                                        "--depth-scale", "10000", "--intrinsics",
                                        cam_json(d / "cam.json", *vals), *FAST, "--out", "out"],
                                       expect="error")])
    add("silent/intrinsics-k22-0", "accepted silently",
        lambda d: [Step(["label", "--color", inp.color, "--depth", inp.depth, "--depth-scale",
                         "10000", "--intrinsics", cam_json(d / "cam.json", 160, 120, 130, 130,
                                                           80, 60, k22=0.0), *FAST,
                         "--out", "out"], expect="error")])
    for flag, value in (("--fx", "1e-9"), ("--cx", "1e6"), ("--fy", "0")):
        values = {"--fx": "130", "--fy": "130", "--cx": "80", "--cy": "60", flag: value}
        add(f"silent/cli-intrinsics{flag}={value}", "accepted silently",
            steps(Step(["label", "--color", inp.color, "--depth", inp.depth, "--depth-scale",
                        "10000", *[x for kv in values.items() for x in kv], *FAST, "--out",
                        "out"], expect="error")))

    def all_65535(d):
        cv2.imwrite(str(d / "d.png"), np.full((120, 160), 65535, np.uint16))
        return [Step(["label", "--color", inp.color, "--depth", d / "d.png", "--depth-scale",
                      "1000", "--intrinsics", inp.cam, *FAST, "--out", "out"], expect="error")]
    add("silent/depth-all-65535", "accepted silently", all_65535)

    def size_mismatch(d):
        cv2.imwrite(str(d / "c.png"), cv2.imread(str(inp.color))[:60, :80])
        return [Step(["label", "--color", d / "c.png", "--depth", inp.depth, "--depth-scale",
                      "10000", "--intrinsics", inp.cam, *FAST, "--out", "out"], expect="error")]
    add("silent/color-depth-size-mismatch", "accepted silently", size_mismatch)
    add("silent/beta-1e300-no-infinity-written", "accepted silently",
        steps(Step(["label", *F, *FAST, "--beta", "1e300", "--out", "out"], expect="error")),
        lambda d, r: "wrong result: output written" if (d / "out").exists() else None)

    # ---- crashes and tracebacks
    weird = b"out-\xff\xfe-\xe9"
    add("crash/non-utf8-out-label", "crashes and tracebacks",
        steps(Step(["label", *F, *FAST, "--per-region", "--min-region-points", "50", "--out",
                    weird])),
        lambda d, r: frame_folder(Path(os.fsdecode(os.fsencode(d) + b"/" + weird)), False))
    add("crash/non-utf8-out-sequence", "crashes and tracebacks",
        steps(Step(["sequence", *S(), "--every", "2", "--out", weird])),
        lambda d, r: sequence_folder(Path(os.fsdecode(os.fsencode(d) + b"/" + weird)), False))
    add("crash/non-utf8-out-batch", "crashes and tracebacks",
        lambda d: [Step(["batch", manifest(d, [{"id": "f", **frame_row}]), "--out", weird, *B])])

    def non_utf8_input(d):
        folder = Path(os.fsdecode(os.fsencode(d) + b"/in-\xff"))
        folder.mkdir()
        shutil.copy(inp.color, folder / "c.png")
        return [Step(["label", "--color", folder / "c.png", "--depth", inp.depth,
                      "--depth-scale", "10000", "--intrinsics", inp.cam, *FAST, "--out",
                      "out"])]
    add("crash/non-utf8-input-path", "crashes and tracebacks", non_utf8_input,
        lambda d, r: frame_folder(d / "out", absent_ok=False))
    add("crash/out-under-proc", "crashes and tracebacks",
        steps(Step(["label", *F, *FAST, "--out", "/proc/pcseg-reliability"], expect="error")))
    add("crash/out-under-sys", "crashes and tracebacks",
        steps(Step(["label", *F, *FAST, "--out", "/sys/pcseg-reliability"], expect="error")))
    # a disk that fills up while writing: the file-size limit makes every write past 64 KiB
    # fail (EFBIG), as ENOSPC would
    add("crash/disk-full-while-writing", "crashes and tracebacks",
        steps(Step(["label", *F, *FAST, "--out", "out"], expect="fail",
                    rlimits={"RLIMIT_FSIZE": 64 * 1024})),
        lambda d, r: frame_folder(d / "out"))
    add("crash/out-of-memory", "crashes and tracebacks",
        steps(Step(["label", "--color", NYU / "rgb.png", "--depth", NYU / "depth_filled.png",
                    "--depth-scale", "10000", "--intrinsics", NYU / "intrinsics.json",
                    "--levels", "1", "--no-render", "--out", "out"], expect="fail",
                   rlimits={"RLIMIT_AS": int(1.6 * 2 ** 30)})),
        lambda d, r: frame_folder(d / "out"))
    if os.geteuid() == 0:
        def mounted(options: str, prefill: bool = False):
            def build(d):
                mnt = d / "mnt"
                mnt.mkdir()
                subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mnt)],
                               check=True, capture_output=True)
                if prefill:
                    (mnt / "fill").write_bytes(b"\0" * (1024 * 1024 + 512 * 1024))
                return [Step(["label", "--color", NYU / "rgb.png", "--depth",
                              NYU / "depth_filled.png", "--depth-scale", "10000",
                              "--intrinsics", NYU / "intrinsics.json", "--levels", "2",
                              "--no-render", "--out", mnt / "out"], expect="any")]
            return build

        def unmount(expected_rc):
            def check(d, r):
                out = d / "mnt" / "out"
                verdict = frame_folder(out)
                subprocess.run(["umount", str(d / "mnt")], capture_output=True)
                if verdict:
                    return verdict
                return None if r[-1].rc in expected_rc else f"other failure: exit {r[-1].rc}"
            return check
        add("crash/read-only-disk", "crashes and tracebacks", mounted("ro,size=4m"),
            unmount((2,)), needs="mounts")
        add("crash/full-disk", "crashes and tracebacks", mounted("size=2m", prefill=True),
            unmount((1, 2)), needs="mounts")

    # early Ctrl-C / SIGTERM: quiet, one line, 130 / 143
    for command, args in (("label", [*F, *FAST]), ("sequence", S()),
                          ("batch", None)):
        for sig in (signal.SIGINT, signal.SIGTERM):
            # from 0.15 s: a signal in the first ~60 ms reaches CPython's own start-up
            # (site, runpy), before any line of pcseg runs, and prints its traceback
            for delay in (0.15, 0.4, 1.0):
                def early(d, command=command, args=args, sig=sig, delay=delay):
                    a = args if args is not None else [manifest(d, [{"id": "f", **frame_row}]),
                                                       *B]
                    return [Step([command, *a, "--out", "out"], expect="interrupt", signal=sig,
                                 after_s=delay)]
                add(f"crash/early-{signal.Signals(sig).name}-{command}-{delay}s",
                    "crashes and tracebacks", early,
                    (lambda d, r: frame_folder(d / "out")) if command == "label" else
                    (lambda d, r: sequence_folder(d / "out")) if command == "sequence" else None)

    # ---- kills and interrupts at moments spread over a run
    t_label = durations.get("label", 8.0)
    t_seq = durations.get("sequence", 12.0)
    t_batch = durations.get("batch", 20.0)
    fractions = [0.25, 0.45, 0.6, 0.75, 0.9]
    ref: dict[str, dict] = {}

    for sig in (signal.SIGKILL, signal.SIGTERM, signal.SIGINT):
        name = signal.Signals(sig).name
        for frac in fractions:
            delay = round(frac * t_label * rng.uniform(0.9, 1.1), 2)

            def kill_label(d, sig=sig, delay=delay):
                first = ["label", *F, *FAST, "--out", "out"]
                return [Step(first),
                        Step(["label", *F, *FAST, "--segments", "5", "--per-region",
                              "--min-region-points", "50", "--out", "out"], expect="interrupt",
                             signal=sig, after_s=delay),
                        Step(first)]

            def kill_label_check(d, r):
                return frame_folder(d / "out", absent_ok=False) or (
                    f"mixed or partial folder: leftovers {leftovers(d / 'out')}"
                    if leftovers(d / "out") else None)

            # the state right after the kill is checked by a wrapper step in build
            def build_with_probe(d, kill_label=kill_label):
                s = kill_label(d)
                probe_state: dict = {}

                def probe():
                    probe_state["verdict"] = frame_folder(d / "out", absent_ok=False)
                s[2].before = probe
                ref[str(d)] = probe_state
                return s

            def check(d, r, kill_label_check=kill_label_check):
                after_kill = ref.get(str(d), {}).get("verdict")
                if after_kill:
                    return after_kill + " (right after the kill)"
                return kill_label_check(d, r)
            add(f"kill/label-{name}-at-{delay}s", "kill / interrupt", build_with_probe, check)

        for frac in fractions[:4]:
            delay = round(frac * t_seq * rng.uniform(0.9, 1.1), 2)

            def kill_seq(d, sig=sig, delay=delay):
                st: dict = {}
                ref[str(d)] = st

                def probe():
                    st["verdict"] = sequence_folder(d / "out")
                    st["status"] = (summary(d / "out") or {}).get("status")
                return [Step(["sequence", *S(), "--out", "out"], expect="interrupt",
                             signal=sig, after_s=delay),
                        Step(["sequence", *S(), "--out", "out"], before=probe)]

            def seq_check(d, r, sig=sig):
                st = ref.get(str(d), {})
                if st.get("verdict"):
                    return st["verdict"] + " (right after the signal)"
                if sig != signal.SIGKILL and r[0].rc in (130, 143) and \
                        st.get("status") not in ("interrupted", None):
                    return f"mixed or partial folder: status {st.get('status')!r} after a stop"
                return sequence_folder(d / "out", absent_ok=False)
            add(f"kill/sequence-{name}-at-{delay}s", "kill / interrupt", kill_seq, seq_check)

    for sig, fracs in ((signal.SIGKILL, [0.3, 0.5, 0.7, 0.9]), (signal.SIGTERM, [0.4, 0.8]),
                       (signal.SIGINT, [0.6])):
        name = signal.Signals(sig).name
        for frac in fracs:
            delay = round(frac * t_batch * rng.uniform(0.9, 1.1), 2)

            def kill_batch(d, sig=sig, delay=delay):
                m = manifest(d, BATCH_ROWS)
                return [Step(["batch", m, "--out", "out", *B], expect="interrupt", signal=sig,
                             after_s=delay),
                        Step(["batch", m, "--out", "out", *B])]

            def same_as_reference(d, r):
                got = tree_hash(d / "out" / "items")
                want = REFERENCE.get("batch")
                if want is None:
                    return None
                if got != want:
                    diff = sorted(set(got) ^ set(want)) or \
                        sorted(k for k in got if got[k] != want.get(k))
                    return f"wrong result: resumed outputs differ from an uninterrupted run " \
                           f"({len(diff)} files, e.g. {diff[:2]})"
                return None
            add(f"kill/batch-{name}-at-{delay}s", "kill / interrupt", kill_batch,
                same_as_reference)

    if True:  # Ray: SIGTERM stops it cleanly (opt-in, --ray: Ray starts slowly)
        def ray_term(d):
            m = manifest(d, BATCH_ROWS)
            return [Step(["batch", m, "--out", "out", "--no-progress", "--engine", "ray",
                          "--workers", "1"], expect="interrupt", signal=signal.SIGTERM,
                         after_s=max(15.0, 0.5 * t_batch), timeout_s=240)]

        def ray_check(d, r):
            if r[0].rc not in (143, 0):
                return f"other failure: exit {r[0].rc} under Ray"
            left = subprocess.run(["pgrep", "-f", "ray::"], capture_output=True, text=True)
            return "other failure: Ray processes linger" if left.stdout.strip() else None
        add("kill/batch-ray-SIGTERM", "kill / interrupt", ray_term, ray_check, needs="ray")

    # ---- fuzz: random hostile bytes as colour, depth or intrinsics (seeded)
    frng = np.random.default_rng(seed)
    real = inp.color.read_bytes()
    for k in range(20):
        target = ["color", "depth", "intrinsics"][k % 3]
        kind = int(frng.integers(0, 4))
        if target == "intrinsics":
            blobs = [b"{}", b'{"width": 160, "height": 120, "intrinsic_matrix": [1e308]}',
                     os.urandom(64), b"\xff\xfe{", b"[" * 5000, b'{"width": -1}']
            blob = blobs[k % len(blobs)]
        elif kind == 0:
            blob = frng.bytes(int(frng.integers(0, 400)))
        elif kind == 1:
            blob = real[:int(frng.integers(8, len(real)))]
        elif kind == 2:
            raw = bytearray(real)
            for _ in range(8):
                raw[int(frng.integers(0, len(raw)))] = int(frng.integers(0, 256))
            blob = bytes(raw)
        else:
            blob = png_header(int(frng.integers(1, 70000)), int(frng.integers(1, 70000)),
                              16 if target == "depth" else 8, 0 if target == "depth" else 2)

        def fuzz(d, target=target, blob=blob):
            files = {"color": inp.color, "depth": inp.depth, "intrinsics": inp.cam}
            files[target] = d / {"color": "c.png", "depth": "d.png",
                                 "intrinsics": "cam.json"}[target]
            files[target].write_bytes(blob)
            return [Step(["label", "--color", files["color"], "--depth", files["depth"],
                          "--depth-scale", "10000", "--intrinsics", files["intrinsics"], *FAST,
                          "--out", "out"], expect="any", timeout_s=90,
                         rlimits={"RLIMIT_AS": 6 * 2 ** 30})]
        add(f"fuzz/{target}-{k}", "fuzz", fuzz, lambda d, r: frame_folder(d / "out"))
    return cases


BATCH_ROWS: list[dict] = []
REFERENCE: dict[str, dict] = {}


def calibrate(inp: Inputs, base: Path, timeout_s: float) -> dict[str, float]:
    """Durations of uninterrupted runs (the kill moments) and the batch reference."""
    d = Path(tempfile.mkdtemp(prefix="calibrate-", dir=base))
    seq_row = {"kind": "sequence", "format": "folders", "color_glob": "rgb/*.png",
               "depth_glob": "depth/*.png", "depth_scale": 1000, "intrinsics": str(inp.seq_cam),
               "segments": 3, "levels": 2, "rounds": 1, "no_render": True}
    BATCH_ROWS[:] = [
        {"id": "f1", "color": str(inp.color), "depth": str(inp.depth), "depth_scale": 10000,
         "intrinsics": str(inp.cam), "segments": 3, "levels": 2, "rounds": 1, "no_render": True},
        {"id": "f2", "color": str(inp.color), "depth": str(inp.depth), "depth_scale": 10000,
         "intrinsics": str(inp.cam), "segments": 4, "levels": 2, "rounds": 1, "no_render": True},
        {"id": "s1", "input": str(inp.seq), **seq_row}]
    (d / "m.jsonl").write_text("".join(json.dumps(r) + "\n" for r in BATCH_ROWS))
    durations = {}
    for name, args in (("label", ["label", *inp.frame, *FAST, "--out", d / "label"]),
                       ("sequence", ["sequence", *inp.seq_args(), "--out", d / "seq"]),
                       ("batch", ["batch", d / "m.jsonl", "--out", d / "batch", "--no-progress",
                                  "--workers", "1"])):
        r = run_step(Step(args), d, timeout_s)
        durations[name] = r.seconds
        if r.rc != 0:
            print(f"calibration: pcseg {name} exited {r.rc}: "
                  f"{(message_lines(r.stderr) or [''])[-1][:200]}", file=sys.stderr)
    if (d / "batch" / "items").exists():
        REFERENCE["batch"] = tree_hash(d / "batch" / "items")
    shutil.rmtree(d, ignore_errors=True)
    return durations


# --------------------------------------------------------------------------- report

def table(cases: list[Case]) -> str:
    done = [c for c in cases if c.outcome]
    counts = Counter(c.outcome for c in done)
    head = "| cases tried | " + " | ".join(OUTCOMES) + " |"
    sep = "|" + "---:|" * (len(OUTCOMES) + 1)
    row = f"| {len(done)} | " + " | ".join(str(counts.get(o, 0)) for o in OUTCOMES) + " |"
    lines = [head, sep, row, "", "| class | cases | " + " | ".join(OUTCOMES) + " |",
             "|---|" + "---:|" * (len(OUTCOMES) + 1)]
    for klass in CLASSES:
        sub = [c for c in done if c.klass == klass]
        if sub:
            cc = Counter(c.outcome for c in sub)
            lines.append(f"| {klass} | {len(sub)} | "
                         + " | ".join(str(cc.get(o, 0)) for o in OUTCOMES) + " |")
    bad = [c for c in done if c.outcome not in ("clear error", "correct result")]
    if bad:
        lines += ["", "Cases that did not end in a clear error or a correct result:", ""]
        lines += [f"- `{c.name}` ({c.klass}): **{c.outcome}** — {c.detail}" for c in bad]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--workers", type=int, default=2, help="cases run at the same time")
    p.add_argument("--timeout", type=float, default=180.0, help="seconds a step may take")
    p.add_argument("--only", help="run the cases whose name contains this text (or one of "
                                  "these, comma-separated)")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--mounts", action="store_true",
                   help="also the read-only / full tmpfs cases (root: mounts in /tmp)")
    p.add_argument("--ray", action="store_true", help="also SIGTERM under --engine ray")
    p.add_argument("--json", metavar="PATH", help="also write every case's outcome as JSON")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    base = Path(tempfile.mkdtemp(prefix="pcseg-reliability-"))
    t0 = time.monotonic()
    try:
        inp = Inputs(base / "inputs")
        durations = {} if args.list else calibrate(inp, base, args.timeout)
        cases = make_cases(inp, durations, args.seed)
        cases = [c for c in cases if (c.needs is None or getattr(args, c.needs))
                 and (not args.only or any(o in c.name for o in args.only.split(",")))]
        if args.list:
            for c in cases:
                print(f"{c.klass:24} {c.name}")
            print(f"{len(cases)} cases")
            return 0
        print(f"{len(cases)} cases, {args.workers} at a time; calibration "
              + ", ".join(f"{k} {v:.1f} s" for k, v in durations.items()), file=sys.stderr)
        # classes interleaved (a partial run still samples every class), the slow kill and
        # batch cases early so that the pool ends on short ones
        rank: Counter = Counter()
        keyed = []
        for c in cases:
            keyed.append((rank[c.klass] // (1 if c.klass in ("kill / interrupt",
                                                              "stale resume") else 3), c))
            rank[c.klass] += 1
        order = [c for _, c in sorted(keyed, key=lambda kc: kc[0])]
        with ThreadPoolExecutor(args.workers) as pool:
            for k, c in enumerate(pool.map(lambda c: run_case(c, base, args.timeout), order)):
                print(f"[{k + 1}/{len(order)}] {c.outcome:24} {c.name} ({c.seconds:.1f} s)"
                      + (f" — {c.detail}" if c.outcome not in ("clear error", "correct result")
                         else ""), file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    total_s = time.monotonic() - t0
    print(table(cases))
    print(f"\n{len(cases)} cases in {total_s / 60:.1f} min ({args.workers} at a time).")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "cases": [{"name": c.name, "class": c.klass, "outcome": c.outcome,
                       "detail": c.detail, "seconds": round(c.seconds, 2)} for c in cases],
            "counts": dict(Counter(c.outcome for c in cases)), "total_s": total_s,
            "calibration_s": durations}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
