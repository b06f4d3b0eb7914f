"""Energies and label hashes of fixed runs, to show that a change leaves the labels alone.

Runs the ``pcseg`` command (as a user would) on the shipped NYU frame and the three shipped
7-Scenes frames, in segments mode (ICM and alpha-expansion), in structure mode, and as one
sequence, and prints one row per run: the final energy and a SHA-1 of each labels.png.
Run it before and after a refactoring and compare the tables (``--json`` keeps one).

    .venv/bin/python benchmarks/label_hashes.py --json out/hashes_before.json
    .venv/bin/python benchmarks/label_hashes.py --compare out/hashes_before.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "data_samples"
NYU = ["--color", f"{SAMPLES}/nyu_0001/rgb.png", "--depth", f"{SAMPLES}/nyu_0001/depth_filled.png",
       "--depth-scale", "10000", "--intrinsics", f"{SAMPLES}/nyu_0001/intrinsics.json"]
SEVEN = SAMPLES / "sevenscenes_3"


def seven(i):
    return ["--color", f"{SEVEN}/frame-{i:06d}.color.jpg",
            "--depth", f"{SEVEN}/frame-{i:06d}.depth.png", "--depth-scale", "1000",
            "--fx", "585", "--fy", "585", "--cx", "320", "--cy", "240"]


RUNS = {
    "nyu_0001 icm": ["label", *NYU],
    "nyu_0001 expansion": ["label", *NYU, "--solver", "expansion"],
    "nyu_0001 structure": ["label", *NYU, "--labels", "structure"],
    **{f"7scenes_{i} icm": ["label", *seven(i)] for i in range(3)},
    "7scenes_1 structure": ["label", *seven(1), "--labels", "structure"],
    "7scenes sequence": ["sequence", str(SEVEN)],
    "7scenes sequence structure": ["sequence", str(SEVEN), "--labels", "structure"],
}


def _sha(path):
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:12]


def run_one(name, argv, tmp):
    out = Path(tmp) / name.replace(" ", "_")
    quiet = ["--no-progress"] if argv[0] == "sequence" else []
    cmd = [sys.executable, "-m", "pcseg", *argv, "--out", str(out), "--no-render", "-q", *quiet]
    subprocess.run(cmd, check=True)
    summary = json.loads((out / "summary.json").read_text())
    if argv[0] == "label":
        return {"energy": round(summary["energy"], 3), "labels": _sha(out / "labels.png")}
    frames = sorted((out / "labels").glob("*.png"))
    energies = [round(f["energy"], 3) for f in summary["frames"]]
    return {"energy": energies, "labels": [_sha(f) for f in frames]}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", help="write the table as JSON")
    p.add_argument("--compare", help="JSON of an earlier run: say which rows differ")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rows = {name: run_one(name, cmd, tmp) for name, cmd in RUNS.items()}
    print("| run | energy | labels.png SHA-1 |\n|---|---|---|")
    for name, r in rows.items():
        print(f"| {name} | {r['energy']} | {r['labels']} |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        changed = [n for n in rows if before.get(n) != rows[n]]
        print("same as before" if not changed else f"changed: {', '.join(changed)}")
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
