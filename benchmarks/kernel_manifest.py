"""Record which kernels each command compiles, for ``pcseg/precompile_kernels.json``.

Runs each command of :data:`RUNS` (``pcseg label``, ``sequence``, ``map`` in their label
modes and solvers) on the shipped frames, each in a process of its own with an empty
kernel cache and no helper, and lists every pcseg kernel numba compiles, with the types of
its arguments, in the order of first use: what :mod:`pcseg.precompile` has a helper
process compile ahead on a first run. Write the list after changing what a kernel takes
or which kernels a command calls; ``--check`` (a test runs it) says whether the
installed list is still what the commands compile.

    .venv/bin/python benchmarks/kernel_manifest.py            # rewrite the manifest
    .venv/bin/python benchmarks/kernel_manifest.py --check    # exit 1 when out of date
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

# The shipped frames' command lines, as label_hashes.py (beside this script) runs them.
from label_hashes import NYU, ROOT, SEVEN

MANIFEST = ROOT / "pcseg" / "precompile_kernels.json"

#: Manifest key (command, label mode, solver: see ``pcseg.apps.common.run``) -> command line.
RUNS = {
    "label segments icm": ["label", *NYU],
    "label segments expansion": ["label", *NYU, "--solver", "expansion"],
    "label structure icm": ["label", *NYU, "--labels", "structure"],
    "sequence segments icm": ["sequence", str(SEVEN)],
    "sequence structure icm": ["sequence", str(SEVEN), "--labels", "structure"],
    "map structure icm": ["map", str(SEVEN)],
}

# Runs inside the recording process: numba's compile events of pcseg's kernels, in order
# (a kernel that another kernel calls is compiled while its caller is: listed after it).
RECORDER = """
import json, sys
from numba.core import event
calls = []
class Recorder(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        if (f.__module__ or "").startswith("pcseg"):
            calls.append([f.__module__, f.__qualname__, [str(t) for t in ev.data["args"]]])
    def on_end(self, ev):
        pass
event.register("numba:compile", Recorder())
from pcseg.apps.main import main
status = main(sys.argv[1:])
print(json.dumps({"status": status, "calls": calls}))
"""


def record(argv: list[str]) -> list[list]:
    """The kernels one command line compiles on an empty cache, in order."""
    with tempfile.TemporaryDirectory(prefix="pcseg-manifest-") as tmp:
        env = {**os.environ, "PCSEG_CACHE_DIR": f"{tmp}/cache", "PCSEG_COMPILE_AHEAD": "0"}
        env.pop("NUMBA_CACHE_DIR", None)
        quiet = ["--no-render", "-q"] + ([] if argv[0] == "label" else ["--no-progress"])
        proc = subprocess.run([sys.executable, "-c", RECORDER, *argv, *quiet,
                               "--out", f"{tmp}/out"],
                              env=env, capture_output=True, text=True, cwd=tmp)
    if proc.returncode != 0:
        raise RuntimeError(f"pcseg {' '.join(argv)} failed ({proc.returncode}): "
                           f"{proc.stderr.strip()[-500:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    if result["status"] != 0:
        raise RuntimeError(f"pcseg {' '.join(argv)} exited {result['status']}: "
                           f"{proc.stderr.strip()[-500:]}")
    return result["calls"]


def recorded() -> dict:
    """The manifest as the commands compile it now."""
    with ThreadPoolExecutor(max(1, min(2, os.cpu_count() or 1))) as pool:
        calls = dict(zip(RUNS, pool.map(record, RUNS.values())))
    return {"about": "pcseg kernels by command, in the order of first use; written by "
                     "benchmarks/kernel_manifest.py, read by pcseg.precompile",
            "commands": calls}


def _dumps(manifest: dict) -> str:
    """The manifest as JSON with one kernel call a line (diffs show what changed)."""
    blocks = []
    for key, calls in manifest["commands"].items():
        rows = ",\n".join(f"   {json.dumps(call)}" for call in calls)
        blocks.append(f"  {json.dumps(key)}: [\n{rows}\n  ]")
    body = ",\n".join(blocks)
    return (f'{{\n "about": {json.dumps(manifest["about"])},\n "commands": {{\n{body}\n }}\n}}\n')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the installed manifest instead of writing it")
    args = parser.parse_args()
    now = recorded()
    if args.check:
        old = json.loads(MANIFEST.read_text())["commands"]
        stale = [k for k in now["commands"] if old.get(k) != now["commands"][k]]
        stale += [k for k in old if k not in now["commands"]]
        if stale:
            print(f"{MANIFEST.name} is out of date for: {', '.join(stale)}; rewrite it with "
                  f"{Path(__file__).relative_to(ROOT)}", file=sys.stderr)
            return 1
        print(f"{MANIFEST.name} is current ({len(old)} commands)")
        return 0
    MANIFEST.write_text(_dumps(now))
    print(f"wrote {MANIFEST} ({sum(map(len, now['commands'].values()))} kernel calls)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
