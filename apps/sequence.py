"""``pcseg sequence``: label a whole capture frame by frame with inter-frame cliques."""

from __future__ import annotations

import gc
import itertools
import json
import logging
import resource
import sys
import time
from pathlib import Path

import numpy as np

from pcseg.apps import common
from pcseg.apps.label import write_camera_render, write_frame_outputs
from pcseg.output import export
from pcseg.output.atomic import write_text
from pcseg.io import FORMATS, open_sequence
from pcseg.errors import InputError
from pcseg.pipeline.sequence import label_sequence, summarize_flicker
from pcseg.temporal.cliques import CLIQUE_MODES

log = logging.getLogger("pcseg.sequence")

EXAMPLES = """\
  # 7-Scenes (format detected), warped inter-frame cliques, full outputs every 25 frames
  pcseg sequence ../shared/data/sevenscenes_redkitchen --every 25 --out out/kitchen

  # the paper's same-pixel cliques on a Redwood folder, first 50 frames
  pcseg sequence ../shared/data/redwood_livingroom1/clean_micro211 --clique same-pixel \\
      --max-frames 50 --out out/redwood

  # camera rate on one core: later frames solved at full resolution only
  pcseg sequence ../shared/data/sevenscenes_redkitchen --warm-levels 1 --no-progress \
      --out out/kitchen_fast

  # a plain pair of folders
  pcseg sequence captures/ --format folders --color-glob 'rgb/*.png' \\
      --depth-glob 'depth/*.png' --depth-scale 1000 --intrinsics cam.json --out out/c
"""

THUMBNAILS = 12


def build_parser():
    p = common.parser("pcseg sequence", "Label every frame of an RGB-D sequence in order, "
                      "tying each frame to the previous frame's labels (beta3), and write "
                      "per-frame labels, a sequence summary and a label-over-time strip.",
                      EXAMPLES)
    p.add_argument("input", help="sequence folder")
    p.add_argument("--format", default="auto",
                   help=f"layout: auto or one of {', '.join(FORMATS)}")
    p.add_argument("--intrinsics", help="intrinsics JSON overriding the layout's")
    p.add_argument("--depth-scale", type=float, help="depth units per metre (folders format)")
    p.add_argument("--depth-max", type=float, default=10.0, dest="depth_max_m",
                   help="depths beyond this many metres are invalid")
    p.add_argument("--color-glob", help="colour file glob (folders format)")
    p.add_argument("--depth-glob", help="depth file glob (folders format)")
    p.add_argument("--clique", default="warped",
                   help=f"inter-frame cliques: {', '.join(CLIQUE_MODES)}")
    p.add_argument("--no-poses", action="store_true",
                   help="estimate motion by RGB-D odometry even when the layout has poses")
    p.add_argument("--start", type=int, default=0, help="first frame index")
    p.add_argument("--max-frames", type=int, help="label at most this many frames")
    p.add_argument("--later-rounds", type=int, default=1,
                   help="unsupervised rounds for frames after the first")
    common.add_model_args(p)
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output folder")
    o.add_argument("--every", type=int, default=0,
                   help="write overlay.png and cloud.ply for every N-th frame (0: none)")
    o.add_argument("--no-render", action="store_true", help="skip the render of the last frame")
    o.add_argument("--no-progress", action="store_true", help="no progress bar")
    common.add_logging_args(p)
    return p


def open_input(args):
    options = {k: v for k, v in (("depth_scale", args.depth_scale),
                                 ("color_glob", args.color_glob),
                                 ("depth_glob", args.depth_glob)) if v is not None}
    return open_sequence(args.input, args.format, depth_max_m=args.depth_max_m,
                         intrinsics=args.intrinsics, **options)


def structure_model_maker(config, max_walls):
    """make_model for label_sequence: the first frame's gravity and structure model."""
    from pcseg.structure.model import prepare_structure

    def make_model(frame, inputs):
        return prepare_structure(frame, config, max_walls=max_walls, inputs=inputs)[0]

    return make_model


def rss_mb():
    """Current resident memory in MiB (Linux), or NaN."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize() / 2 ** 20
    except OSError:
        return float("nan")


def run(args):
    config = common.config_from_args(args)
    common.check_labels_args(args)
    if args.every < 0 or args.start < 0 or (args.max_frames is not None and args.max_frames < 1):
        raise InputError("--every and --start must be >= 0 and --max-frames >= 1")
    model = common.load_model_arg(args)
    seq = open_input(args)
    stop = None if args.max_frames is None else args.start + args.max_frames
    n_total = len(range(len(seq))[args.start:stop])
    if n_total == 0:
        raise InputError(f"{args.input}: no frame to label (sequence has {len(seq)} frames, "
                         f"--start {args.start})")
    frames = itertools.islice(iter(seq), args.start, stop)
    out = Path(args.out)
    make_model = structure_model_maker(config, args.max_walls) \
        if args.labels == "structure" else None

    steps = label_sequence(frames, config, args.clique, model=model,
                           later_rounds=args.later_rounds, use_poses=not args.no_poses,
                           make_model=make_model)
    progress = None
    if not args.no_progress:
        from tqdm import tqdm
        progress = tqdm(total=n_total, unit="frame", desc="pcseg sequence", file=sys.stderr)
    per_frame, fractions, thumbs = [], [], []
    thumb_every = max(1, n_total // THUMBNAILS)
    last = None
    t_start = time.perf_counter()
    peak_rss = 0.0
    for step in steps:
        res, frame = step.result, step.frame
        stem = f"{step.index + args.start:06d}"
        export.write_labels_png(out / "labels" / f"{stem}.png", res.output_labels()[0])
        if args.every and step.index % args.every == 0:
            write_frame_outputs(out / "frames" / stem, frame, res)
        counts = np.bincount(res.labels[res.labels >= 0], minlength=res.model.n_labels)
        fractions.append(counts / max(counts.sum(), 1))
        if step.index % thumb_every == 0 and len(thumbs) < THUMBNAILS:
            thumbs.append(export.colorize(res.labels)[::4, ::4])
        rss = rss_mb()
        peak_rss = max(peak_rss, rss)
        per_frame.append({
            "index": step.index + args.start, "name": frame.name, "timestamp": frame.timestamp,
            "energy": res.energy, "ms": step.ms, "timings_ms": res.timings_ms,
            "clique": step.clique, "tied_fraction": step.tied_fraction,
            "flicker": None if not np.isfinite(step.flicker) else step.flicker,
            "motion": None if step.motion is None else
            {"method": step.motion.method, "ok": step.motion.ok, "fitness": step.motion.fitness},
            "label_counts": counts.tolist(), "rss_mb": rss})
        last = step
        if step.index == 0:
            # Everything alive now (modules, the first frame's model) lives as long as the
            # run: out of the garbage collector's full passes, which otherwise scan it
            # all (about 70 ms a pass on this machine) and stall a frame.
            gc.freeze()
        if progress:
            progress.update(1)
            progress.set_postfix(flicker=f"{step.flicker:.3f}" if np.isfinite(step.flicker)
                                 else "-")
    if progress:
        progress.close()
    if last is None:
        raise InputError(f"{args.input}: no frame could be read ({len(seq.skipped)} skipped: "
                         + "; ".join(f"{n}: {r}" for n, r in seq.skipped[:3]) + ")")
    total_s = time.perf_counter() - t_start
    names = last.result.names
    # Structure sequences can gain wall labels on the way: pad earlier frames' fractions.
    fractions = [np.pad(f, (0, len(names) - len(f))) for f in fractions]
    export.write_image(out / "timeline.png", export.timeline_image(fractions, thumbs, names))
    write_frame_outputs(out / "last", last.frame, last.result)
    status = common.EXIT_OK
    render_error = None
    structure_summary = None
    if args.labels == "structure":
        from pcseg.structure.model import write_structure_outputs
        _, structure_summary = write_structure_outputs(
            out / "last", last.frame, last.result, last.result.model.gravity,
            render=not args.no_render)
        render_error = structure_summary.get("render_error")
        if render_error:
            status = common.EXIT_FAILED
    elif not args.no_render:
        try:
            write_camera_render(out / "last" / "render.png", last.frame, last.result)
        except RuntimeError as exc:
            render_error = str(exc)
            log.error("render.png not written: %s", exc)
            status = common.EXIT_FAILED
    ms = np.array([f["ms"] for f in per_frame])
    summary = {
        "input": str(args.input), "format": seq.format, "frames_listed": len(seq),
        "frames_labeled": len(per_frame),
        "skipped": [{"name": n, "reason": r} for n, r in seq.skipped],
        "clique_mode": args.clique, "parameters": config.to_dict(),
        "later_rounds": args.later_rounds,
        "labels": names,
        "flicker": summarize_flicker([f["flicker"] if f["flicker"] is not None else np.nan
                                      for f in per_frame]),
        "fallbacks": sum(1 for f in per_frame if f["motion"] and not f["motion"]["ok"]),
        "ms_per_frame": {"median": float(np.median(ms)), "mean": float(ms.mean()),
                         "first": float(ms[0])},
        "total_s": total_s,
        "peak_rss_mb": peak_rss,
        "frames": per_frame,
    }
    if render_error:
        summary["render_error"] = render_error
    if structure_summary is not None:
        summary["structure_last_frame"] = structure_summary
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    fl = summary["flicker"]["mean"]
    log.info("labeled %d frames (%d skipped) in %.1f s; flicker %s; peak RSS %.0f MiB",
             len(per_frame), len(seq.skipped), total_s,
             "n/a" if fl is None else f"{fl:.4f}", peak_rss)
    return status


def main(argv=None):
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg sequence", run, args)


if __name__ == "__main__":
    sys.exit(main())
