"""Quality and cost of ``pcseg map``: synthetic accuracy, real-sequence planarity, speed.

Runs, in one process (so that the timings compare):

``synthetic``
    A synthetic capture (:mod:`pcseg.synth`, rectangular room or with ``--synthetic-shape
    polygon`` one with corners cut, true poses, Kinect noise)
    mapped in structure mode: the share of map vertices whose label's structure class is
    the ground truth's (nearest room triangle), the floor's height (z = 0 expected) and
    whether every ground-truth wall seen got a wall label of its own.
``sevenscenes``, ``redwood``, ``redwood-odometry``, ``sevenscenes-odometry``
    7-Scenes redkitchen with its poses, the Redwood living room with its trajectory, the
    same Redwood frames and the 7-Scenes frames through RGB-D odometry alone: the RMS
    distance of the floor and wall vertices to their fitted planes, the walls' tilt from
    vertical, frames used.

``scale``
    Memory against frames: one synthetic room (640x480, Kinect noise) with the camera
    going round it for ``--scale-frames`` frames at 30 fps, and the same path sampled
    at a tenth of the rate (every 10th pose: the same mapped volume, a tenth of the
    frames); ``pcseg map --fuse-every 1`` on each in a child process, its peak RSS
    (``os.wait4``'s ``ru_maxrss``, as ``/usr/bin/time -v`` reports it) and wall time.

For each: ms per frame of labeling + fusion (mean over the run), of the fusion alone
(median: TSDF integration and label votes), peak RSS; and, measured in the same run on
the same frames and poses, Open3D's own ``VoxelBlockGrid`` integration (tsdf, weight,
colour) as the reference cost of fusion. Writes ``OUT/map_quality.json`` and
``OUT/map_quality.md`` and each map under ``OUT/<name>/``.

    .venv/bin/python benchmarks/map_quality.py                      # all runs but scale
    .venv/bin/python benchmarks/map_quality.py --max-frames 30 --runs synthetic sevenscenes
    .venv/bin/python benchmarks/map_quality.py --runs synthetic --seeds 7 21 22 23
    .venv/bin/python benchmarks/map_quality.py --runs synthetic --seeds 11 12 13 14 {40..49}
    .venv/bin/python benchmarks/map_quality.py --runs synthetic --seeds 31 32 33 {50..59}
    .venv/bin/python benchmarks/map_quality.py --runs scale --scale-frames 1000   # ~30 min
    # keyframes: the same 40-frame path rendered at 9 fps (120 frames), every 1st/2nd/3rd
    .venv/bin/python benchmarks/map_quality.py --runs synthetic --seeds 11 12 \
        --synthetic-frames 120 --synthetic-fps 9 --fuse-every 1 2 3

The layout's thresholds were chosen on rooms 11-14 and 40-49 and reported on 31-33 and
50-59 (bash expands ``{40..49}``).

``--fuse-every`` N (several: one row per N, ``NAME-feN``) maps every N-th frame
(keyframes; ``pcseg map --fuse-every``); a synthetic capture is rendered once for all N.
``--synthetic-fps`` renders the synthetic path at another frame rate (the path is a
function of time: 120 frames at 9 fps are the 40 poses of 3 fps and two between each).

On a shared machine keep ``--max-frames`` small; timings are noisy then (compare ratios).
"""

import argparse
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pcseg import synth  # noqa: E402
from pcseg.evaluation.speed import run_process  # noqa: E402
from pcseg.fusion import map_job, transform_points_back  # noqa: E402
from pcseg.io import open_sequence  # noqa: E402

DATA = ROOT.parent / "shared" / "data"
REAL = {
    "sevenscenes": (DATA / "sevenscenes_redkitchen", {}),
    "redwood": (DATA / "redwood_livingroom1" / "clean_micro211", {}),
    "redwood-odometry": (DATA / "redwood_livingroom1" / "clean_micro211", {"no_poses": True}),
    "sevenscenes-odometry": (DATA / "sevenscenes_redkitchen", {"no_poses": True}),
}
RUNS = ("synthetic", *REAL, "scale")


def open3d_reference_ms(folder, summary, voxel_m, depth_max_m, max_frames):
    """Median ms per frame of Open3D's own VoxelBlockGrid integration (tsdf, weight,
    colour) of the frames and poses the map used (its keyframes)."""
    import open3d as o3d
    import open3d.core as o3c
    poses = np.loadtxt(Path(summary["out"]) / "poses.txt")
    names = {s["name"] for s in summary["skipped"]}
    m = np.array(summary["map_from_world"])
    seq = open_sequence(folder)
    vbg = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight", "color"),
                                        (o3c.float32, o3c.float32, o3c.float32),
                                        ((1), (1), (3)), voxel_m, 8, 2000, o3c.Device("CPU:0"))
    times, k = [], 0
    for i in range(0, min(max_frames, len(seq)), summary.get("fuse_every", 1)):
        if k >= len(poses):
            break
        frame = seq[i]
        if frame.name in names:
            continue
        q = poses[k]
        k += 1
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat(q[4:]).as_matrix()
        pose[:3, 3] = q[1:4]
        world = np.linalg.inv(m) @ pose
        depth = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(frame.depth_m)))
        color = o3d.t.geometry.Image(o3c.Tensor(frame.color.astype(np.float32) / 255))
        intr = o3c.Tensor(frame.intrinsics.matrix)
        ext = o3c.Tensor(np.linalg.inv(world))
        t0 = time.perf_counter()
        blocks = vbg.compute_unique_block_coordinates(depth, intr, ext, 1.0, depth_max_m)
        vbg.integrate(blocks, depth, color, intr, intr, ext, 1.0, depth_max_m)
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)) if times else None


def synthetic_capture(folder, n_frames, seed, width, shape="rect", fps=3.0):
    room = synth.make_room(seed, shape=shape)
    frames = synth.make_sequence(seed, n_frames, width=width, height=width * 3 // 4,
                                 fps=fps, room=room, noise=True)
    synth.write_sequence(folder, frames)
    return room


def synthetic_scores(result, room):
    import open3d as o3d
    lmap = result.map
    world = transform_points_back(lmap.alignment.map_from_world, lmap.points)
    ans = room.scene().compute_closest_points(o3d.core.Tensor(world.astype(np.float32)))
    tri = ans["primitive_ids"].numpy()
    gt_class, gt_inst = room.triangle_classes[tri], room.triangle_instances[tri]
    ids = {"floor": synth.FLOOR, "ceiling": synth.CEILING, "other": synth.OTHER}
    cls = np.array([ids.get(n, synth.WALL) for n in lmap.names])
    owners, seen = [], 0
    for inst in np.unique(gt_inst):
        m = gt_inst == inst
        if room.instance_classes[inst] == synth.WALL and m.sum() >= 200:
            seen += 1
            owner = int(np.bincount(lmap.labels[m]).argmax())
            if lmap.names[owner].startswith("wall-"):
                owners.append(owner)
    floor = lmap.points[lmap.labels == lmap.names.index("floor"), 2]
    return {"class_agreement": float((cls[lmap.labels] == gt_class).mean()),
            "walls_seen": seen, "walls_with_own_label": len(set(owners)),
            "floor_median_z_m": float(np.median(floor)) if len(floor) else None}


def run_one(name, folder, options, out, max_frames, voxel_m):
    opts = {"input": str(folder), "voxel_size": voxel_m, "no_progress": True,
            "max_frames": max_frames, **options}
    t0 = time.perf_counter()
    result = map_job(opts, out / name)
    wall_s = time.perf_counter() - t0
    s = json.loads((out / name / "summary.json").read_text())
    s["out"] = str(out / name)
    fits = s["plane_fits"]
    walls = {k: v for k, v in fits.items() if k.startswith("wall-")}
    row = {
        "frames_used": s["frames_used"], "frames_labeled": s["frames_labeled"],
        "frames_input": s["frames_input"], "fuse_every": s["fuse_every"],
        "pose_source": s["pose_source"], "labels": s["labels"],
        "floor_rms_m": fits.get("floor", {}).get("rms_m"),
        "floor_inlier_rms_m": fits.get("floor", {}).get("inlier_rms_m"),
        "wall_rms_m": {k: v["rms_m"] for k, v in walls.items()},
        "wall_inlier_rms_m": {k: v["inlier_rms_m"] for k, v in walls.items()},
        "wall_tilt_deg_max": max((abs(v["tilt_from_vertical_deg"]) for v in walls.values()),
                                 default=None),
        "label_areas_m2": s["label_areas_m2"],
        "ms_per_frame_labeling_and_fusion": s["ms_per_frame"]["labeling_and_fusion_mean"],
        "ms_per_input_frame_labeling_and_fusion":
            s["ms_per_frame"]["labeling_and_fusion_mean_per_input_frame"],
        "ms_per_frame_by_stage": s["ms_per_frame"]["median_by_stage"],
        "finish_ms": s["ms"], "peak_rss_mb": s["peak_rss_mb"], "wall_s": wall_s,
        "voxel_memory_mb": s["voxel_memory_mb"], "vertices": s["vertices"],
    }
    row["open3d_integration_ms"] = open3d_reference_ms(folder, s, voxel_m, opts.get(
        "depth_max", 10.0), max_frames or 10 ** 9)
    return result, row


def scale_rows(tmp, out, n_frames, seed, voxel_m):
    """Peak RSS of ``pcseg map`` on the same room and path at n_frames and n_frames/10."""
    room = synth.make_room(seed, shape="rect")
    rows = {}
    for n, fps in ((n_frames // 10, 3.0), (n_frames, 30.0)):
        folder = Path(tmp) / f"scale{n}"
        synth.write_sequence(folder, synth.make_sequence(seed, n, room=room, fps=fps,
                                                         noise=True))
        dest = out / f"scale-{n}"
        run = run_process([sys.executable, "-m", "pcseg", "map", str(folder), "--out",
                           str(dest), "--overwrite", "--no-progress", "-q", "--voxel-size",
                           str(voxel_m), "--fuse-every", "1"])  # memory against frames mapped
        status, peak_mb, wall_s = run.returncode, run.peak_rss_mb, run.seconds
        s = json.loads((dest / "summary.json").read_text()) if status == 0 else {}
        rows[f"scale-{n}"] = {"frames": n, "exit_status": status, "peak_rss_mb": peak_mb,
                              "wall_s": wall_s, "voxel_memory_mb": s.get("voxel_memory_mb"),
                              "voxel_blocks": s.get("voxel_blocks"),
                              "vertices": s.get("vertices")}
        print(f"scale-{n}: {json.dumps(rows[f'scale-{n}'])}", file=sys.stderr)
    return rows


def markdown(rows):
    lines = ["| run | frames used/labeled/input | floor RMS (inliers) mm "
             "| wall RMS (inliers) mm | max wall tilt deg "
             "| label+fuse ms/frame (/input frame) | fuse ms/frame | Open3D TSDF ms/frame "
             "| peak RSS MiB |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        if name.startswith("scale-"):
            continue
        st = r["ms_per_frame_by_stage"]
        fuse = (st.get("fuse") or 0) + (st.get("votes") or 0)
        walls = ", ".join(f"{1e3 * r['wall_rms_m'][k]:.0f} ({1e3 * r['wall_inlier_rms_m'][k]:.0f})"
                          for k in r["wall_rms_m"])
        floor = "-" if r["floor_rms_m"] is None else \
            f"{1e3 * r['floor_rms_m']:.0f} ({1e3 * r['floor_inlier_rms_m']:.0f})"
        tilt = "-" if r["wall_tilt_deg_max"] is None else f"{r['wall_tilt_deg_max']:.1f}"
        o3d_ms = "-" if r["open3d_integration_ms"] is None else f"{r['open3d_integration_ms']:.1f}"
        lines.append(f"| {name} | {r['frames_used']}/{r['frames_labeled']}/{r['frames_input']}"
                     f" | {floor} | {walls or '-'} | {tilt} | "
                     f"{r['ms_per_frame_labeling_and_fusion']:.0f} "
                     f"({r['ms_per_input_frame_labeling_and_fusion']:.0f}) | "
                     f"{fuse:.1f} | {o3d_ms} | {r['peak_rss_mb']:.0f} |")
    extra = [f"- {n}: class agreement {r['class_agreement']:.4f}, walls with their own label "
             f"{r['walls_with_own_label']}/{r['walls_seen']}, floor median z "
             f"{1e3 * r['floor_median_z_m']:.1f} mm" for n, r in rows.items()
             if "class_agreement" in r]
    extra += [f"- {n}: {r['frames']} frames, peak RSS {r['peak_rss_mb']:.0f} MiB, voxel "
              f"memory {r['voxel_memory_mb'] or 0:.0f} MiB, {r['wall_s']:.0f} s"
              for n, r in rows.items() if n.startswith("scale-")]
    return "\n".join(lines + [""] + extra) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", nargs="+", default=[r for r in RUNS if r != "scale"],
                    choices=RUNS)
    ap.add_argument("--max-frames", type=int, default=None)
    ap.add_argument("--voxel-size", type=float, default=0.02)
    ap.add_argument("--synthetic-frames", type=int, default=40)
    ap.add_argument("--synthetic-fps", type=float, default=3.0,
                    help="frame rate the synthetic path is rendered at (same path)")
    ap.add_argument("--fuse-every", type=int, nargs="+", default=[1],
                    help="keyframe intervals (several: one row per interval, NAME-feN)")
    ap.add_argument("--synthetic-width", type=int, default=320)
    ap.add_argument("--synthetic-shape", choices=("rect", "polygon"), default="rect",
                    help="synthetic rooms' footprint (polygon: one or two corners cut)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[7],
                    help="synthetic rooms (several: rows synthetic-SEED)")
    ap.add_argument("--scale-frames", type=int, default=1000)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "map_quality")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.runs:
            if name == "synthetic":
                n = args.synthetic_frames if args.max_frames is None else \
                    min(args.synthetic_frames, args.max_frames)
                for seed in args.seeds:
                    base = name if len(args.seeds) == 1 else f"{name}-{seed}"
                    folder = Path(tmp) / base
                    room = synthetic_capture(folder, n, seed, args.synthetic_width,
                                             args.synthetic_shape, args.synthetic_fps)
                    for every in args.fuse_every:
                        key = base + (f"-fe{every}" if len(args.fuse_every) > 1 else "")
                        result, row = run_one(key, folder, {"fuse_every": every}, args.out,
                                              None, args.voxel_size)
                        row.update(synthetic_scores(result, room))
                        rows[key] = row
                        print(f"{key}: {json.dumps(row)}", file=sys.stderr)
                continue
            if name == "scale":
                rows.update(scale_rows(tmp, args.out, args.scale_frames, args.seeds[0],
                                       args.voxel_size))
                continue
            folder, options = REAL[name]
            if not folder.exists():
                print(f"{name}: {folder} missing, skipped", file=sys.stderr)
                continue
            for every in args.fuse_every:
                key = name + (f"-fe{every}" if len(args.fuse_every) > 1 else "")
                _, row = run_one(key, folder, {**options, "fuse_every": every}, args.out,
                                 args.max_frames, args.voxel_size)
                rows[key] = row
                print(f"{key}: {json.dumps(row)}", file=sys.stderr)
    (args.out / "map_quality.json").write_text(json.dumps(rows, indent=1) + "\n")
    table = markdown(rows)
    (args.out / "map_quality.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
