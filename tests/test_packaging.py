"""Installing pcseg adds one top-level package, ``pcseg``, whose command runs anywhere."""

import shutil
import subprocess
import sys
import zipfile

import pytest

from tests.helpers import NYU_ARGS, ROOT


def _declared():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    return set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
               ["packages"])


def test_package_list_names_every_package_folder():
    on_disk = {".".join(p.parent.relative_to(ROOT).parts)
               for p in (ROOT / "pcseg").rglob("__init__.py")}
    on_disk |= {"pcseg.apps"}  # apps/ installs as pcseg.apps
    assert (ROOT / "apps" / "__init__.py").exists()
    assert on_disk == _declared()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    # Build from a copy: setuptools leaves build/ behind, and a stale build/lib of the
    # checkout would slip old modules into later wheels.
    src = tmp_path_factory.mktemp("src")
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("pcseg", "apps"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                           "--no-build-isolation", "-q", "-w", str(out)],
                          capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 and "bdist_wheel" in proc.stderr:
        pytest.skip("the wheel package is not installed (pip install pcseg[test])")
    assert proc.returncode == 0, proc.stderr
    (path,) = out.glob("pcseg-*.whl")
    return path


def test_wheel_has_only_pcseg_at_the_top(wheel):
    with zipfile.ZipFile(wheel) as z:
        tops = {name.split("/")[0] for name in z.namelist()}
        assert "pcseg/apps/main.py" in z.namelist()
        assert "pcseg/py.typed" in z.namelist()
        assert "pcseg/precompile_kernels.json" in z.namelist()  # the helper's list
    assert {t for t in tops if not t.endswith(".dist-info")} == {"pcseg"}


def test_installed_wheel_labels_from_another_folder(wheel, tmp_path):
    """The wheel unpacked on its own (no source tree on the path) runs `pcseg label`."""
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = ("import sys; sys.path.insert(0, sys.argv[1]); "
            "import pcseg, pcseg.apps.main as m; "
            "assert pcseg.__file__.startswith(sys.argv[1]), pcseg.__file__; "
            "import importlib.util as u; assert u.find_spec('apps') is None; "
            "sys.exit(m.main(sys.argv[2:]))")
    proc = subprocess.run([sys.executable, "-c", code, str(site), "label", *NYU_ARGS,
                           "--levels", "1", "--rounds", "1", "--no-render", "--out", "o"],
                          cwd=work, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (work / "o" / "labels.png").exists() and (work / "o" / "summary.json").exists()
