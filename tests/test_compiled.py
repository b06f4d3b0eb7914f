"""The one place where the compiled or the numpy path is chosen."""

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
