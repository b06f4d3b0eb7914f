"""``pcseg batch`` runs: both engines, item processes that crash, kill and resume."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pcseg import batch
from pcseg.errors import InputError
from tests.batch import faulty_worker
from tests.helpers import NYU, ROOT, SAMPLES

SMALL = {"segments": 3, "levels": 2, "no_render": True}
FRAME = {"kind": "frame", "color": str(NYU / "rgb.png"), "depth": str(NYU / "depth_filled.png"),
         "intrinsics": str(NYU / "intrinsics.json"), "depth_scale": 10000, **SMALL}
SEQ = {"kind": "sequence", "input": str(SAMPLES / "sevenscenes_3"), **SMALL}


def write_jsonl(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def pcseg(*args, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "pcseg", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})


def records(out):
    return batch.read_results(out / batch.RESULTS)


def serve_processes():
    """Pids of live item processes (any batch)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes()
            except OSError:
                continue
            if b"import serve; serve()" in cmd:  # the real one and the faulty one
                pids.append(int(d.name))
    return pids


def no_leftovers(out):
    assert not [p for p in (out / batch.ITEMS).iterdir() if p.name.startswith(".")]
    if (out / batch.FAILED).exists():
        assert not [p for p in (out / batch.FAILED).iterdir() if p.name.startswith(".")]


def test_local_batch_corrupt_item_rerun_and_retry_failed(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes((NYU / "rgb.png").read_bytes()[:5000])  # truncated PNG
    m = write_jsonl(tmp_path / "m.jsonl", [
        {"id": "seq", **SEQ},
        {"id": "frame", **FRAME},
        {"id": "corrupt", **FRAME, "color": "bad.png"}])
    out = tmp_path / "out"
    proc = pcseg("batch", m, "--out", out, "--workers", 2, "--no-progress")
    assert proc.returncode == 1, proc.stderr
    recs = {r["id"]: r for r in records(out)}
    assert recs["seq"]["status"] == "done" and recs["seq"]["frames"] == 3
    assert recs["frame"]["status"] == "done" and recs["frame"]["frames"] == 1
    assert recs["corrupt"]["status"] == "failed" and recs["corrupt"]["exit"] == 2
    assert "could not be decoded as an image" in recs["corrupt"]["error"]
    for r in recs.values():
        assert len(r["hash"]) == 64 and r["seconds"] > 0 and r["finished"] >= r["started"]
    assert (out / "items" / "seq" / "summary.json").exists()
    assert len(list((out / "items" / "seq" / "labels").iterdir())) == 3
    assert (out / "items" / "frame" / "cloud.ply").stat().st_size > 0
    assert json.loads((out / "items" / "frame" / "item.json").read_text())["attempt"] == \
        recs["frame"]["attempt"]
    assert not (out / "items" / "corrupt").exists()
    assert "could not be decoded" in (out / "failed" / "corrupt" / "log.txt").read_text()
    no_leftovers(out)
    # the table and the report
    lines = proc.stdout.splitlines()
    assert lines[0].split() == ["item", "kind", "status", "run", "seconds", "frames", "error"]
    assert any(ln.startswith("corrupt") and "failed" in ln and "decoded" in ln for ln in lines)
    report = (out / "report.md").read_text()
    assert "| corrupt | frame | failed | ran |" in report and "1 failed" in report

    # a plain rerun keeps everything (the corrupt item would fail again)
    proc = pcseg("batch", m, "--out", out, "--no-progress")
    assert proc.returncode == 1 and len(records(out)) == 3, proc.stderr
    assert "kept (failed before" in proc.stdout

    # fix the file, change an option of a done item: --retry-failed reruns only the failed one
    shutil.copy(NYU / "rgb.png", bad)
    write_jsonl(m, [{"id": "seq", **SEQ, "segments": 4}, {"id": "frame", **FRAME},
                    {"id": "corrupt", **FRAME, "color": "bad.png"}])
    proc = pcseg("batch", m, "--out", out, "--retry-failed", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    recs = records(out)
    assert [r["id"] for r in recs[3:]] == ["corrupt"] and recs[-1]["status"] == "done"
    assert not (out / "failed" / "corrupt").exists() and (out / "items" / "corrupt").is_dir()
    # ... and a plain run then redoes the changed item only
    proc = pcseg("batch", m, "--out", out, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    recs = records(out)
    assert [r["id"] for r in recs[4:]] == ["seq"] and recs[-1]["options"]["segments"] == 4
    summary = json.loads((out / "items" / "seq" / "summary.json").read_text())
    assert summary["parameters"]["segments"] == 4
    no_leftovers(out)


def test_worker_crashes_are_isolated(tmp_path):
    (tmp_path / "cam.json").write_text('{"width": 1e400, "height": 480, '
                                       '"intrinsic_matrix": [1, 0, 0, 0, 1, 0, 0, 0, 1]}')
    names = ["ok", "exit", "segv", "oom", "hang", "raise", "badcam"]
    rows = [{"id": n, **FRAME} for n in names]
    rows[-1]["intrinsics"] = str(tmp_path / "cam.json")
    items = batch.read_manifest(write_jsonl(tmp_path / "m.jsonl", rows))
    out = tmp_path / "out"
    run = batch.run_batch(items, out, workers=2, timeout_s=15, memory_limit_mb=1500,
                          progress=False,
                          item_command=faulty_worker.command({n: n for n in names[1:6]}))
    assert run.exit_status == 1
    assert run.counts == {"done": 1, "failed": 6, "pending": 0}
    err = {i: run.records[i]["error"] or "" for i in names}
    assert run.records["ok"]["status"] == "done" and (out / "items" / "ok" / "labels.png").exists()
    assert "exited with status 3" in err["exit"]
    assert "killed by SIGSEGV" in err["segv"]
    assert "out of memory" in err["oom"] and "1500 MiB" in err["oom"]
    assert "timed out after 15 s" in err["hang"]
    assert "RuntimeError: injected fault" in err["raise"]
    assert "pcseg label: error:" in err["badcam"] and "not Open3D PinholeCameraIntrinsic" in \
        err["badcam"]
    assert "Segmentation fault" in (out / "failed" / "segv" / "log.txt").read_text()
    assert sorted(p.name for p in (out / "items").iterdir()) == ["ok"]
    no_leftovers(out)
    deadline = time.time() + 10
    while serve_processes() and time.time() < deadline:
        time.sleep(0.2)
    assert not serve_processes()


def test_sigkill_and_resume(tmp_path):
    ids = [f"s{k}" for k in range(4)]
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": i, **SEQ} for i in ids])
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pcseg", "batch", str(m), "--out",
                             str(out), "--workers", "1", "--no-progress"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not any(r["status"] == "done" for r in records(out)):
            time.sleep(0.05)
        time.sleep(0.5)  # let the next item get under way
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    before = records(out)
    assert 1 <= len(before) < len(ids) and all(r["status"] == "done" for r in before)
    # the kill takes the pool and the item processes with it
    deadline = time.time() + 10
    while serve_processes() and time.time() < deadline:
        time.sleep(0.2)
    assert not serve_processes()
    # no half-written item under a final name
    for folder in (out / "items").iterdir():
        if not folder.name.startswith("."):
            assert (folder / "item.json").exists() and (folder / "summary.json").exists()

    proc = pcseg("batch", m, "--out", out, "--workers", 1, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    after = records(out)
    assert after[:len(before)] == before
    assert sorted(r["id"] for r in after) == ids  # every item done exactly once
    assert all(r["status"] == "done" for r in after)
    for r in after:
        item_json = json.loads((out / "items" / r["id"] / "item.json").read_text())
        assert item_json["attempt"] == r["attempt"]
        assert len(list((out / "items" / r["id"] / "labels").iterdir())) == 3
    assert sorted(p.name for p in (out / "items").iterdir()) == ids
    # a third run has nothing to do
    proc = pcseg("batch", m, "--out", out, "--no-progress")
    assert proc.returncode == 0 and len(records(out)) == len(ids)


def test_unrecorded_item_folder_is_adopted(tmp_path):
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "f", **FRAME}])
    out = tmp_path / "out"
    items = batch.read_manifest(m)
    batch.run_batch(items, out, workers=1, progress=False)
    # as if killed after the rename but while appending the record
    res = out / batch.RESULTS
    line = res.read_text()
    res.write_text(line[:40])
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.ran == [] and run.recovered == ["f"] and run.exit_status == 0
    recs = records(out)
    assert len(recs) == 1 and recs[0]["recovered"] and recs[0]["status"] == "done"
    # an item folder removed by hand is redone
    shutil.rmtree(out / "items" / "f")
    run = batch.run_batch(items, out, workers=1, progress=False)
    assert run.ran == ["f"] and run.reasons["f"] == "output folder missing"


def test_an_interrupted_run_records_the_items_its_workers_put_in_place(tmp_path, monkeypatch):
    # Ctrl-C after a worker put its item in place but before the batch recorded it (a
    # worker past its run-token check): the run records it itself before it stops.
    import pcseg.batch.run as batch_run
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "f", **FRAME}])
    out = tmp_path / "out"

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(batch_run, "_record", interrupted)
    with pytest.raises(KeyboardInterrupt):
        batch.run_batch(batch.read_manifest(m), out, workers=1, progress=False)
    recs = records(out)
    item = json.loads((out / "items" / "f" / batch.ITEM_JSON).read_text())
    assert [r["id"] for r in recs] == ["f"] and recs[0]["status"] == "done"
    assert recs[0]["attempt"] == item["attempt"] and recs[0]["recovered"]
    no_leftovers(out)


def test_cli_bad_manifest_and_options(tmp_path):
    m = tmp_path / "m.csv"
    m.write_text("id,input,segmnts\na,s,3\n")
    out = tmp_path / "out"
    proc = pcseg("batch", m, "--out", out)
    assert proc.returncode == 2 and "unknown key 'segmnts'" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
    m.write_text(f"id,input\na,{SAMPLES / 'sevenscenes_3'}\n")
    proc = pcseg("batch", m, "--out", out, "--engine", "spark")
    assert proc.returncode == 2 and "valid choices: local, ray" in proc.stderr
    proc = pcseg("batch", m, "--out", out, "--address", "x:1")
    assert proc.returncode == 2 and "needs --engine ray" in proc.stderr
    proc = pcseg("batch", m, "--out", out, "--workers", 0)
    assert proc.returncode == 2 and "workers is 0" in proc.stderr
    assert not out.exists()


def test_busy_output_folder_and_missing_ray(tmp_path, monkeypatch):
    items = [batch.BatchItem("s", "sequence", {"input": str(SAMPLES / "sevenscenes_3")})]
    out = tmp_path / "out"
    lock = batch.FolderLock(out / batch.STATE)
    try:
        with pytest.raises(InputError, match="is in use by another pcseg batch"):
            batch.run_batch(items, out, progress=False)
    finally:
        lock.release()
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(InputError, match=r"pip install 'pcseg\[ray\]'"):
        batch.run_batch(items, tmp_path / "out2", engine="ray", progress=False)
    assert not records(tmp_path / "out2")


@pytest.fixture
def ray_cluster():
    """A local Ray cluster of 2 CPUs owned by a helper process; gone when it exits."""
    pytest.importorskip("ray")
    code = ("import sys, ray; ray.init(address='local', num_cpus=2, include_dashboard=False); "
            "print(ray.get_runtime_context().gcs_address, flush=True); sys.stdin.read(); "
            "ray.shutdown()")
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        address = proc.stdout.readline().strip()
        assert address, "the Ray head did not start"
        yield address
    finally:
        proc.stdin.close()
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()


def test_ray_engine_local_cluster_per_run(tmp_path):
    ray = pytest.importorskip("ray")
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "seq", **SEQ}, {"id": "frame", **FRAME},
                                           {"id": "crash", **FRAME}])
    out = tmp_path / "out"
    run = batch.run_batch(batch.read_manifest(m), out, engine="ray", workers=2, progress=False,
                          item_command=faulty_worker.command({"crash": "segv"}))
    assert not ray.is_initialized()  # the run's cluster is stopped
    assert run.engine == "ray" and run.workers == 2 and run.engine_start_s > 0
    assert run.status("seq") == "done" and run.records["seq"]["frames"] == 3
    assert run.status("frame") == "done" and run.status("crash") == "failed"
    assert "SIGSEGV" in run.records["crash"]["error"]
    assert all(r["engine"] == "ray" for r in records(out))
    no_leftovers(out)


def test_ray_engine_existing_cluster(tmp_path, ray_cluster):
    m = write_jsonl(tmp_path / "m.jsonl", [{"id": "a", **SEQ}, {"id": "b", **SEQ}])
    out = tmp_path / "out"
    proc = pcseg("batch", m, "--out", out, "--engine", "ray", "--address", ray_cluster,
                 "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert sorted(r["id"] for r in records(out)) == ["a", "b"]
    assert "engine: ray, 2 worker(s)" in (out / "report.md").read_text()
    # resumed on the local engine: the results are shared, nothing is redone
    proc = pcseg("batch", m, "--out", out, "--no-progress")
    assert proc.returncode == 0 and len(records(out)) == 2


def test_a_pool_worker_whose_batch_died_while_it_started_exits():
    # A spawned worker reaches its initializer only after a new interpreter has started;
    # a batch killed in that time must not leave it waiting on the pool's queue.
    code = ("import os, sys; from pcseg.batch.worker import worker_init; "
            "worker_init(int(sys.argv[1])); print('running')")
    orphan = subprocess.run([sys.executable, "-c", code, str(os.getpid() + 10 ** 6)],
                            capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert orphan.returncode == 1 and "running" not in orphan.stdout
    child = subprocess.run([sys.executable, "-c", code, str(os.getpid())],
                           capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert child.returncode == 0 and child.stdout.strip() == "running", child.stderr
