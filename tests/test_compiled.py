"""The one place where the compiled or the numpy path is chosen."""

import os
import subprocess
import sys

import numpy as np
import pytest

from pcseg import compiled
from pcseg.compiled import backend, dispatch, use_backend
from pcseg.crf.features import lbp_codes
from pcseg.errors import InputError


def test_use_backend_switches_and_restores():
    before = backend()
    with use_backend("numpy") as name:
        assert name == "numpy" and backend() == "numpy"
    assert backend() == before
    with pytest.raises(RuntimeError), use_backend("numpy"):
        raise RuntimeError("the block fails")
    assert backend() == before


def test_unknown_backend_lists_the_choices():
    with pytest.raises(InputError, match="numba, numpy"):
        with use_backend("cuda"):
            pass


@pytest.mark.skipif(compiled.AVAILABLE, reason="numba is available")
def test_numba_backend_without_numba_says_so():
    assert backend() == "numpy" and compiled.available_backends() == ("numpy",)
    with pytest.raises(InputError, match="not available"):
        with use_backend("numba"):
            pass


def test_dispatch_calls_the_path_of_the_backend(backend):
    calls = []

    def _double_numba(x, scale=2):
        calls.append("numba")
        return x * scale

    @dispatch(_double_numba)
    def double(x, scale=2):
        """Twice x."""
        calls.append("numpy")
        return x * scale

    assert double(3) == 6 and calls == [backend]
    assert double.__doc__ == "Twice x." and double.reference(1) == 2


def test_dispatch_rejects_paths_with_other_parameters():
    def _f_numba(x, scale=3):
        return x

    with pytest.raises(TypeError, match="same parameters"):
        @dispatch(_f_numba)
        def f(x, scale=2):
            return x


def test_every_public_kernel_operation_keeps_its_docstring():
    assert lbp_codes.__doc__.startswith("8-neighbour local binary pattern codes")
    assert lbp_codes.__name__ == "lbp_codes"
    gray = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert (lbp_codes(gray) == lbp_codes.reference(gray)).all()


def test_cache_dir_follows_the_environment(tmp_path):
    assert compiled.cache_dir({"PCSEG_CACHE_DIR": str(tmp_path / "a")}) == tmp_path / "a"
    assert (tmp_path / "a").is_dir()
    xdg = compiled.cache_dir({"XDG_CACHE_HOME": str(tmp_path / "x")})
    assert xdg == tmp_path / "x" / "pcseg" / "numba" and xdg.is_dir()
    home = compiled.cache_dir({"HOME": str(tmp_path / "h")})
    assert home == tmp_path / "h" / ".cache" / "pcseg" / "numba"


def test_cache_dir_falls_back_when_the_folder_cannot_be_made(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    got = compiled.cache_dir({"PCSEG_CACHE_DIR": str(blocker / "numba")})
    assert got is not None and got != blocker / "numba" and got.is_dir()


_FIRST_RUN = """
import logging, numpy as np
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
from pcseg.crf.features import lbp_codes
from pcseg.crf.features.regions import edge_regions
lbp_codes(np.zeros((5, 6), np.uint8))
edge_regions(np.zeros((5, 6), bool), np.ones((5, 6), bool))
"""


@pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed or disabled")
def test_a_fresh_cache_compiles_once_and_says_so_in_one_line(tmp_path):
    env = {**os.environ, "PCSEG_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_CACHE_DIR", None)

    def run() -> list[str]:
        out = subprocess.run([sys.executable, "-c", _FIRST_RUN], env=env, capture_output=True,
                             text=True, timeout=120, check=True)
        return [line for line in out.stderr.splitlines() if line.startswith("pcseg.compiled")]

    first = run()
    assert len(first) == 1 and "once" in first[0] and str(tmp_path / "cache") in first[0]
    assert list((tmp_path / "cache").rglob("*.nbi"))
    assert run() == []


@pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed or disabled")
def test_a_users_numba_function_without_a_module_still_compiles():
    # The first-compile listener sees every numba compile of the process: a function made
    # by exec() without __name__ has __module__ None, which it must pass over.
    import numba

    namespace: dict = {}
    exec("def double(x):\n    return 2 * x\n", namespace)
    assert namespace["double"].__module__ is None
    assert numba.njit(namespace["double"])(21) == 42
