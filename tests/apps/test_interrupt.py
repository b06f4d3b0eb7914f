"""``pcseg label`` and ``pcseg sequence`` killed (SIGKILL) or interrupted (SIGINT, SIGTERM) at
random moments: afterwards ``--out`` holds the previous complete run or the new one (complete,
or for a sequence marked interrupted with exactly the frames it lists), never a mix; the
command exits 0, 130, 143 or -9 without a traceback; a killed run's temporary sibling is
removed when the next run starts.

The moments are drawn from a seeded generator over the duration of a first, complete run
(set ``PCSEG_KILL_SEED`` to explore other moments).
"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import pytest

from tests.helpers import ROOT, sequence_args, small_sequence

SEED = int(os.environ.get("PCSEG_KILL_SEED", "12"))
EXIT = {signal.SIGKILL: -9, signal.SIGINT: 130, signal.SIGTERM: 143}
FAST = ["--levels", "1", "--rounds", "1", "--no-render", "-q"]
EVERY = 3


def _start(*args):
    return subprocess.Popen([sys.executable, "-m", "pcseg", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _run(*args):
    t0 = time.perf_counter()
    proc = _start(*args)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return time.perf_counter() - t0


def _snapshot(out):
    """rel path -> bytes of every file under ``out`` (None when ``out`` is missing)."""
    if not out.exists():
        return None
    return {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}


def _check_label(files, summary):
    outputs = summary["outputs"]
    named = {v for v in outputs.values() if isinstance(v, str)}
    named |= {r["file"] for r in outputs.get("regions", [])}
    assert summary["status"] == "complete"
    assert set(files) == named | {"summary.json"}


def _check_sequence(files, summary):
    indices = [f["index"] for f in summary["frames"]]
    assert summary["frames_labeled"] == len(indices) > 0
    if summary["status"] == "interrupted":
        assert summary["interrupted_at_frame"] >= indices[-1] + 1
        assert summary["interrupted_by"] in ("SIGINT", "SIGTERM")
    else:
        assert summary["status"] == "complete"
    labels = sorted(f for f in files if f.startswith("labels/"))
    assert labels == [f"labels/{i:06d}.png" for i in indices]
    frames = {f.split("/")[1] for f in files if f.startswith("frames/")}
    assert frames == {f"{i:06d}" for i in indices if i % EVERY == 0}
    rest = {f for f in files if not f.startswith(("labels/", "frames/", "last/"))}
    assert rest == {"summary.json", "timeline.png"} and "last/labels.png" in files


def _kill_at_random_moments(tmp_path, command, args, check):
    """First a complete run, then one run per signal stopped at a random moment."""
    out = tmp_path / "o"
    rng = random.Random(SEED)
    duration = _run(command, *args("first"), "--out", out)
    previous = _snapshot(out)
    killed = None
    for sig in (signal.SIGKILL, signal.SIGINT, signal.SIGTERM):
        proc = _start(command, *args(sig.name), "--out", out)
        time.sleep(rng.uniform(0.3, 1.1) * duration)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=300)
        # -sig: the signal came as the interpreter was exiting, after the command's work
        assert proc.returncode in (0, EXIT[sig], -sig), (sig, proc.returncode, err)
        assert proc.returncode != -sig or not err.strip(), err
        assert "Traceback" not in err, err
        now = _snapshot(out)
        assert now is not None, sig  # the swap is two renames: out is never left missing
        if now != previous:  # a new run, which must be whole
            summary = json.loads(now["summary.json"])
            assert summary["pcseg_output"] == 1
            if proc.returncode == -sig:  # stopped after its work: the complete run
                assert summary["status"] == "complete", (sig, proc.returncode)
            elif proc.returncode != 0 and summary["status"] != "interrupted":
                # the signal came during the swap (held back until the new output was in
                # place) or after it: the command stops with the signal's status, its run whole
                assert summary["status"] == "complete", (sig, proc.returncode)
            check(set(now), summary)
            previous = now
        if sig == signal.SIGKILL:
            killed = f".o.pcseg-tmp-{proc.pid}-"
        # only the killed run's temporary is left, until a run gets past its start
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".o.")]
        assert all(name.startswith(killed) for name in leftovers), leftovers


def test_label_killed_or_interrupted(tmp_path):
    small_sequence(tmp_path / "in", frames=1, width=160)  # the NYU frame at 160x120
    frame = ["--color", tmp_path / "in" / "rgb" / "000.png", "--depth",
             tmp_path / "in" / "depth" / "000.png", "--intrinsics", tmp_path / "in" / "cam.json"]

    def args(run):
        # each run differs from the one before, so a mix of two runs would show
        segments = {"first": 2, "SIGKILL": 3, "SIGINT": 4, "SIGTERM": 5}[run]
        return [*frame, *FAST, "--segments", segments, "--per-region",
                "--min-region-points", 20]
    _kill_at_random_moments(tmp_path, "label", args, _check_label)


def test_sequence_killed_or_interrupted(tmp_path):
    seq = sequence_args(small_sequence(tmp_path / "seq", frames=10, width=96))

    def args(run):
        frames = 4 if run == "first" else 10
        return [*seq, *FAST, "--no-progress", "--every", EVERY, "--max-frames", frames,
                "--segments", 3 if run != "SIGINT" else 4]
    _kill_at_random_moments(tmp_path, "sequence", args, _check_sequence)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_while_labeling_keeps_the_frames_done(tmp_path, sig):
    """A signal during the frame loop: exit 130 / 143, one line, the frames done in place."""
    seq = sequence_args(small_sequence(tmp_path / "seq", frames=60, width=160))
    out = tmp_path / "o"
    proc = _start("sequence", *seq, *FAST, "--no-progress", "--out", out)
    # Wait for the third frame's labels in the temporary folder, then stop the run. A
    # frame's PNG is written before the frame is recorded (a signal in between drops it),
    # so the third one's shows that the first two are recorded.
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.name == "000002.png" for p in tmp_path.glob(".o.pcseg-tmp-*/labels/*")):
            break
        time.sleep(0.05)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == EXIT[sig], err
    assert "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["frames_labeled"] >= 2
    assert summary["interrupted_by"] == sig.name
    assert summary["frames_labeled"] < 60
    files = set(_snapshot(out))
    labels = sorted(f for f in files if f.startswith("labels/"))
    assert labels == [f"labels/{f['index']:06d}.png" for f in summary["frames"]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "seq"]
