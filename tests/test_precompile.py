"""A first run's helper process and its list of kernels (pcseg.precompile)."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pcseg import compiled, precompile

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "data_samples" / "sevenscenes_3"
KEY = "sequence segments icm"

needs_numba = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed or disabled")
needs_two_cpus = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2,
                                    reason="the helper runs only with a second CPU")


def _env(cache: Path, **extra: str) -> dict[str, str]:
    env = {**os.environ, "PCSEG_CACHE_DIR": str(cache), **extra}
    env.pop("NUMBA_CACHE_DIR", None)
    return env


@needs_numba
def test_every_listed_kernel_exists_and_its_types_print_back():
    listed = precompile.manifest()
    assert {"label segments icm", "label structure icm", KEY, "sequence structure icm",
            "map structure icm"} <= set(listed)
    for calls in listed.values():
        assert calls
        for call in calls:
            kernel = precompile._dispatcher(call)
            assert len(inspect.signature(kernel.py_func).parameters) == len(call.args)
            assert [str(precompile.numba_type(a)) for a in call.args] == list(call.args)


@needs_numba
@pytest.mark.parametrize("text", ["list(int64)", "array(float32, 2d, C", "array(float32, 0d, C)",
                                  "array(float32, 2d, X)", "none", "pyobject", "complex64",
                                  "array(pyobject, 1d, C)"])
def test_other_types_are_refused(text):
    with pytest.raises(ValueError, match="numba"):
        precompile.numba_type(text)


@needs_numba
def test_the_types_are_those_numba_sees_in_arrays():
    a = np.zeros((2, 3), np.float32)
    ro = a.copy()
    ro.flags.writeable = False
    import numba
    for value in (a, a[:, ::2], a.T, ro, np.zeros(4, bool), np.zeros((1, 1, 1), np.int32)):
        assert precompile.numba_type(str(numba.typeof(value))) == numba.typeof(value)


def test_unlisted_commands_start_nothing():
    assert precompile.start("label segments no-such-solver") is None
    assert precompile.stop(None) is None


_START = """
import json, sys
from pcseg import precompile
calls = precompile.manifest()[sys.argv[1]]
before = len(precompile.missing(calls))
helper = precompile.start(sys.argv[1])
if helper is not None:
    helper.join()
print(json.dumps({"before": before, "started": helper is not None,
                  "exit": None if helper is None else helper.exitcode,
                  "after": len(precompile.missing(calls)), "listed": len(calls)}))
"""


def _start(cache: Path, cpus: set[int] | None = None, **env: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _START, KEY], env=_env(cache, **env),
                         capture_output=True, text=True, timeout=300, check=True,
                         preexec_fn=None if cpus is None else lambda: os.sched_setaffinity(0, cpus))
    return json.loads(out.stdout.strip().splitlines()[-1])


@needs_numba
def test_one_cpu_starts_no_helper(tmp_path):
    got = _start(tmp_path / "cache", cpus={sorted(os.sched_getaffinity(0))[0]})
    assert got["before"] == got["listed"] and not got["started"]


@needs_numba
@needs_two_cpus
def test_the_switch_starts_no_helper(tmp_path):
    got = _start(tmp_path / "cache", **{precompile.SWITCH: "0"})
    assert got["before"] == got["listed"] and not got["started"]


@needs_numba
@needs_two_cpus
def test_the_helper_fills_the_cache_and_a_full_cache_starts_none(tmp_path):
    first = _start(tmp_path / "cache")
    assert first["started"] and first["exit"] == 0
    assert first["before"] == first["listed"] and first["after"] == 0
    again = _start(tmp_path / "cache")
    assert again == {"before": 0, "started": False, "exit": None, "after": 0,
                     "listed": first["listed"]}


def _sequence(cache: Path, out: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pcseg", "sequence", str(SEVEN), "--max-frames",
                           "1", "--no-render", "--no-progress", "-v", "--out", str(out)],
                          env=_env(cache, **env), capture_output=True, text=True, timeout=300)


@needs_numba
@needs_two_cpus
def test_a_first_run_with_its_helper_labels_as_one_without(tmp_path):
    cache = tmp_path / "cache"
    run = _sequence(cache, tmp_path / "helped")
    assert run.returncode == 0, run.stderr
    listed = len(precompile.manifest()[KEY])
    said = [line for line in run.stderr.splitlines() if "compiling the numba kernels" in line]
    assert len(said) == 1 and f"{listed} of them by a second process" in said[0]
    # The warp is first in the helper's order and a one-frame run never calls it: only the
    # helper can have compiled it.
    warp = [c for c in precompile.manifest()[KEY] if c.name == "_warp_zbuffer_kernel"]
    assert len(warp) == 1
    check = subprocess.run(
        [sys.executable, "-c", "import sys; from pcseg import precompile; calls = [c for c in "
         f"precompile.manifest()[{KEY!r}] if c.name == '_warp_zbuffer_kernel']; "
         "sys.stdout.write(str(len(precompile.missing(calls))))"],
        env=_env(cache), capture_output=True, text=True, timeout=120, check=True)
    assert check.stdout == "0"
    alone = _sequence(cache, tmp_path / "alone", PCSEG_COMPILE_AHEAD="0")
    assert alone.returncode == 0, alone.stderr
    assert "ahead" not in alone.stderr
    name = "labels/000000.png"
    assert (tmp_path / "helped" / name).read_bytes() == (tmp_path / "alone" / name).read_bytes()


@needs_numba
def test_the_list_is_what_the_commands_compile():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "kernel_manifest.py"),
                          "--check"], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr + out.stdout


@pytest.mark.parametrize("command, argv, key", [
    ("label", ["--color", "c.png", "--depth", "d.png"], "label segments icm"),
    ("label", ["--color", "c.png", "--depth", "d.png", "--solver", "expansion"],
     "label segments expansion"),
    ("label", ["--color", "c.png", "--depth", "d.png", "--labels", "structure"],
     "label structure icm"),
    ("sequence", ["seq"], KEY),
    ("sequence", ["seq", "--labels", "structure"], "sequence structure icm"),
    ("map", ["seq"], "map structure icm"),
])
def test_each_command_line_finds_its_kernels_in_the_list(command, argv, key):
    import importlib

    from pcseg.apps.common import LABELING, precompile_key
    app = importlib.import_module(f"pcseg.apps.{command}")
    args = app.build_parser().parse_args([*argv, "--out", "o"])
    assert f"pcseg {command}" in LABELING
    assert precompile_key(f"pcseg {command}", args) == key
    assert key in precompile.manifest()
