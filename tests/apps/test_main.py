"""The ``pcseg`` command itself: usage, version, ``python -m pcseg``, closed pipes."""

import subprocess
import sys

import pcseg
from tests.helpers import pcseg as run


def test_version():
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"pcseg {pcseg.__version__}"


def test_usage_lists_every_command():
    proc = run("--help")
    assert proc.returncode == 0
    for name in ("label", "sequence", "train", "eval", "ablation", "synth", "bench", "batch"):
        assert f"  {name} " in proc.stdout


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
