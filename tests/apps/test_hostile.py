"""Hostile input, thrown by hypothesis at the readers, the manifest parser and the CLIs.

Every case must end in a clean result or a :class:`pcseg.errors.InputError` (exit status 2
at the command line): never another exception, a crash, a hang or a partial output. Each
example runs under an alarm (a hang fails the test) and each test under a faulthandler
watchdog (a hang inside C code kills the run with a traceback).
"""

import collections
import contextlib
import csv
import faulthandler
import io
import json
import math
import os
import shutil
import signal
import struct
import tempfile
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from pcseg import batch
from pcseg.errors import InputError
from pcseg.io import (
    COLOR_SUFFIXES,
    DEPTH_SUFFIXES,
    FORMATS,
    Intrinsics,
    load_frame,
    open_sequence,
    read_color,
    read_depth,
    read_depth_raw,
    read_intrinsics,
)
from tests import helpers
from tests.helpers import NYU, SAMPLES

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra import numpy as hnp  # noqa: E402

EXAMPLE_TIMEOUT_S = 10
CASES = collections.Counter()
#: PCSEG_HOSTILE_SCALE=10 tries ten times as many examples in the in-process tests.
SCALE = max(1, int(os.environ.get("PCSEG_HOSTILE_SCALE", "1")))
FAST = settings(max_examples=400 * SCALE, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(max_examples=100 * SCALE, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
CLI = settings(max_examples=5, deadline=None, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


class Hang(BaseException):
    """An example ran past EXAMPLE_TIMEOUT_S (BaseException: no reader may swallow it)."""


def _on_alarm(signum, frame):
    raise Hang(f"no result after {EXAMPLE_TIMEOUT_S} s")


@contextlib.contextmanager
def alarm(seconds=EXAMPLE_TIMEOUT_S):
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.fixture(autouse=True)
def watchdog():
    # pytest captures fd 2, so the dump of a hang goes to a file of its own
    path = Path(tempfile.gettempdir()) / "pcseg-hostile-watchdog.txt"
    with open(path, "w") as fh:
        faulthandler.dump_traceback_later(400, exit=True, file=fh)
        yield
        faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="module", autouse=True)
def count_cases(request):
    yield
    total = sum(CASES.values())
    lines = [f"hostile cases tried: {total} (" +
             ", ".join(f"{k} {v}" for k, v in sorted(CASES.items())) + ")"]
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line("")
            for ln in lines:
                reporter.write_line(ln)
    out = os.environ.get("PCSEG_HOSTILE_COUNTS")
    if out:
        Path(out).write_text(json.dumps(dict(CASES, total=total)) + "\n")


def outcome(target, fn, *args, **kwargs):
    """Call ``fn``; returns its value, or None after an InputError. Anything else fails."""
    CASES[target] += 1
    with alarm():
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            assert str(exc).strip(), "an InputError without a message"
            return None


# --------------------------------------------------------------------------- file makers

def png(width, height, bit_depth=8, color_type=2, idat=b"", crc_ok=True):
    def chunk(kind, data):
        crc = zlib.crc32(kind + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", crc if crc_ok else crc ^ 1)
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(idat)) + \
        chunk(b"IEND", b"")


def npy(shape_text, descr, body, version=b"\x01\x00"):
    header = f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': {shape_text}, }}".encode()
    header += b" " * ((64 - (10 + len(header) + 1) % 64) % 64) + b"\n"
    return b"\x93NUMPY" + version + struct.pack("<H", len(header)) + header + body


def _encoded():
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (12, 16, 3), dtype=np.uint8)
    depth = rng.integers(0, 6000, (12, 16), dtype=np.uint16)
    out = {}
    for ext in (".png", ".jpg", ".ppm", ".bmp", ".tiff"):
        out["color" + ext] = cv2.imencode(ext, color)[1].tobytes()
    for ext in (".png", ".pgm", ".tiff"):
        out["depth" + ext] = cv2.imencode(ext, depth)[1].tobytes()
    f = depth.astype(np.float32) / 1000
    f[0, 0], f[1, 1] = np.nan, np.inf
    out["nandepth.tiff"] = cv2.imencode(".tiff", f)[1].tobytes()
    buf = io.BytesIO()
    np.save(buf, f)
    out["nandepth.npy"] = buf.getvalue()
    out["real.png"] = (NYU / "rgb.png").read_bytes()
    return out


ENCODED = _encoded()

sizes = st.one_of(st.sampled_from([0, 1, 2, 3, 16, 46340, 65535, 65536, 2 ** 31 - 1,
                                   2 ** 32 - 1]),
                  st.integers(0, 2 ** 32 - 1))
png_files = st.builds(png, sizes, sizes, st.sampled_from([1, 2, 4, 8, 16, 0, 3, 255]),
                      st.sampled_from([0, 2, 3, 4, 6, 1, 7]), st.binary(max_size=256),
                      st.booleans())
pnm_files = st.builds(lambda magic, w, h, maxval, body:
                      f"{magic}\n{w} {h}\n{maxval}\n".encode() + body,
                      st.sampled_from(["P5", "P6", "P2", "P3", "P7"]), sizes, sizes,
                      st.sampled_from([0, 1, 255, 256, 65535, 65536, -1, 2 ** 31]),
                      st.binary(max_size=512))
shape_texts = st.one_of(
    st.tuples(sizes, sizes).map(str),
    st.sampled_from(["()", "(0,)", "(-1, 4)", "(4, -1)", "(10**12, 10**12)", "(3, 4, 1)",
                     "(3, 4, 2)", "(2, 2, 2, 2)", "'x'", "(1.5, 2)", "(", "{}",
                     "(100000, 100000)"]))
npy_files = st.builds(
    npy, shape_texts,
    st.sampled_from(["<f4", "<f8", "<f2", "<u2", "<i2", "<i8", "<u8", "|b1", "|u1", "<c8", "|O",
                     "<U3", "|V4", "<M8[s]", ">f4", "<f16", "bogus"]),
    st.binary(max_size=256), st.sampled_from([b"\x01\x00", b"\x02\x00", b"\x03\x00", b"\x09\x00"]))
npy_arrays = st.builds(
    lambda arr: (lambda b: (np.save(b, arr), b.getvalue())[1])(io.BytesIO()),
    hnp.arrays(
        st.sampled_from([np.float32, np.float64, np.uint16, np.int16, np.int64, np.uint8]),
        hnp.array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=6)))


@st.composite
def mutated(draw):
    """A valid small image or array, truncated and/or with flipped bytes."""
    data = bytearray(ENCODED[draw(st.sampled_from(sorted(ENCODED)))])
    for _ in range(draw(st.integers(0, 4))):
        pos = draw(st.integers(0, len(data) - 1))
        data[pos] = draw(st.integers(0, 255))
    if draw(st.booleans()):
        data = data[:draw(st.integers(0, len(data)))]
    return bytes(data)


hostile_bytes = st.one_of(st.binary(max_size=2048), mutated(), png_files, pnm_files, npy_files,
                          npy_arrays)


def write(folder, name, data):
    path = Path(folder) / name
    path.write_bytes(data)
    return path


@contextlib.contextmanager
def scratch():
    with tempfile.TemporaryDirectory(prefix="pcseg-hostile-") as d:
        yield Path(d)


# --------------------------------------------------------------------------- image readers

@FAST
@given(data=hostile_bytes, suffix=st.sampled_from(COLOR_SUFFIXES))
def test_read_color(data, suffix):
    with scratch() as d:
        img = outcome("read_color", read_color, write(d, "c" + suffix, data))
    if img is not None:
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.size > 0


@FAST
@given(data=hostile_bytes, suffix=st.sampled_from(DEPTH_SUFFIXES),
       scale=st.one_of(st.sampled_from([1000.0, 1.0, 0.0, -5.0, math.nan, math.inf, 1e-300]),
                       st.floats()),
       depth_max=st.sampled_from([10.0, 0.0, -1.0, math.nan, math.inf, 1e300]),
       byteswap=st.booleans())
def test_read_depth(data, suffix, scale, depth_max, byteswap):
    with scratch() as d:
        path = write(d, "d" + suffix, data)
        raw = outcome("read_depth_raw", read_depth_raw, path)
        depth = outcome("read_depth", read_depth, path, scale, depth_max, byteswap)
    if raw is not None:
        assert raw.ndim == 2
    if depth is not None:
        assert depth.dtype == np.float32 and depth.ndim == 2
        assert np.isfinite(depth).all() and (depth >= 0).all() and (depth > 0).any()


json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(), st.integers(-10 ** 30, 10 ** 30),
              st.text(max_size=8)),
    lambda children: st.one_of(st.lists(children, max_size=10),
                               st.dictionaries(st.text(max_size=6), children, max_size=5)),
    max_leaves=30)
absurd = st.one_of(st.floats(), st.sampled_from([0, -1, 1e308, -1e308, 5e-324, 2 ** 64, 10 ** 400,
                                                 "640", "", None, True, [1], {}]))
absurd_float = st.one_of(st.floats(), st.sampled_from([0.0, -1.0, 1e308, -1e308, 5e-324, 1.8e19]))
intrinsics_json = st.one_of(
    json_values.map(json.dumps),
    st.builds(lambda w, h, m: json.dumps({"width": w, "height": h, "intrinsic_matrix": m}),
              absurd, absurd, st.one_of(st.lists(absurd, min_size=0, max_size=12),
                                        st.lists(st.floats(), min_size=9, max_size=9), absurd)),
    st.sampled_from(["[" * 100000, '{"width": 1e400, "height": 480, "intrinsic_matrix": '
                     '[525,0,0,0,525,0,319.5,239.5,1]}', "NaN", "\ufeff{}"]),
).map(lambda t: t.encode("utf-8", "surrogatepass"))


@FAST
@given(data=st.one_of(intrinsics_json, st.binary(max_size=512)))
def test_read_intrinsics(data):
    with scratch() as d:
        intr = outcome("read_intrinsics", read_intrinsics, write(d, "cam.json", data))
    if intr is not None:
        assert intr.width > 0 and intr.height > 0 and intr.fx > 0 and intr.fy != 0
        assert all(math.isfinite(v) for v in (intr.fx, intr.fy, intr.cx, intr.cy))


@SLOW
@given(color=st.one_of(st.just(ENCODED["color.png"]), hostile_bytes),
       depth=st.one_of(st.just(ENCODED["depth.png"]), hostile_bytes),
       csuffix=st.sampled_from([".png", ".jpg", ".ppm"]),
       dsuffix=st.sampled_from([".png", ".npy", ".pgm"]),
       intr=st.one_of(intrinsics_json, st.tuples(sizes, sizes, *[absurd_float] * 4)))
def test_load_frame(color, depth, csuffix, dsuffix, intr):
    with scratch() as d:
        c, dp = write(d, "c" + csuffix, color), write(d, "d" + dsuffix, depth)
        if isinstance(intr, bytes):
            arg = write(d, "cam.json", intr)
        else:
            # numbers only: Intrinsics(..., cy=2**64) or cy="1" raise TypeError (reported)
            arg = outcome("Intrinsics", Intrinsics, *intr)
            if arg is None:
                return
        frame = outcome("load_frame", load_frame, c, dp, arg, 1000.0)
    if frame is not None:
        assert frame.color.shape[:2] == frame.depth_m.shape
        assert frame.intrinsics.width == frame.depth_m.shape[1]


# --------------------------------------------------------------------------- sequences

LAYOUTS = ["sevenscenes_3", "tum_pair", "redwood_3", "icl_nuim_2", "nyu_sync", "slambook_pgm_2",
           "nyu_raw"]
number_text = st.lists(st.sampled_from(["0", "1", "-1", "nan", "inf", "-inf", "1e400", "1e-400",
                                        "99999999999999999999", "x", "#", ",", "0.5", "\n",
                                        "\t", "rgb/1.png", "../../etc/passwd", "\x00"]),
                       max_size=40).map(" ".join).map(str.encode)
mutations = st.sampled_from(["random", "truncate", "empty", "delete", "flip", "numbers", "dir",
                             "huge_png", "fifo"])


@SLOW
@given(layout=st.sampled_from(LAYOUTS), data=st.data())
def test_open_sequence(layout, data):
    with scratch() as d:
        root = d / layout
        shutil.copytree(SAMPLES / layout, root)
        files = sorted(p for p in root.rglob("*") if p.is_file())
        for _ in range(data.draw(st.integers(1, 4))):
            path = data.draw(st.sampled_from(files))
            kind = data.draw(mutations)
            if not path.is_file():  # already deleted, a folder or a FIFO
                continue
            if kind == "random":
                path.write_bytes(data.draw(st.binary(max_size=1024)))
            elif kind == "truncate":
                raw = path.read_bytes()
                path.write_bytes(raw[:data.draw(st.integers(0, len(raw)))])
            elif kind == "empty":
                path.write_bytes(b"")
            elif kind == "delete":
                path.unlink()
            elif kind == "flip" and path.stat().st_size:
                raw = bytearray(path.read_bytes())
                for _ in range(8):
                    raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
                path.write_bytes(bytes(raw))
            elif kind == "numbers":
                path.write_bytes(data.draw(number_text))
            elif kind == "dir":
                path.unlink()
                path.mkdir()
            elif kind == "huge_png":
                path.write_bytes(png(46341, 46341, 16, 0))
            elif kind == "fifo":
                path.unlink()
                os.mkfifo(path)
        fmt = data.draw(st.sampled_from(["auto", "auto", *FORMATS]))
        options = data.draw(st.sampled_from([{}, {}, {"depth_scale": 0}, {"depth_scale": "nan"},
                                             {"depth_scale": 1e-300}, {"bogus": 1},
                                             {"color_glob": "*", "depth_glob": "*",
                                              "depth_scale": 1000}]))
        intr = data.draw(st.sampled_from([None, None, (525, 525, 319.5, 239.5), (0, 1, 2, 3),
                                          (math.nan, 1, 1, 1), ("a",), "missing.txt",
                                          str(NYU / "intrinsics.json")]))

        def read_all():
            seq = open_sequence(root, fmt, intrinsics=intr, **options)
            return seq, list(seq)

        result = outcome("open_sequence", read_all)
    if result is not None:
        seq, frames = result
        assert frames and len(frames) + len(seq.skipped) == len(seq)
        for f in frames:
            assert f.color.dtype == np.uint8 and f.color.shape[:2] == f.depth_m.shape
            assert np.isfinite(f.depth_m).all() and (f.depth_m >= 0).all()
            assert f.pose is None or (f.pose.shape == (4, 4) and np.isfinite(f.pose).all())


# --------------------------------------------------------------------------- manifests

KEYS = ["id", "kind", "input", "color", "depth", "intrinsics", "depth_scale", "fx", "fy", "cx",
        "cy", "segments", "levels", "solver", "clique", "format", "no_render", "max_frames",
        "beta", "labels", "per_region", "out", "bogus", "ID", "no-render", "", "__proto__"]
manifest_values = st.one_of(
    st.none(), st.booleans(), st.floats(), st.integers(-10 ** 20, 10 ** 20),
    st.text(max_size=12), st.sampled_from(["3", "icm", "expansion", "warped", "auto", "true",
                                           "../x", "a\x00b", "x\ny", "seq", "rgb.png", "-1",
                                           "1e400", "nan", "structure"]),
    st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=3), st.integers(),
                                                         max_size=2))
manifest_rows = st.lists(st.dictionaries(st.sampled_from(KEYS), manifest_values, max_size=8),
                         max_size=5)


def check_items(items):
    specs = batch.manifest_options()
    from pcseg.apps import label, sequence
    parsers = {"frame": label.build_parser(), "sequence": sequence.build_parser()}
    assert len({i.id for i in items}) == len(items)
    for item in items:
        assert batch.ID_RE.fullmatch(item.id) and item.kind in batch.KINDS
        for key, value in item.options.items():
            assert isinstance(value, specs[item.kind][key].type)
        for key in item.inputs.values():
            assert os.path.isabs(key)
        # whatever the parser accepts, the command's own parser accepts too
        args = parsers[item.kind].parse_args(item.argv("out"))
        assert args.out == "out"


def _as_csv(rows):
    keys = sorted({k for r in rows for k in r}) or ["id"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(keys)
    for r in rows:
        w.writerow(["" if r.get(k) is None else str(r.get(k)) for k in keys])
    return buf.getvalue().encode("utf-8", "surrogatepass")


@FAST
@given(data=st.one_of(st.binary(max_size=1024), st.text(max_size=300).map(
    lambda t: t.encode("utf-8", "surrogatepass"))),
       suffix=st.sampled_from([".csv", ".jsonl", ".json", ".txt"]))
def test_manifest_random_bytes(data, suffix):
    with scratch() as d:
        items = outcome("read_manifest", batch.read_manifest, write(d, "m" + suffix, data))
    if items is not None:
        check_items(items)


@FAST
@given(rows=manifest_rows, as_csv=st.booleans())
def test_manifest_rows(rows, as_csv):
    if as_csv:
        data, name = _as_csv(rows), "m.csv"
    else:
        data = "".join(json.dumps(r) + "\n" for r in rows).encode("utf-8", "surrogatepass")
        name = "m.jsonl"
    with scratch() as d:
        items = outcome("read_manifest", batch.read_manifest, write(d, name, data))
    if items is not None:
        check_items(items)


# --------------------------------------------------------------------------- command line

def pcseg(*args, timeout=120):
    return helpers.pcseg(*args, timeout=timeout)


def assert_clean_refusal(proc, out):
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "error:" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert not Path(out).exists(), "a refused run wrote output"


bad_images = st.one_of(st.binary(min_size=1, max_size=512), png_files,
                       st.integers(8, 5000).map(lambda n: ENCODED["real.png"][:n]))


@CLI
@given(target=st.sampled_from(["color", "depth", "intrinsics"]), data=st.data())
def test_cli_label(target, data):
    CASES["cli label"] += 1
    with scratch() as d:
        files = {"color": NYU / "rgb.png", "depth": NYU / "depth_filled.png",
                 "intrinsics": NYU / "intrinsics.json"}
        if target == "color":
            files["color"] = write(d, "c.png", data.draw(bad_images))
        elif target == "depth":
            files["depth"] = write(d, "d.npy", data.draw(st.one_of(
                st.just(ENCODED["nandepth.npy"]), npy_files)))
        else:
            files["intrinsics"] = write(d, "cam.json", data.draw(st.sampled_from([
                b"[" * 100000, b'{"width": 1e400, "height": 480, "intrinsic_matrix": [1]}',
                b'{"width": 640, "height": 480, "intrinsic_matrix": [0,0,0,0,1,0,0,0,1]}',
                b'{"width": 7, "height": 480, "intrinsic_matrix": [525,0,0,0,525,0,3,3,1]}',
                b"\xff\xfe"])))
        out = d / "out"
        proc = pcseg("label", "--color", files["color"], "--depth", files["depth"],
                     "--depth-scale", 10000, "--intrinsics", files["intrinsics"],
                     "--segments", 3, "--levels", 2, "--no-render", "--out", out)
        assert_clean_refusal(proc, out)


@settings(max_examples=3, deadline=None, database=None)
@given(data=st.data())
def test_cli_sequence_all_frames_bad(data):
    CASES["cli sequence"] += 1
    with scratch() as d:
        root = d / "seq"
        shutil.copytree(SAMPLES / "sevenscenes_3", root)
        for k in range(3):
            write(root, f"frame-00000{k}.color.jpg", data.draw(bad_images))
        out = d / "out"
        proc = pcseg("sequence", root, "--segments", 3, "--levels", 2, "--no-render",
                     "--no-progress", "--out", out)
        assert_clean_refusal(proc, out)


@CLI
@given(data=st.one_of(st.binary(max_size=256), manifest_rows.map(_as_csv)),
       suffix=st.sampled_from([".csv", ".jsonl"]))
def test_cli_batch_bad_manifest(data, suffix):
    CASES["cli batch"] += 1
    with scratch() as d:
        m = write(d, "m" + suffix, data)
        with alarm():
            try:
                items = batch.read_manifest(m)
            except InputError:
                items = None
        if items is not None:  # hypothesis made a valid manifest: not this test's subject
            return
        out = d / "out"
        proc = pcseg("batch", m, "--out", out, "--no-progress")
        assert_clean_refusal(proc, out)


def test_cli_batch_hostile_items_fail_alone(tmp_path):
    """A valid manifest of hostile files: each item fails with its message, nothing half-written."""
    CASES["cli batch items"] += 1
    rows = []
    for k, blob in enumerate([png(46341, 46341), ENCODED["real.png"][:3000], b"",
                              os.urandom(300)]):
        write(tmp_path, f"c{k}.png", blob)
        rows.append({"id": f"bad{k}", "color": f"c{k}.png", "depth": str(NYU / "depth_filled.png"),
                     "depth_scale": 10000, "intrinsics": str(NYU / "intrinsics.json"),
                     "segments": 3, "levels": 2, "no_render": True})
    write(tmp_path, "nan.npy", ENCODED["nandepth.npy"])
    rows.append({"id": "nan", "color": str(NYU / "rgb.png"), "depth": "nan.npy",
                 "depth_scale": 1, "fx": 5, "fy": 5, "cx": 1, "cy": 1})
    (tmp_path / "notseq").mkdir()
    rows.append({"id": "noseq", "input": "notseq"})
    rows.append({"id": "missing", "input": "nowhere"})
    m = write(tmp_path, "m.jsonl", "".join(json.dumps(r) + "\n" for r in rows).encode())
    out = tmp_path / "out"
    proc = pcseg("batch", m, "--out", out, "--no-progress", "--workers", 2, timeout=300)
    assert proc.returncode == 1, proc.stderr[-3000:]
    recs = batch.read_results(out / batch.RESULTS)
    assert sorted(r["id"] for r in recs) == sorted(r["id"] for r in rows)
    for r in recs:
        assert r["status"] == "failed" and r["exit"] == 2, r
        # a sequence input is refused when the batch lists its files, before any job runs
        assert r["error"].startswith(("pcseg label: error:", "pcseg sequence: error:")) or (
            r["id"] in ("noseq", "missing") and "\n" not in r["error"]), r["error"]
    assert not list((out / batch.ITEMS).iterdir())  # no item folder, no temporary left


# --------------------------------------------------------------------------- bounded work

from pcseg.crf import models as class_models  # noqa: E402
from pcseg.io.headers import image_size, pixel_limit  # noqa: E402
from pcseg.pipeline import options as option_table  # noqa: E402

NUMBER_OPTIONS = sorted({o.name for o in option_table.OPTIONS if o.type in (int, float)})
option_values = st.one_of(st.integers(-2 ** 70, 2 ** 70), st.floats(), st.booleans(),
                          st.none(), st.text(max_size=4),
                          st.sampled_from([0, -1, 1, 1e300, -1e300, 5e-324, 2 ** 64, 10 ** 9]))


@FAST
@given(values=st.dictionaries(st.sampled_from(NUMBER_OPTIONS), option_values, max_size=6),
       command=st.sampled_from(list(option_table.COMMANDS)))
def test_option_ranges(values, command):
    """Whatever is accepted is finite and inside the declared range; the rest is one error."""
    accepted = outcome("check_option_values", option_table.check_option_values, values,
                       command) is None
    declared = option_table.options_of(command)
    try:
        option_table.check_option_values(values, command)
    except InputError:
        return
    assert accepted
    for name, v in values.items():
        o = declared.get(name)
        if o is None or v is None:
            continue
        assert not isinstance(v, bool) and isinstance(v, (int, float))
        assert math.isfinite(float(v))
        assert o.minimum is None or v >= o.minimum
        assert o.maximum is None or v <= o.maximum
        assert o.above is None or v > o.above


@FAST
@given(data=hostile_bytes, suffix=st.sampled_from([".png", ".jpg", ".ppm", ".pgm", ".bmp",
                                                    ".tiff", ".npy", ".bin"]))
def test_image_headers(data, suffix):
    """The header parser never raises on hostile bytes and never reads the whole file."""
    with scratch() as d:
        size = outcome("image_size", image_size, write(d, "x" + suffix, data))
    if size is not None:
        assert len(size) == 2 and all(isinstance(v, int) for v in size)


@SLOW
@given(width=st.integers(1, 2 ** 31), height=st.integers(1, 2 ** 31),
       bit_depth=st.sampled_from([8, 16]), color_type=st.sampled_from([0, 2]))
def test_declared_size_is_checked_before_decoding(width, height, bit_depth, color_type):
    """A PNG header declaring more than the limit is refused at once, whatever its body."""
    with scratch() as d, pixel_limit(10 ** 6):
        path = write(d, "c.png", png(width, height, bit_depth, color_type, b"\0" * 64))
        with alarm(2):
            img = outcome("read_color huge", read_color, path)
    if width * height > 10 ** 6:
        assert img is None
    elif img is not None:
        assert img.shape[:2] == (height, width)


finite_or_not = st.one_of(st.floats(), st.sampled_from([1e-300, 1e300, 0.0, -1.0, 2.0, 50.0]),
                          st.integers(-10, 10), st.booleans(), st.none(), st.text(max_size=2))
model_classes = st.lists(st.fixed_dictionaries(
    {"id": st.one_of(st.integers(-5, 70000), st.floats(), st.booleans(), st.text(max_size=2)),
     "name": st.one_of(st.text(max_size=5), st.integers()),
     "color_mean": st.lists(finite_or_not, min_size=2, max_size=4),
     "color_std": st.lists(finite_or_not, min_size=3, max_size=3),
     "normal_mean": st.lists(finite_or_not, min_size=3, max_size=3),
     "normal_std": st.lists(finite_or_not, min_size=3, max_size=3)}), min_size=0, max_size=6)


@FAST
@given(classes=st.one_of(model_classes, json_values), nested=st.sampled_from([0, 0, 0, 50000]))
def test_model_files(classes, nested):
    """A model file is loaded with bounded, finite, positive Gaussians or refused in one line."""
    data = {"format": class_models.MODEL_FORMAT, "version": class_models.MODEL_VERSION,
            "features": dict(class_models.FEATURES), "classes": classes}
    text = json.dumps(data) if not nested else '{"classes": ' + "[" * nested + "]" * nested + "}"
    with scratch() as d:
        model = outcome("load_model", class_models.load_model,
                        write(d, "m.json", text.encode("utf-8", "surrogatepass")))
    if model is not None:
        assert 1 <= model.n_labels <= 256
        assert all(isinstance(i, int) and 0 <= i <= 65534 for i in model.ids)
        for arr in (model.color_mean, model.color_std, model.normal_mean, model.normal_std):
            assert np.isfinite(arr).all()
        assert (model.color_std >= 1e-3).all() and (model.normal_std >= 1e-4).all()


@FAST
@given(width=st.integers(1, 5000), height=st.integers(1, 5000), fx=absurd_float,
       fy=absurd_float, cx=absurd_float, cy=absurd_float)
def test_intrinsics_plausible(width, height, fx, fy, cx, cy):
    intr = outcome("Intrinsics plausible", Intrinsics, width, height, fx, fy, cx, cy)
    if intr is not None:
        fov_x = math.degrees(2 * math.atan(width / (2 * intr.fx)))
        fov_y = math.degrees(2 * math.atan(height / (2 * abs(intr.fy))))
        assert 0.5 <= fov_x <= 170 and 0.5 <= fov_y <= 170
        assert -0.25 * width <= intr.cx <= 1.25 * width
        assert -0.25 * height <= intr.cy <= 1.25 * height
