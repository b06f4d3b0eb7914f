"""``pcseg bench``: per-stage timings, energies, baselines measured in the same run.

Every figure is a median over ``--repeats`` runs. Baselines are measured in the same
process on the same frames, and reported as ratios:

- Open3D's legacy ``estimate_normals`` (KD-tree, 30 neighbours) vs the organized normal map;
- single-scale alpha-expansion vs multi-scale ICM and multi-scale expansion (time, energy);
- pydensecrf2 (dense CRF) when it is installed.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from pathlib import Path

from pcseg.apps import common
from pcseg.errors import InputError

log = logging.getLogger("pcseg.bench")

EXAMPLES = """\
  pcseg bench                          # the full suite, one thread, table + out/bench.json
  pcseg bench --quick                  # 640x480 frames only, 3 repeats
  pcseg bench --threads 2 --json out/bench2.json
"""

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"


def build_parser():
    p = common.parser("pcseg bench", __doc__.splitlines()[0][len("``pcseg bench``: "):],
                      EXAMPLES)
    p.add_argument("--repeats", type=int, default=5, help="runs per measurement (median)")
    p.add_argument("--threads", type=int, default=1,
                   help="threads for OpenMP, numba and OpenCV (1 = one core)")
    p.add_argument("--quick", action="store_true",
                   help="640x480 frames only, fewer repeats, no scaling figures")
    p.add_argument("--json", default="out/bench.json", help="where to write the results")
    common.add_logging_args(p)
    return p


def _pin_threads(n):
    # Must happen before numpy / Open3D / numba start their thread pools.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)


def median_ms(func, repeats):
    """Median wall time of ``func()`` in milliseconds, and its last result."""
    import numpy as np
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = func()
        times.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(times)), out


def bench_frames(quick):
    """(name, Frame, read function or None) for the real and synthetic frames."""
    from pcseg import synth
    from pcseg.io import open_sequence
    from pcseg.io import load_frame
    nyu = SAMPLES / "nyu_0001"

    def read_nyu():
        return load_frame(nyu / "rgb.png", nyu / "depth_filled.png", nyu / "intrinsics.json",
                          depth_scale=10000)

    frames = [("nyu-0001 640x480", read_nyu(), read_nyu)]
    kitchen = SHARED / "sevenscenes_redkitchen"
    seq = open_sequence(kitchen if kitchen.is_dir() else SAMPLES / "sevenscenes_3")
    frames.append(("7scenes 640x480", seq[0], lambda: seq[0]))
    sizes = [(640, 480)] if quick else [(320, 240), (640, 480), (1280, 960)]
    for w, h in sizes:
        f = next(iter(synth.make_sequence(0, 1, width=w, height=h))).frame
        frames.append((f"synth {w}x{h}", f, None))
    return frames


def stage_times(frame, read, repeats, config):
    """Per-stage medians for one frame (sequence mode: warm model, previous labels)."""
    import tempfile

    import cv2

    from pcseg.output import ply
    from pcseg.crf import features as F
    from pcseg.cloud.organized import organized_cloud
    from pcseg.pipeline.frame import build_terms, label_frame
    from pcseg.crf.pyramid import build_pyramid
    from pcseg.crf.solvers import solve

    first = label_frame(frame, config)
    model = first.model.refit(first.features, first.labels)
    prev = first.labels
    row = {}
    if read is not None:
        row["read"], _ = median_ms(read, repeats)
    row["organize+normals"], cloud = median_ms(
        lambda: organized_cloud(frame.depth_m, frame.intrinsics, config.bilateral_kernel_px,
                                normal_smooth_px=config.normal_smooth_px), repeats)

    def feats():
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


def sequence_times(n_frames, config):
    """Per-frame medians over consecutive real frames in sequence mode.

    The frames (7-Scenes redkitchen, or the 3 shipped ones) are read first, then labeled
    by :func:`pcseg.sequence.label_sequence` with warped inter-frame cliques: the model
    and labels are carried from frame to frame, as ``pcseg sequence`` does. The first
    frame (k-means, several rounds) is left out of the medians.
    """
    import numpy as np

    from pcseg.io import open_sequence
    from pcseg.pipeline.sequence import label_sequence
    kitchen = SHARED / "sevenscenes_redkitchen"
    seq = open_sequence(kitchen if kitchen.is_dir() else SAMPLES / "sevenscenes_3")
    frames = [seq[i] for i in range(min(n_frames, len(seq)))]
    out = {"frames": len(frames), "source": seq.name}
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


def solver_comparison(terms, repeats):
    """Energy and time of each solver on the same single-frame terms, from a cold start
    (no previous frame); multi-scale with the pipeline's default uncertain-pixel band."""
    from pcseg.pipeline.frame import LabelConfig
    from pcseg.crf.solvers import solve
    band = LabelConfig().band_px
    rows = {}
    for name, solver, levels in (("icm multi-scale", "icm", 3),
                                 ("icm single-scale", "icm", 1),
                                 ("expansion multi-scale", "expansion", 3),
                                 ("expansion single-scale (baseline)", "expansion", 1)):
        reps = max(1, repeats // 2) if solver == "expansion" else repeats
        ms, res = median_ms(lambda: solve(terms, solver, levels, band_px=band), reps)
        rows[name] = {"ms": ms, "energy": res.energy}
    base = rows["expansion single-scale (baseline)"]
    for r in rows.values():
        r["time_ratio_vs_baseline"] = r["ms"] / base["ms"]
        r["energy_ratio_vs_baseline"] = r["energy"] / base["energy"]
    return rows


def normals_baseline(frame, cloud, repeats):
    """Legacy Open3D KD-tree normals vs the organized normal map on the same points."""
    import numpy as np
    import open3d as o3d

    from pcseg.cloud.organized import organized_cloud
    pts = cloud.points[cloud.valid].astype(np.float64)

    def legacy():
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


def densecrf_baseline(frame, terms, repeats):
    """pydensecrf2 on the same unaries, if it is installed."""
    try:
        import pydensecrf.densecrf as dcrf
    except ImportError:
        return {"available": False, "note": "pydensecrf2 not installed (pip install pcseg[bench])"}
    import numpy as np
    h, w = terms.shape
    k = terms.n_labels
    u = terms.unary - terms.unary.min(axis=2, keepdims=True)
    u = np.ascontiguousarray(u.transpose(2, 0, 1).reshape(k, -1), dtype=np.float32)

    def run():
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


def scaling(frame, model_cfg, repeats):
    """Solve time vs K and vs pyramid levels; cost of each energy term (640x480)."""
    from pcseg.crf import models
    from pcseg.crf.energy import LabelTie, tie_unary
    from pcseg.crf.features import compute_features
    from pcseg.cloud.organized import organized_cloud
    from pcseg.pipeline.frame import LabelConfig, build_terms, pairwise_weights
    from pcseg.crf.solvers import solve
    cloud = organized_cloud(frame.depth_m, frame.intrinsics)
    fe = compute_features(frame.color, cloud)
    out = {"vs_K": {}, "vs_levels": {}, "terms_ms": {}}
    for k in (2, 3, 5, 8, 12):
        model, init = models.kmeans_init(fe.lab, fe.normals, fe.valid, k)
        terms = build_terms(fe, model, LabelConfig(segments=k))
        out["vs_K"][k], _ = median_ms(lambda: solve(terms, "icm", 3), repeats)
    model, init = models.kmeans_init(fe.lab, fe.normals, fe.valid, 5)
    terms = build_terms(fe, model, LabelConfig())
    for levels in (1, 2, 3, 4, 5):
        out["vs_levels"][levels], _ = median_ms(lambda: solve(terms, "icm", levels), repeats)
    out["terms_ms"]["unary (colour+normal Gaussians)"], _ = median_ms(
        lambda: model.unaries(fe), repeats)
    out["terms_ms"]["pairwise (region/LBP weights)"], _ = median_ms(
        lambda: pairwise_weights(fe, LabelConfig()), repeats)
    out["terms_ms"]["inter-frame tie (as unary)"], _ = median_ms(
        lambda: tie_unary(LabelTie(init, 3.0), 5), repeats)
    return out


def print_table(results):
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
        out.append("  vs K:      " + ", ".join(f"K={k}: {v:.1f} ms" for k, v in sc["vs_K"].items()))
        out.append("  vs levels: " + ", ".join(f"{k}: {v:.1f} ms"
                                               for k, v in sc["vs_levels"].items()))
        out.append("  terms:     " + ", ".join(f"{k} {v:.1f} ms"
                                               for k, v in sc["terms_ms"].items()))
        px = {n: f["stages_ms"]["total (no read/export)"] / f["pixels"] * 1e6
              for n, f in frames.items() if n.startswith("synth")}
        out.append("  ns per pixel (total): " + ", ".join(f"{n}: {v:.0f}" for n, v in px.items()))
    budget = ""
    if "sequence" in results:
        budget = (f"; 33 ms budget vs sequence-mode label_frame "
                  f"{results['sequence']['3 levels']['label_frame_ms']:.1f} ms (whole step "
                  f"{results['sequence']['3 levels']['step_ms']:.1f} ms)")
    out.append(f"\npeak RSS {results['peak_rss_mb']:.0f} MiB; compiled kernels: "
               f"{results['numba']}{budget}")
    return "\n".join(out)


def run(args):
    if args.repeats < 1 or args.threads < 1:
        raise InputError("--repeats and --threads must be >= 1")
    _pin_threads(args.threads)
    import resource

    import cv2

    from pcseg import compiled
    from pcseg.atomic import write_text
    from pcseg.pipeline.frame import LabelConfig
    cv2.setNumThreads(args.threads)
    repeats = min(args.repeats, 3) if args.quick else args.repeats
    config = LabelConfig()
    results = {"threads": args.threads, "repeats": repeats, "numba": compiled.AVAILABLE,
               "frames": {}}
    # First, while the process is fresh, as ``pcseg sequence`` runs.
    log.info("bench: sequence mode")
    results["sequence"] = sequence_times(15 if args.quick else 40, config)
    for name, frame, read in bench_frames(args.quick):
        log.info("bench: %s", name)
        stages, terms, cloud, fe, model = stage_times(frame, read, repeats, config)
        results["frames"][name] = {
            "pixels": int(frame.depth_m.size), "stages_ms": stages,
            "solvers": solver_comparison(terms.with_ties([]), repeats),
            "normals": normals_baseline(frame, cloud, repeats),
            "densecrf": densecrf_baseline(frame, terms, repeats)}
    if not args.quick:
        from pcseg import synth
        f = next(iter(synth.make_sequence(0, 1))).frame
        results["scaling"] = scaling(f, config, repeats)
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    table = print_table(results)
    print(table)
    write_text(args.json, json.dumps(results, indent=1) + "\n")
    return common.EXIT_OK


def main(argv=None):
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg bench", run, args)


if __name__ == "__main__":
    sys.exit(main())
