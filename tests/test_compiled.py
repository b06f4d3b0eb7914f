"""The one place where the compiled or the numpy path is chosen."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pcseg import compiled
from pcseg.compiled import backend, dispatch, use_backend
from pcseg.crf.features import normal_edge_strength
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
    assert normal_edge_strength.__doc__.startswith("Mean ``1 - cos(angle)``")
    assert normal_edge_strength.__name__ == "normal_edge_strength"
    normals = np.zeros((3, 4, 3), np.float32)
    normals[..., 2] = 1.0
    normals[1, 2] = (1.0, 0.0, 0.0)
    valid = np.ones((3, 4), bool)
    np.testing.assert_allclose(normal_edge_strength(normals, valid),
                               normal_edge_strength.reference(normals, valid), atol=1e-6)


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


def test_kernel_opt_yields_to_numba_opt():
    if compiled.AVAILABLE:
        assert compiled.kernel_opt({}) == compiled.KERNEL_OPT
        assert compiled.kernel_opt({}, own=3) == 3
    assert compiled.kernel_opt({"NUMBA_OPT": "3"}) is None
    assert compiled.kernel_opt({"NUMBA_OPT": "1"}, own=3) is None


_OPT_LEVELS = """
import collections, json, numba, numpy as np
from numba.core import codegen
seen = collections.Counter()
build = codegen.CPUCodegen._pass_builder
def record(self, **kw):
    seen[int(kw.get("opt", numba.core.config.OPT))] += 1
    return build(self, **kw)
codegen.CPUCodegen._pass_builder = record
from pcseg.compiled import kernel
@kernel
def ours(a):
    return a.sum()
ours(np.ones(3))
mine, seen = dict(seen), collections.Counter()
@kernel(opt=2)
def own(a):
    return a.sum()
own(np.ones(3))
own_levels, seen = dict(seen), collections.Counter()
@numba.njit
def theirs(a):
    return a.sum()
theirs(np.ones(3))
print(json.dumps([sorted(k for k in mine if k), sorted(k for k in seen if k),
                  int(numba.core.config.OPT), sorted(k for k in own_levels if k)]))
"""


def _run_numba_script(tmp_path, name, text):
    """Run ``text`` as the file ``name`` in a fresh interpreter with an empty kernel cache
    and numba's own LLVM level; the JSON of its last output line."""
    env = {**os.environ, "PCSEG_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_OPT", None)
    env.pop("NUMBA_CACHE_DIR", None)
    script = tmp_path / name  # a file: numba caches only functions from files
    script.write_text(text)
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                         text=True, timeout=120, check=True, cwd=tmp_path)
    return json.loads(out.stdout.splitlines()[-1])


@pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed or disabled")
def test_kernels_compile_at_kernel_opt_and_other_numba_code_at_its_own(tmp_path):
    ours, theirs, after, own = _run_numba_script(tmp_path, "levels.py", _OPT_LEVELS)
    # The passes of our kernel run at KERNEL_OPT (numba's one-time runtime set-up before
    # it at its own 3, its cheap pre-pass at 0), those of a kernel with its own level at
    # that level; a user's function compiled after them at numba's level 3, which is
    # still set.
    assert compiled.KERNEL_OPT in ours
    assert own == [2]
    assert theirs == [3] and after == 3


@pytest.mark.skipif(not compiled._FAST_FLAGS, reason="numba without TargetConfig internals")
def test_fast_flag_comparisons_give_numbas_results():
    from numba.core.compiler import Flags

    plain, also_plain, nrt, default_set = Flags(), Flags(), Flags(), Flags()
    nrt.nrt = True
    default_set.nrt = False  # set explicitly to its default: equal to an unset one
    flags = [plain, also_plain, nrt, default_set]
    for a in flags:
        assert compiled._flags_hash(a) == compiled._numba_flags_hash(a)
        for b in flags:
            assert compiled._flags_eq(a, b) == compiled._numba_flags_eq(a, b)
    assert compiled._flags_eq(plain, default_set) and not compiled._flags_eq(plain, nrt)
    assert compiled._flags_eq(plain, 3) is NotImplemented


_FLAG_SWITCH = """
import json, numpy as np
from numba.core import targetconfig
from pcseg import compiled
calls = []
fast = compiled._flags_hash
def counted(self):
    calls.append(1)
    return fast(self)
compiled._flags_hash = counted
from pcseg.compiled import kernel
@kernel
def ours(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] + b[i] if a[i] > b[i] else a[i] - b[i]
    return s
assert ours(np.ones(3), np.zeros(3)) == 3.0
print(json.dumps([len(calls), targetconfig.TargetConfig.__hash__ is compiled._numba_flags_hash,
                  targetconfig.TargetConfig.__eq__ is compiled._numba_flags_eq]))
"""


@pytest.mark.skipif(not compiled._FAST_FLAGS, reason="numba without TargetConfig internals")
def test_fast_flag_comparisons_serve_a_kernels_compile_only(tmp_path):
    calls, hash_back, eq_back = _run_numba_script(tmp_path, "flags.py", _FLAG_SWITCH)
    # The kernel's typing looked its operations up with the fast hash; after the compile
    # numba's own methods are back for any other numba code.
    assert calls > 0 and hash_back and eq_back


_MEMO_SWITCH = """
import json, numpy as np
from numba.core.typing import context
from pcseg import compiled
remembered = []
memo = compiled._memo_resolve
def counted(self, func, args, kws):
    sig = memo(self, func, args, kws)
    remembered.append(len(compiled._call_memo or {}))
    return sig
compiled._memo_resolve = counted
from pcseg.compiled import kernel
@kernel
def ours(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i] if a[i] > b[i] else a[i] - b[i]
        s += a[i] * b[i] if a[i] > b[i] else a[i] - b[i]
    return s
assert ours(np.arange(4.0), np.ones(4)) == 2 * (-1 + 0 + 2 + 3)
print(json.dumps([len(remembered), max(remembered),
                  context.BaseContext.resolve_function_type is compiled._numba_resolve,
                  compiled._call_memo is None]))
"""


@pytest.mark.skipif(not compiled._MEMO_CALLS, reason="numba without these typing internals")
def test_call_signatures_are_remembered_during_a_kernels_compile_only(tmp_path):
    calls, remembered, numba_back, cleared = _run_numba_script(tmp_path, "memo.py",
                                                               _MEMO_SWITCH)
    # The kernel's repeated operations were typed through the memo, fewer kinds than
    # calls; after the compile numba's own method is back and the memo is gone.
    assert calls > remembered > 0
    assert numba_back and cleared


_PASSES = """
import json, numba, numpy as np
from pcseg.compiled import kernel
def total(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i]
    return s
ours, theirs = kernel(total), numba.njit(total)
assert ours(np.ones(3)) == theirs(np.ones(3)) == 3.0
def passes(d):
    return sorted(p.split("_", 1)[1] for p in
                  d.get_metadata(d.signatures[0])["pipeline_times"]["nopython"])
print(json.dumps([passes(ours), passes(theirs)]))
"""


@pytest.mark.skipif(not compiled._SWAP_OPT, reason="numba without its compiler internals")
def test_kernels_skip_the_closure_and_array_expression_passes(tmp_path):
    ours, theirs = _run_numba_script(tmp_path, "passes.py", _PASSES)
    skipped = {"inline_closure_likes", "nopython_rewrites"}
    assert skipped <= set(theirs)
    assert not skipped & set(ours)
    assert set(ours) == set(theirs) - skipped


_NO_REFCOUNTS = """
import json, numpy as np
from pcseg.compiled import kernel
@kernel
def scaled(a, out):
    row = a[0]  # a view of the argument: no reference count to keep
    for i in range(row.shape[0]):
        out[i] = 2.0 * row[i]
@kernel
def allocates(n):
    return np.empty(n).shape[0]
out = np.zeros(3)
scaled(np.arange(6.0).reshape(2, 3), out)
try:
    allocates(3)
    refused = False
except Exception:
    refused = True
print(json.dumps([out.tolist(), refused]))
"""


@pytest.mark.skipif(not compiled._NO_NRT, reason="numba without the _nrt option")
def test_kernels_run_without_reference_counts_and_cannot_allocate(tmp_path):
    out, refused = _run_numba_script(tmp_path, "nrt.py", _NO_REFCOUNTS)
    assert out == [0.0, 2.0, 4.0]
    assert refused  # kernels take their arrays from the caller
