"""The ``pcseg`` command itself: usage, version, ``python -m pcseg``, closed pipes."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import pcseg
from tests.helpers import NYU, NYU_ARGS, ROOT, SAMPLES
from tests.helpers import pcseg as run


def test_version():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"pcseg {pcseg.__version__}"


def test_usage_lists_every_command():
    proc = run("--help")
    assert proc.returncode == 0
    for name in ("label", "sequence", "train", "eval", "ablation", "synth", "bench", "batch"):
        assert f"  {name} " in proc.stdout


@pytest.mark.parametrize("name", ["label", "sequence", "map", "train", "eval", "ablation",
                                  "synth", "bench", "batch"])
def test_help_shows_only_defaults_worth_reading(name):
    """Every option with a default value shows it; none says "(default: None)"."""
    import importlib

    from pcseg.apps.main import COMMANDS
    parser = importlib.import_module(COMMANDS[name][0]).build_parser()
    text = parser.format_help()
    assert "(default: None)" not in text and "(default: False)" not in text
    shown = [a for a in parser._actions if a.default not in (None, False, "==SUPPRESS==")]
    assert shown and all(f"(default: {a.default})" in " ".join(text.split())
                         or "%(default)" in (a.help or "") for a in shown
                         if a.help != "==SUPPRESS=="), name


def test_no_command_is_a_usage_error():
    proc = run()
    assert proc.returncode == 2 and "usage: pcseg" in proc.stdout


def test_unknown_command_lists_valid_ones():
    proc = run("lable")
    assert proc.returncode == 2
    assert "unknown command 'lable'" in proc.stderr and "label" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_closed_stdout_is_no_traceback():
    """`pcseg label --help | head -1`: the reader goes away after one line."""
    for args in (["--help"], ["label", "--help"]):
        proc = subprocess.Popen([sys.executable, "-m", "pcseg", *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE)
        proc.stdout.readline()
        proc.stdout.close()
        err = proc.stderr.read().decode()
        proc.wait(timeout=60)
        assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_library_does_not_import_the_commands():
    """Dependencies point one way: pcseg.apps uses the library, never the reverse."""
    from tests.helpers import ROOT
    offenders = []
    for path in (ROOT / "pcseg").rglob("*.py"):
        if path.name == "__main__.py":  # `python -m pcseg` is the command's own entry point
            continue
        for line in path.read_text().splitlines():
            s = line.strip()
            if s.startswith(("import pcseg.apps", "from pcseg.apps", "from pcseg import apps",
                             "import apps", "from apps")):
                offenders.append(f"{path.relative_to(ROOT)}: {s}")
    assert not offenders, offenders


# --------------------------------------------------------------------------- one line, always

@pytest.fixture
def in_process():
    """``pcseg ARGS`` in this process (its imports are paid once): the exit status."""
    from pcseg.apps.main import main
    old = signal.getsignal(signal.SIGTERM)

    def call(*args):
        try:
            return main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            return exc.code
    yield call
    signal.signal(signal.SIGTERM, old)


def _lines(stderr):
    """stderr without log records (INFO ...) and Open3D's chatter."""
    return [ln for ln in stderr.splitlines()
            if ln.strip() and not ln.startswith(("INFO ", "DEBUG ", "WARNING "))]


@pytest.mark.parametrize("args,message", [
    (["--seed", "-1"], "--seed is -1; expected an integer in 0..4294967295"),
    (["--beta", "1e300"], "--beta is 1e+300; expected a finite number in 0..1e+06"),
    (["--beta", "nan"], "--beta is nan"),
    (["--rounds", "1e9"], "invalid int value: '1e9'"),
    (["--rounds", "1000000000"], "--rounds is 1000000000; expected an integer in 1..100"),
    (["--segments", "0"], "--segments is 0"),
    (["--depth-scale", "0"], "--depth-scale is 0.0; expected a finite number in > 0"),
    (["--max-pixels", "0"], "--max-pixels is 0"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, in_process, args, message):
    status = in_process("label", *NYU_ARGS, *args, "--out", tmp_path / "out")
    err = capsys.readouterr().err
    assert status == 2, err
    lines = _lines(err)
    assert len(lines) == 1 and message in lines[0], err
    assert not (tmp_path / "out").exists()


def test_sequence_ranges_are_checked_before_reading(tmp_path, capsys, in_process):
    status = in_process("sequence", SAMPLES / "sevenscenes_3", "--later-rounds", "100000000",
                        "--out", tmp_path / "out")
    err = capsys.readouterr().err
    assert status == 2 and "--later-rounds is 100000000" in err
    assert len(_lines(err)) == 1


def test_unwritable_out_is_refused_before_work(tmp_path, capsys, in_process):
    (tmp_path / "file").write_text("x")
    for out, message in [(tmp_path / "file", "is an existing file"),
                         (tmp_path / "file" / "sub", "which is an existing file"),
                         ("/proc/pcseg-out", "cannot write in '/proc'")]:
        t0 = time.perf_counter()
        status = in_process("label", *NYU_ARGS, "--out", out)
        err = capsys.readouterr().err
        assert status == 2 and message in err, err
        assert len(_lines(err)) == 1 and "Traceback" not in err
        assert time.perf_counter() - t0 < 5  # no labeling happened first


def test_common_run_turns_every_failure_into_one_line(capsys):
    from argparse import Namespace

    from pcseg.apps import common
    from pcseg.errors import InputError, Interrupted

    def raising(exc):
        def func(args):
            raise exc
        return func

    cases = [(InputError("bad"), 2, "prog: error: bad"),
             (KeyboardInterrupt(), 130, "prog: interrupted"),
             (Interrupted(15), 143, "prog: stopped by SIGTERM"),
             (MemoryError(), 1, "prog: error: out of memory"),
             (OSError(28, "No space left on device", "/x/y"), 1,
              "prog: error: [Errno 28] No space left on device: '/x/y'"),
             (RuntimeError("boom\nsecond line"), 1,
              "prog: internal error: RuntimeError: boom second line (run with -vv")]
    for exc, status, line in cases:
        assert common.run("prog", raising(exc), Namespace(verbose=0)) == status
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(line), err
    assert common.run("prog", raising(RuntimeError("boom")), Namespace(verbose=2)) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and err.splitlines()[-1] == "prog: internal error: RuntimeError: boom"
    with pytest.raises(BrokenPipeError):
        common.run("prog", raising(BrokenPipeError()), Namespace(verbose=0))


def _start(*args):
    return subprocess.Popen([sys.executable, "-m", "pcseg", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_early_signal_is_one_line(tmp_path, sig, status):
    """Ctrl-C or SIGTERM while the command still imports its modules: no traceback."""
    for delay_s in (0.3,):
        proc = _start("label", *NYU_ARGS, "--out", tmp_path / "out")
        time.sleep(delay_s)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        if proc.returncode == 0:  # finished first (cannot be: the frame takes seconds)
            continue
        assert proc.returncode == status, (proc.returncode, err)
        assert "Traceback" not in err and len(_lines(err)) <= 1, err
        assert not (tmp_path / "out").exists()


def test_sigterm_during_the_work_is_one_line_143(tmp_path):
    proc = _start("label", *NYU_ARGS, "--levels", "1", "--no-render", "--out", tmp_path / "out")
    deadline = time.monotonic() + 120
    # wait for the work to start (the first log line), then stop it
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line or "pcseg.pipeline" in line or "pcseg.cloud" in line:
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the frame was labeled before the signal arrived")
    assert proc.returncode == 143, err
    assert "Traceback" not in err and _lines(err) == ["pcseg label: stopped by SIGTERM"], err


def test_out_with_non_utf8_bytes(tmp_path):
    """OpenCV's imwrite crashed on such a path; the files are now written by Python."""
    small = tmp_path / "small"
    small.mkdir()
    import cv2
    color = cv2.imread(str(NYU / "rgb.png"))[::4, ::4]
    depth = cv2.imread(str(NYU / "depth_filled.png"), cv2.IMREAD_UNCHANGED)[::4, ::4]
    cv2.imwrite(str(small / "c.png"), color)
    cv2.imwrite(str(small / "d.png"), depth)
    out = os.fsencode(tmp_path) + b"/out-\xff\xfe-\xe9"
    proc = subprocess.run(
        [sys.executable, "-m", "pcseg", "label", "--color", str(small / "c.png"), "--depth",
         str(small / "d.png"), "--depth-scale", "10000", "--fx", "130", "--fy", "130",
         "--cx", "80", "--cy", "60", "--levels", "1", "--no-render", "--per-region",
         "--min-region-points", "50", "--out", out],
        cwd=ROOT, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-2000:]
    names = set(os.listdir(out))
    assert {b"labels.png", b"overlay.png", b"cloud.ply", b"summary.json"} <= names, names
    assert cv2.imdecode(np.fromfile(os.fsdecode(out + b"/labels.png"), np.uint8),
                        cv2.IMREAD_UNCHANGED).shape == (120, 160)
    assert json.loads(open(out + b"/summary.json", "rb").read())
