"""``pcseg batch`` against hostile inputs and signals: exact resume, refused inputs, kills.

Every case ends in a clear state: an item is rerun exactly when a file it reads changed
(wherever that file is), a failed item has no folder saying ``done``, refused inputs fail
at once with one line, and a batch killed at a random moment (SIGKILL, SIGINT, SIGTERM;
the process pool and Ray) leaves nothing running and resumes to the same labels as an
uninterrupted run.
"""

import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from pcseg import batch
from tests.helpers import NYU, ROOT, SAMPLES

SMALL = {"segments": 3, "levels": 2, "no_render": True}
FRAME = {"kind": "frame", "color": str(NYU / "rgb.png"), "depth": str(NYU / "depth_filled.png"),
         "intrinsics": str(NYU / "intrinsics.json"), "depth_scale": 10000, **SMALL}


def write_jsonl(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def pcseg_batch(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "pcseg", "batch", *map(str, args),
                           "--no-progress", "-q"], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def records(out):
    return batch.read_results(out / batch.RESULTS)


def latest(out):
    return {r["id"]: r for r in records(out)}


def tagged_processes(tag):
    """Live processes (not zombies) whose environment holds PCSEG_TEST_TAG=tag."""
    marker = f"PCSEG_TEST_TAG={tag}".encode()
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
        except OSError:
            continue
        if marker in env.split(b"\0"):
            pids.append(int(d.name))
    return pids


def wait_gone(tag, seconds=20.0):
    deadline = time.time() + seconds
    while tagged_processes(tag) and time.time() < deadline:
        time.sleep(0.2)
    return tagged_processes(tag)


def label_digests(out):
    """{item id: {label file: sha256}} of the done items' label PNGs."""
    found = {}
    for folder in sorted((out / batch.ITEMS).iterdir()):
        if folder.name.startswith("."):
            continue
        files = sorted(folder.glob("labels/*.png")) + sorted(folder.glob("labels.png"))
        found[folder.name] = {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes())
                              .hexdigest() for p in files}
    return found


def assert_consistent(out, temporaries_ok=False):
    """Every folder under items/ is the done item of its latest record; no temporary ones
    (a stopped batch may leave the hidden temporary of an item cut short: the next run
    removes it)."""
    recs = latest(out)
    items = out / batch.ITEMS
    for folder in items.iterdir() if items.exists() else ():
        if temporaries_ok and folder.name.startswith(".tmp-"):
            continue
        assert not folder.name.startswith("."), folder
        item = json.loads((folder / batch.ITEM_JSON).read_text())
        assert recs[folder.name]["status"] == "done"
        assert item["attempt"] == recs[folder.name]["attempt"]
    if (out / batch.FAILED).exists():
        assert not [p for p in (out / batch.FAILED).iterdir() if p.name.startswith(".")]


# ----------------------------------------------------------------------- exact resume

def test_resume_reruns_an_item_whose_out_of_tree_file_changed(tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(SAMPLES / "tum_pair", seq)
    (tmp_path / "other").mkdir()
    shutil.move(seq / "2.png", tmp_path / "other" / "2.png")
    (seq / "rgb.txt").write_text("1.0 1.png\n2.0 ../other/2.png\n")
    (seq / "depth.txt").write_text("1.0 1_depth.png\n2.0 2_depth.png\n")
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "tum", "input": str(seq), **SMALL}])
    out = seq / "batch"  # inside the input folder, too: it must not make the item change
    items = batch.read_manifest(m)
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.exit_status == 0 and run.records["tum"]["frames"] == 2
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.ran == [] and run.reasons["tum"] == "kept"
    # the list entry outside the folder changes: the item reruns
    shutil.copy(seq / "1.png", tmp_path / "other" / "2.png")
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.ran == ["tum"] and run.reasons["tum"] == "inputs or options changed"
    assert run.exit_status == 0
    assert_consistent(out)


def test_input_corrupted_after_done_fails_and_leaves_no_done_folder(tmp_path):
    color = tmp_path / "rgb.png"
    shutil.copy(NYU / "rgb.png", color)
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "f", **FRAME, "color": str(color)}])
    out = tmp_path / "out"
    proc = pcseg_batch(m, "--out", out, "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    assert (out / "items" / "f" / "item.json").exists()
    color.write_bytes(color.read_bytes()[:3000])  # truncated
    proc = pcseg_batch(m, "--out", out, "--workers", 1)
    assert proc.returncode == 1, proc.stderr
    rec = latest(out)["f"]
    assert rec["status"] == "failed" and "decoded" in rec["error"]
    assert not (out / "items" / "f").exists()  # no folder says done for a failed item
    assert "decoded" in (out / "failed" / "f" / "log.txt").read_text()
    assert_consistent(out)
    # fixed again: done, and the failed log leaves
    shutil.copy(NYU / "rgb.png", color)
    proc = pcseg_batch(m, "--out", out, "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    assert not (out / "failed" / "f").exists() and (out / "items" / "f").is_dir()
    assert_consistent(out)


def test_a_stale_done_folder_of_a_failed_item_is_removed(tmp_path):
    """Output folders of older pcseg versions: a failed latest record beside a done folder."""
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "f", **FRAME}])
    out = tmp_path / "out"
    items = batch.read_manifest(m)
    batch.run_batch(items, out, workers=1, progress=False)
    done = records(out)[-1]
    with open(out / batch.RESULTS, "a") as fh:
        fh.write(json.dumps({**done, "status": "failed", "attempt": "x" * 32,
                             "finished": "9999"}) + "\n")
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.ran == [] and run.records["f"]["status"] == "failed"
    assert not (out / "items" / "f").exists()
    assert_consistent(out)


# -------------------------------------------------------------------- refused inputs

def test_system_folders_and_special_files_are_refused_at_once(tmp_path):
    (tmp_path / "usr").symlink_to("/usr")
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    rows = [{"id": "root", "input": "/"}, {"id": "usr", "input": str(tmp_path / "usr")},
            {"id": "proc", "input": "/proc"}, {"id": "fifo", **FRAME, "color": str(fifo)},
            {"id": "zero", **FRAME, "depth": "/dev/zero"}]
    m = write_jsonl(tmp_path / "m.jsonl", rows)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    run = batch.run_batch(batch.read_manifest(m), out, progress=False)
    assert time.perf_counter() - t0 < 2.0  # nothing walked, hashed, read or started
    assert run.engine_start_s == 0.0 and sorted(run.ran) == sorted(r["id"] for r in rows)
    errors = {k: r["error"] for k, r in run.records.items()}
    assert all(r["status"] == "failed" and r["exit"] == 2 for r in run.records.values())
    assert "'/' is a whole-system folder" in errors["root"]
    assert "(a link to '/usr') is a whole-system folder" in errors["usr"]
    assert "is under /proc" in errors["proc"]
    assert "is a FIFO (named pipe)" in errors["fifo"]
    assert "'/dev/zero' is under /dev" in errors["zero"]
    for k in errors:
        assert errors[k] in (out / "failed" / k / "log.txt").read_text()
    # the command: one line per item in the table, exit 1, no traceback; a rerun keeps them
    proc = pcseg_batch(m, "--out", out)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout.count("kept (failed before") == len(rows)
    assert len(records(out)) == len(rows)


# ---------------------------------------------------------------- kills and interrupts

KILL_ROWS = [
    {"id": "seq", "input": str(SAMPLES / "sevenscenes_3"), "max_frames": 2, "every": 1,
     **SMALL},
    {"id": "frame", **FRAME},
]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the kill tests' batch: its labels and its wall time."""
    tmp = tmp_path_factory.mktemp("reference")
    m = write_jsonl(tmp / "m.jsonl", KILL_ROWS)
    t0 = time.perf_counter()
    proc = pcseg_batch(m, "--out", tmp / "out", "--workers", 2)
    assert proc.returncode == 0, proc.stderr
    return label_digests(tmp / "out"), time.perf_counter() - t0


def start_batch(manifest, out, tag, *extra):
    """The batch in a process group of its own (as a terminal runs a command)."""
    return subprocess.Popen(
        [sys.executable, "-m", "pcseg", "batch", str(manifest), "--out", str(out),
         "--workers", "2", "--no-progress", "-q", *extra], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env={**os.environ, "PCSEG_TEST_TAG": tag},
        start_new_session=True)


@pytest.mark.parametrize("sig, seed", [(signal.SIGKILL, 1), (signal.SIGINT, 2),
                                       (signal.SIGTERM, 3)])
def test_kill_at_a_random_moment_then_resume(tmp_path, reference, sig, seed):
    digests, wall_s = reference
    m = write_jsonl(tmp_path / "m.jsonl", KILL_ROWS)
    out = tmp_path / "out"
    tag = uuid.uuid4().hex
    delay = random.Random(seed).uniform(0.5, max(1.0, 0.9 * wall_s))
    proc = start_batch(m, out, tag)
    try:
        time.sleep(delay)
        if sig == signal.SIGINT:  # Ctrl-C: the terminal signals the whole process group
            os.killpg(proc.pid, sig)
        else:  # kill PID
            proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    if proc.returncode != 0:  # 0: the batch was done before the signal came
        expected = {signal.SIGKILL: -signal.SIGKILL, signal.SIGINT: 130, signal.SIGTERM: 143}
        assert proc.returncode == expected[sig], (delay, stderr)
    if sig != signal.SIGKILL and proc.returncode != 0:
        assert "Traceback" not in stderr and "Stack" not in stderr, stderr
        lines = stderr.strip().splitlines()
        assert lines and lines[-1].startswith("pcseg batch: "), stderr
        # a signal while the command is still importing (a loaded machine) stops it before
        # the batch began: one line too, and nothing written
        assert "rerun to resume" in lines[-1] or not out.exists(), stderr
    assert wait_gone(tag) == []  # no pool worker, item process or thread left running
    before = records(out) if (out / batch.RESULTS).exists() else []
    assert all(r["status"] == "done" for r in before)
    if out.exists():
        assert_consistent(out, temporaries_ok=True)
    # resume: the same labels as the uninterrupted run, what was done stays done
    proc = pcseg_batch(m, "--out", out, "--workers", 2)
    assert proc.returncode == 0, (delay, proc.stdout, proc.stderr)
    after = records(out)
    assert after[:len(before)] == before
    assert {r["id"] for r in after} == {r["id"] for r in KILL_ROWS}
    assert label_digests(out) == digests
    assert_consistent(out)


def test_ray_stops_cleanly_on_sigterm(tmp_path):
    pytest.importorskip("ray")
    m = write_jsonl(tmp_path / "m.jsonl", KILL_ROWS)
    out = tmp_path / "out"
    tag = uuid.uuid4().hex
    proc = start_batch(m, out, tag, "--engine", "ray")
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not list((out / "items").glob(".tmp-*")):
            time.sleep(0.1)  # until an item is under way on the cluster
        proc.send_signal(signal.SIGTERM)
        _, stderr = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode in (143, 0), stderr
    if proc.returncode == 143:
        assert "Traceback" not in stderr and "*** " not in stderr, stderr
        assert stderr.strip().splitlines()[-1].startswith("pcseg batch: stopped by SIGTERM")
    assert wait_gone(tag, 30) == []  # raylet, GCS, workers, item processes
    assert_consistent(out)
