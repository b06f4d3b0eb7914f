"""``pcseg label``: label one RGB-D frame and write the labeled cloud and pictures."""

from __future__ import annotations

import json
import logging
import platform
import sys
import time
from pathlib import Path

import numpy as np

from pcseg.apps import common
from pcseg.output import export
from pcseg.output.atomic import write_text
from pcseg.errors import InputError
from pcseg.io import Intrinsics, load_frame
from pcseg.pipeline.frame import frame_inputs, label_frame

log = logging.getLogger("pcseg.label")

LABEL_MODES = common.LABEL_MODES

EXAMPLES = """\
  # the NYU frame shipped with pcseg (depth in 0.1 mm), alpha-expansion, per-region PLYs
  pcseg label --color data_samples/nyu_0001/rgb.png \\
      --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --solver expansion \\
      --per-region --out out/nyu_0001

  # a TUM frame (depth / 5000) with intrinsics on the command line, 8 segments
  pcseg label --color rgb.png --depth depth.png --depth-scale 5000 \\
      --fx 525 --fy 525 --cx 319.5 --cy 239.5 --segments 8 --out out/tum

  # with a trained class model instead of unsupervised segments
  pcseg label --color c.png --depth d.png --intrinsics cam.json --model nyu13.json --out out/m

  # structure labels (floor, ceiling, wall-1..n, other) from gravity, with views.png,
  # structure.glb / structure.ply plane patches, legend.json and a wall/floor check
  pcseg label --color data_samples/nyu_0001/rgb.png \\
      --depth data_samples/nyu_0001/depth_filled.png --depth-scale 10000 \\
      --intrinsics data_samples/nyu_0001/intrinsics.json --labels structure --out out/s
"""


def build_parser():
    p = common.parser("pcseg label", "Label one RGB-D frame with the multi-scale CRF of "
                      "Hamedani & Harati (2014) and write labels.png, overlay.png, cloud.ply, "
                      "render.png and summary.json into --out.", EXAMPLES)
    io = p.add_argument_group("input")
    io.add_argument("--color", required=True, help="colour image (PNG, JPEG, PPM)")
    io.add_argument("--depth", required=True, help="depth image (16-bit PNG/PGM or float .npy)")
    io.add_argument("--depth-scale", type=float, default=1000.0,
                    help="stored depth units per metre (1000 mm, 5000 TUM, 10000 NYU labeled)")
    io.add_argument("--depth-max", type=float, default=10.0, dest="depth_max_m",
                    help="depths beyond this many metres are invalid")
    io.add_argument("--byteswap", action="store_true",
                    help="swap the bytes of 16-bit depth (NYU raw little-endian PGM)")
    io.add_argument("--intrinsics", help="Open3D PinholeCameraIntrinsic JSON")
    for name in ("fx", "fy", "cx", "cy"):
        io.add_argument(f"--{name}", type=float, help=f"{name} in pixels (instead of --intrinsics)")
    io.add_argument("--prev-labels",
                    help="labels.png of the previous frame, for the inter-frame term (beta3)")
    common.add_model_args(p)
    o = p.add_argument_group("output")
    o.add_argument("--out", required=True, help="output folder")
    o.add_argument("--per-region", action="store_true",
                   help="also write one PLY per connected labeled region into OUT/regions/")
    o.add_argument("--min-region-points", type=int, default=500,
                   help="smallest region written by --per-region")
    o.add_argument("--no-render", action="store_true",
                   help="skip the offscreen render.png (and views.png)")
    common.add_logging_args(p)
    return p


def read_prev_labels(path, shape, n_labels):
    """labels.png (label + 1, 0 = none) -> (H, W) int32 with -1 for none."""
    from pcseg.io import read_depth_raw
    raw = read_depth_raw(path) if str(path).lower().endswith(".png") else None
    if raw is None or raw.dtype != np.uint16:
        raise InputError(f"previous labels {str(path)!r} must be a 16-bit labels.png written "
                         "by pcseg")
    if raw.shape != tuple(shape):
        raise InputError(f"previous labels {str(path)!r} are {raw.shape[1]}x{raw.shape[0]} but "
                         f"the frame is {shape[1]}x{shape[0]}")
    labels = raw.astype(np.int32) - 1
    if labels.max() >= n_labels:
        raise InputError(f"previous labels {str(path)!r} use label {labels.max()} but the model "
                         f"has {n_labels} labels")
    return labels


def run(args):
    t_start = time.perf_counter()
    config = common.config_from_args(args)
    if args.min_region_points < 1:
        raise InputError(f"--min-region-points is {args.min_region_points}; expected >= 1")
    common.check_labels_args(args)
    intr = common.intrinsics_from_args(args)
    if isinstance(intr, tuple):  # --fx --fy --cx --cy: the size is the depth image's
        from pcseg.io import read_depth_raw
        h, w = read_depth_raw(args.depth).shape
        intr = Intrinsics(w, h, *intr)
    t0 = time.perf_counter()
    frame = load_frame(args.color, args.depth, intr, args.depth_scale, args.depth_max_m,
                       args.byteswap)
    read_ms = (time.perf_counter() - t0) * 1e3
    model = common.load_model_arg(args)
    gravity = None
    structure_ms = None
    inputs = frame_inputs(frame, config)
    if args.labels == "structure":
        from pcseg import structure
        t0 = time.perf_counter()
        model, gravity = structure.prepare_structure(frame, config, max_walls=args.max_walls,
                                                     inputs=inputs)
        structure_ms = (time.perf_counter() - t0) * 1e3
    n_labels = model.n_labels if model else config.segments
    prev = read_prev_labels(args.prev_labels, frame.shape, n_labels) if args.prev_labels else None

    result = label_frame(frame, config, model=model, prev_labels=prev, inputs=inputs)
    timings = {"read": read_ms, **result.timings_ms}
    if structure_ms is not None:
        timings["gravity+structure model"] = structure_ms

    # Everything is computed: only now does anything appear in --out.
    out = Path(args.out)
    t0 = time.perf_counter()
    outputs = write_frame_outputs(out, frame, result, args.per_region, args.min_region_points)
    timings["export"] = (time.perf_counter() - t0) * 1e3
    status = common.EXIT_OK
    render_error = None
    if not args.no_render and gravity is None:  # structure mode renders all views at once
        t0 = time.perf_counter()
        try:
            outputs["render"] = write_camera_render(out / "render.png", frame, result)
        except RuntimeError as exc:  # RenderError: no offscreen rendering on this machine
            render_error = str(exc)
            log.error("render.png not written: %s", exc)
            status = common.EXIT_FAILED
        timings["render"] = (time.perf_counter() - t0) * 1e3
    structure_summary = None
    if gravity is not None:
        from pcseg import structure
        t0 = time.perf_counter()
        extra, structure_summary = structure.write_structure_outputs(
            out, frame, result, gravity, render=not args.no_render)
        outputs.update(extra)
        if "render_error" in structure_summary:
            render_error = structure_summary["render_error"]
            status = common.EXIT_FAILED
        timings["structure outputs"] = (time.perf_counter() - t0) * 1e3
    timings["total"] = (time.perf_counter() - t_start) * 1e3
    summary = frame_summary(args, frame, config, result, outputs, timings)
    if render_error:
        summary["render_error"] = render_error
    if structure_summary is not None:
        summary["structure"] = structure_summary
    write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    log.info("wrote %s (%.0f ms in all)", out, timings["total"])
    return status


def write_frame_outputs(out, frame, result, per_region=False, min_region_points=500):
    """labels.png, overlay.png, cloud.ply and optionally regions/*.ply; returns their paths."""
    labels, names = result.output_labels()
    cloud = result.cloud
    components = export.label_components(labels)
    comments = [f"label {k} {n}" for k, n in enumerate(names)]
    export.write_labels_png(out / "labels.png", labels)
    export.write_overlay(out / "overlay.png", frame.color, labels, names)
    n_points = export.write_ply(out / "cloud.ply", cloud.points, frame.color, cloud.normals,
                                labels, components, cloud.valid, comments)
    outputs = {"labels": "labels.png", "overlay": "overlay.png", "cloud": "cloud.ply",
               "cloud_points": n_points}
    if per_region:
        regions = export.write_region_plys(out / "regions", cloud.points, frame.color,
                                           cloud.normals, labels, components,
                                           cloud.valid, min_region_points, names)
        outputs["regions"] = [{**r, "file": f"regions/{Path(r['file']).name}"} for r in regions]
    return outputs


def write_camera_render(path, frame, result):
    """render.png: the labeled cloud seen from the capturing camera, with a legend."""
    from pcseg.output import render
    cloud = result.cloud
    v = cloud.valid
    labels, names = result.output_labels()
    images = render.render_views(cloud.points[v], export.colorize(labels)[v], ("camera",),
                                 intrinsics=frame.intrinsics if frame.intrinsics.fy > 0 else None)
    render.write_render(path, images, legend=(names, export.label_palette(len(names))))
    return Path(path).name


def frame_summary(args, frame, config, result, outputs, timings):
    """The JSON summary of one labeled frame."""
    import open3d
    out_labels, names = result.output_labels()
    ids = list(dict.fromkeys(result.model.ids)) if len(names) < result.model.n_labels \
        else list(result.model.ids)
    palette = export.label_palette(len(names))
    counts = np.bincount(out_labels[out_labels >= 0], minlength=len(names))
    labels = [{"label": k, "id": ids[k], "name": names[k], "color_rgb": palette[k].tolist(),
               "pixels": int(counts[k])} for k in range(len(names))]
    intr = frame.intrinsics
    return {
        "inputs": {"color": str(args.color), "depth": str(args.depth),
                   "depth_scale": args.depth_scale, "depth_max_m": args.depth_max_m,
                   "model": args.model, "prev_labels": args.prev_labels,
                   "labels": getattr(args, "labels", "segments")},
        "image": {"width": intr.width, "height": intr.height,
                  "valid_pixels": int(result.cloud.valid.sum())},
        "intrinsics": {"fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy},
        "parameters": config.to_dict(),
        "labels": labels,
        "edge_regions": result.features.n_regions,
        "energy": result.energy,
        "energy_parts": result.parts,
        "energy_trace": [{"round": r, "level": lvl, "energy": e} for r, lvl, e in result.trace],
        "level_ms": {str(k): v for k, v in result.level_ms.items()},
        "timings_ms": timings,
        "outputs": outputs,
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "open3d": open3d.__version__},
    }


def main(argv=None):
    args = build_parser().parse_args(argv)
    common.setup_logging(args)
    return common.run("pcseg label", run, args)


if __name__ == "__main__":
    sys.exit(main())
