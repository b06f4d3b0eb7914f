"""The one place where the compiled (numba) or the numpy path of every kernel is chosen.

Every operation with a compiled inner loop is written twice, side by side in the module
that owns its concept: the numpy reference (the public function itself, whose body is
the definition) and a compiled path that calls a numba kernel. :func:`dispatch` joins
the two into one public function that picks a path at every call from :func:`backend`::

    @kernel
    def _edge_strength_kernel(nf, valid, ..., out): ...   # the loop, compiled by numba

    def _normal_edge_strength_numba(normals, valid): ...  # allocates, calls the kernel

    @dispatch(_normal_edge_strength_numba)
    def normal_edge_strength(normals, valid): ...         # docstring and numpy reference

Both paths give the same results (tests run both through the ``backend`` fixture of
``tests/conftest.py``). The compiled path is used when numba is installed
(``pip install pcseg[fast]``) unless the environment variable ``PCSEG_NO_NUMBA=1`` is set;
:func:`use_backend` switches for a block of code (tests, benchmarks).

Kernels that call each other must sit in one source file: numba resolves a called
kernel through the caller's module globals, and its on-disk cache does not notice edits
to kernels in other files.

Compiled kernels are cached on disk in a user-writable folder (:func:`cache_dir`:
``$PCSEG_CACHE_DIR``, else ``$XDG_CACHE_HOME/pcseg/numba`` or ``~/.cache/pcseg/numba``),
not beside the sources, which an installed package may not be allowed to write. The
first run compiles each kernel it calls once (and says so in one INFO log line); later
runs load them from the cache.

First-run cost: each numpy function or builtin a kernel calls (``np.empty``, ``np.zeros``,
``.view``, ``min``/``max`` of a tuple...) is compiled as a function of its own, 0.05-0.3 s
each, the first time any kernel of the process needs it, and on a 640x480 frame these cost
more than the kernels' loops did. So kernels take their scratch arrays from the caller and
write minima and maxima as conditional expressions; the Otsu kernel went from about 2.3 s
to 0.5 s of compile that way, with the same results and speed (issue 14). ``.reshape``
in a kernel is one of those (0.13 s): callers pass the flat views. Slices and row views
inside a kernel (``a[1:]``, ``a[r]``) are not compiled on their own but each is lowered as
an array of its own (bounds, shape, strides, reference counts): kernels index the
caller's arrays with offsets instead (the edge strength compiled about 30 % faster that
way, with the same speed and bits). Where a few OpenCV calls do the same (LBP codes),
they replace the kernel. The kernels compile at LLVM level :data:`KERNEL_OPT` (1, not
numba's 3; see :class:`_KernelCompiler`), except the few that run measurably faster at
level 3 for little more compile, which say so (``@kernel(opt=3)``: the Gaussian unaries
about twice as fast, the smoothed normals and the block majority 10-25 %). Loop-
invariant values read from a small array inside a loop that stores to other arrays are
loaded again after every store (numba's arrays may alias), so kernels hold them in locals
(the warp's motion: the kernel about twice as fast).

Where a first run's seconds go (7-Scenes, structure mode, numba's pipeline timings): about
45 % LLVM (function passes, module passes and machine code about equally), the rest
numba's own type inference, lowering and IR passes, and about 0.07 s a kernel whatever
its size (wrappers, linking, the cache file). Tried and left out, no measurable gain
within the noise of a shared machine: ``no_rewrites``, ``no_cfunc_wrapper``,
``error_model="numpy"``, skipping the per-function LLVM passes (the module passes then
take as long), IR-inlining the ICM start kernel into its sweep; LLVM level 0 saves little
(the unoptimised code takes longer to lower and emit) and stops the caching of kernels that
call other kernels.

Two shortcuts save a first run about 1.5 s more, with the same LLVM IR for every kernel:
numba's typing remembers the signature of each operator and function it resolved in a
kernel (:func:`_memo_calls`; numba remembers only failures), and a kernel's compile skips
the passes for closures and whole-array expressions (:data:`_SKIPPED_PASSES`), which
kernels do not use. Kernels compile without numba's reference counting (``_nrt=False``):
about 0.7 s less, the same results; a kernel that allocates an array fails to compile.
Tried and left out: numba's Python and C wrappers dropped for kernels only kernels call
(about 0.1 s, but calling one from Python crashes the interpreter).

Each kernel costs a first run about 0.07 s whatever its size (its wrapper unpacks every
array argument, about 6 ms each), so kernels called back to back by one caller are one
kernel: the region renumbering is a second call of the nearest-region kernel, the box
sums of the smoothed normals are written out in their kernel. Numba's typing looks every
overloaded operation up in a cache keyed by the compile's flags, whose hash and equality
read each of their ~40 options through a property; :func:`_fast_flags` gives the same
results from the set values while a pcseg kernel compiles. Tried and left out: the ICM
start written out in its sweep kernel (0.2 s less compile, but ICM about 1.3 % slower
per frame at LLVM level 1), per-neighbour blocks in the ICM sweep (0.1 s, 2 % slower),
IR-inlining the box sums (0.1 s more: numba's inliner retypes the callee).
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import logging
import os
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

from pcseg.errors import InputError, check_choice

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])

#: Every backend name, in order of preference.
BACKENDS = ("numba", "numpy")



def cache_dir(environ: Mapping[str, str] | None = None) -> Path | None:
    """The folder the compiled kernels are cached in, created if needed.

    ``$PCSEG_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/pcseg/numba``, else
    ``~/.cache/pcseg/numba``; when that folder cannot be created or written, a folder of
    this user in the temporary directory.

    Parameters
    ----------
    environ : mapping, optional
        The environment to read (default ``os.environ``).

    Returns
    -------
    Path or None
        None when no candidate is writable (the kernels are then compiled in every run).
    """
    env = os.environ if environ is None else environ
    if env.get("PCSEG_CACHE_DIR"):
        first = Path(env["PCSEG_CACHE_DIR"]).expanduser()
    else:
        base = env.get("XDG_CACHE_HOME") or str(Path(env.get("HOME") or "~") / ".cache")
        first = Path(base).expanduser() / "pcseg" / "numba"
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    for folder in (first, Path(tempfile.gettempdir()) / f"pcseg-numba-{uid}"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            log.debug("kernel cache folder %s not usable: %s", folder, exc)
            continue
        if os.access(folder, os.W_OK | os.X_OK):
            return folder
        log.debug("kernel cache folder %s is not writable", folder)
    return None


#: Where the compiled kernels are cached (None: not cached; see :func:`cache_dir`).
CACHE_DIR: Path | None = None

try:
    if os.environ.get("PCSEG_NO_NUMBA"):
        raise ImportError("disabled by PCSEG_NO_NUMBA")
    import numba
    from numba.core import event as _numba_event
    AVAILABLE = True
except ImportError as exc:  # numba is optional: the numpy paths are the reference
    numba = None
    AVAILABLE = False
    log.debug("numba kernels unavailable (%s); using numpy", exc)

if AVAILABLE:
    # Must be set before the first kernel is decorated: numba picks a kernel's cache
    # folder then. An explicit NUMBA_CACHE_DIR is the user's choice and is kept.
    if os.environ.get("NUMBA_CACHE_DIR") and not os.environ.get("PCSEG_CACHE_DIR"):
        CACHE_DIR = Path(numba.config.CACHE_DIR)
    else:
        CACHE_DIR = cache_dir()
        numba.config.CACHE_DIR = str(CACHE_DIR) if CACHE_DIR is not None else ""

    class _FirstCompile(_numba_event.Listener):
        """Says once per process, when a pcseg kernel is compiled rather than loaded
        from the cache, that this happens once."""

        def on_start(self, event: Any) -> None:
            func = getattr(event.data.get("dispatcher"), "py_func", None)
            # `or ""`: a function made by exec() without a __name__ has __module__ None,
            # and this listener sees every numba compile of the process, not only ours.
            if not (getattr(func, "__module__", None) or "").startswith("pcseg"):
                return
            say_compiling()

        def on_end(self, event: Any) -> None:
            pass

    _numba_event.register("numba:compile", _FirstCompile())

_said_compiling = False
_said_lock = threading.Lock()


def say_compiling(helper: str = "") -> None:
    """Say in one INFO line, once per process, that the kernels are being compiled, once.

    Parameters
    ----------
    helper : str
        What a helper process does meanwhile (:mod:`pcseg.precompile`), for the same line.
    """
    global _said_compiling
    with _said_lock:
        if _said_compiling:
            return
        _said_compiling = True
    where = f"cached in {CACHE_DIR}" if CACHE_DIR else "not cached: no writable folder"
    log.info("compiling the numba kernels once (some seconds%s; %s, later runs load them)",
             f", {helper}" if helper else "", where)


#: LLVM optimisation level of pcseg's kernels (numba's default is 3), unless the user
#: sets ``NUMBA_OPT``, which then applies to them as to any numba code.
KERNEL_OPT = 1


#: The attribute of a kernel's Python function that holds its own level (``kernel(opt=)``).
_OWN_OPT = "_pcseg_kernel_opt"


def kernel_opt(environ: Mapping[str, str] | None = None, own: int | None = None) -> int | None:
    """The optimisation level a pcseg kernel compiles at, or None for numba's own.

    Parameters
    ----------
    environ : mapping, optional
        The environment to read (default ``os.environ``).
    own : int, optional
        The kernel's own level (``kernel(opt=...)``), instead of :data:`KERNEL_OPT`.

    Returns
    -------
    int or None
        ``own`` or :data:`KERNEL_OPT`, or None when ``NUMBA_OPT`` is set or numba is
        unavailable.
    """
    env = os.environ if environ is None else environ
    if not AVAILABLE or "NUMBA_OPT" in env:
        return None
    return KERNEL_OPT if own is None else own


_KernelCompiler: Any = None
_SWAP_OPT = False
_FAST_FLAGS = False
_MEMO_CALLS = False
_NO_NRT = False
if AVAILABLE:
    try:  # numba internals (0.58-0.68 have them); without them numba's own level is used
        from numba.core import config as _numba_config
        from numba.core import targetconfig as _targetconfig
        from numba.core import types as _numba_types
        from numba.core.compiler import Compiler as _Compiler
        from numba.core.compiler_lock import global_compiler_lock as _compiler_lock
        from numba.core.typed_passes import NopythonRewrites as _NopythonRewrites
        from numba.core.typing import context as _typing_context
        from numba.core.untyped_passes import InlineClosureLikes as _InlineClosureLikes
        _SWAP_OPT = hasattr(_Compiler, "_compile_core")
        _FAST_FLAGS = (hasattr(_targetconfig, "TargetConfig")
                       and hasattr(_targetconfig.TargetConfig, "options")
                       and "_values" in getattr(_targetconfig.TargetConfig, "__slots__", ()))
        _MEMO_CALLS = all(hasattr(_typing_context.BaseContext, name) for name in (
            "resolve_function_type", "_lookup_global"))
        from numba.core.cpu import CPUTargetOptions as _CPUTargetOptions
        _NO_NRT = hasattr(_CPUTargetOptions, "_nrt")
    except ImportError:
        pass

if _MEMO_CALLS:
    _numba_resolve = _typing_context.BaseContext.resolve_function_type
    _call_memo: dict[Any, Any] | None = None

    def _memo_resolve(self: Any, func: Any, args: Any, kws: Any) -> Any:
        """numba's ``resolve_function_type``, remembering its signatures for plain
        function types (operators, numpy and math functions, builtins) for the rest of a
        kernel's compile. numba remembers only failures: each ``a[i, j]`` or ``x < y`` of
        a kernel tried every template of its operator again (the ICM kernel types about
        1600 such calls of fewer than 100 kinds)."""
        fnty = func
        if not isinstance(func, _numba_types.Type):
            fnty = self._lookup_global(func)
        if not isinstance(fnty, _numba_types.Function):
            return _numba_resolve(self, func, args, kws)
        try:
            key = (self, func, tuple(args), tuple(sorted(kws.items())) if kws else ())
            sig = _call_memo.get(key)
        except TypeError:  # an unhashable argument type: not remembered
            return _numba_resolve(self, func, args, kws)
        if sig is None:
            sig = _numba_resolve(self, func, args, kws)
            if sig is not None:
                _call_memo[key] = sig
        return sig

    @contextlib.contextmanager
    def _memo_calls() -> Iterator[None]:
        """:func:`_memo_resolve` while a pcseg kernel compiles (a kernel compiled inside
        another's compile shares its memo), numba's own method after it (issue 14: about
        15 % less compile for the ICM, pyramid and unaries kernels, the same machine code).
        """
        global _call_memo
        outer = _call_memo is not None
        if not outer:
            _call_memo = {}
            _typing_context.BaseContext.resolve_function_type = _memo_resolve
        try:
            yield
        finally:
            if not outer:
                _typing_context.BaseContext.resolve_function_type = _numba_resolve
                _call_memo = None
else:
    _memo_calls = contextlib.nullcontext  # type: ignore[assignment]

if _FAST_FLAGS:
    _TargetConfig = _targetconfig.TargetConfig
    _numba_flags_hash = _TargetConfig.__hash__
    _numba_flags_eq = _TargetConfig.__eq__
    _flag_hashes: dict[type, int] = {}
    _flag_defaults: dict[type, dict[str, Any]] = {}

    def _flags_hash(self: Any) -> int:
        """numba's ``TargetConfig.__hash__``, ``hash(tuple(sorted(self.values())))``, is
        the hash of the sorted option names (``sorted`` of a dict sorts its keys), the
        same for every instance of a class, but reads all ~40 options each time: once per
        class here."""
        cls = type(self)
        h = _flag_hashes.get(cls)
        if h is None:
            h = _flag_hashes[cls] = hash(tuple(sorted(cls.options)))
        return h

    def _flags_eq(self: Any, other: Any) -> Any:
        """numba's ``TargetConfig.__eq__`` (``self.values() == other.values()``: every
        option's value, set or default) from the set values and the class defaults."""
        if self is other:
            return True
        cls = type(self)
        if type(other) is not cls:
            return _numba_flags_eq(self, other)
        mine, theirs = self._values, other._values
        if mine == theirs:
            return True
        defaults = _flag_defaults.get(cls)
        if defaults is None:
            defaults = _flag_defaults[cls] = {k: o.default for k, o in cls.options.items()}
        return {**defaults, **mine} == {**defaults, **theirs}

    @contextlib.contextmanager
    def _fast_flags() -> Iterator[None]:
        """numba's flag comparisons, the same results, faster, while a pcseg kernel
        compiles.

        Typing looks every overloaded operation up in a cache keyed by the compile's
        flags, whose hash and equality read every option through a property: about 7000
        look-ups for the ICM kernel, about 0.15 of its 2.5 CPU s (issue 14). Switched for
        the compile only, under numba's compiler lock, like the LLVM level.
        """
        saved = _TargetConfig.__hash__, _TargetConfig.__eq__
        _TargetConfig.__hash__, _TargetConfig.__eq__ = _flags_hash, _flags_eq
        try:
            yield
        finally:
            _TargetConfig.__hash__, _TargetConfig.__eq__ = saved
else:
    _fast_flags = contextlib.nullcontext  # type: ignore[assignment]

if _SWAP_OPT:
    #: numba passes a pcseg kernel's compile skips: inlining closures, lambdas and
    #: comprehensions, and the rewrites after typing (whole-array expressions, string-keyed
    #: items, constant arrays). Kernels are loops over elements and use none of them;
    #: without the two passes every 7-Scenes kernel has the same LLVM IR, for about 0.7 s
    #: less of a first run's compile (issue 14). A kernel that defines a closure or a
    #: comprehension fails to compile instead (tests run every kernel).
    _SKIPPED_PASSES = (_InlineClosureLikes, _NopythonRewrites)

    class _KernelCompiler(_Compiler):  # type: ignore[no-redef]
        """numba's compiler with :func:`kernel_opt` as the LLVM level, for pcseg's kernels
        only (their ``pipeline_class``), faster flag comparisons (:func:`_fast_flags`) and
        remembered call signatures (:func:`_memo_calls`).

        numba reads the level from ``numba.core.config.OPT`` whenever it builds a pass
        pipeline, all of them inside ``_compile_core`` and under numba's compiler lock, so
        swapping it for that call leaves the user's other numba code at its own level
        (``NUMBA_OPT`` in the environment would change it for all of it). At level 1 the
        first run of a 7-Scenes sequence compiles about 10 % less, with the same per-frame
        time for most kernels (issue 14); a kernel's own level (``kernel(opt=...)``)
        replaces it for that kernel.
        """

        def define_pipelines(self) -> Any:
            """numba's pipeline without the passes for closures and whole-array
            expressions, which pcseg's kernels do not use (see :data:`_SKIPPED_PASSES`)."""
            pipelines = super().define_pipelines()
            for pm in pipelines:
                if isinstance(getattr(pm, "passes", None), list):
                    pm.passes = [p for p in pm.passes if p[0] not in _SKIPPED_PASSES]
            return pipelines

        def _compile_core(self) -> Any:
            level = kernel_opt(own=getattr(self.state.func_id.func, _OWN_OPT, None))
            with _compiler_lock, _fast_flags(), _memo_calls():
                if level is None:
                    return super()._compile_core()
                saved = _numba_config.OPT
                _numba_config.OPT = type(saved)(level)
                try:
                    return super()._compile_core()
                finally:
                    _numba_config.OPT = saved

# Process-wide, not per thread: switched only by use_backend (tests, benchmarks).
_active = "numba" if AVAILABLE else "numpy"


def backend() -> str:
    """The backend in use: ``"numba"`` or ``"numpy"``."""
    return _active


def available_backends() -> tuple[str, ...]:
    """The backends this process can run: ``("numba", "numpy")`` or ``("numpy",)``."""
    return BACKENDS if AVAILABLE else ("numpy",)


@contextlib.contextmanager
def use_backend(name: str) -> Iterator[str]:
    """Run a block with the given backend, then restore the previous one.

    Parameters
    ----------
    name : {"numba", "numpy"}

    Yields
    ------
    str
        ``name``.

    Raises
    ------
    InputError
        For an unknown name, or ``"numba"`` when numba is not installed or disabled.
    """
    global _active
    check_choice("backend", name, BACKENDS)
    if name not in available_backends():
        raise InputError(f"backend {name!r} is not available (numba is not installed or "
                         f"PCSEG_NO_NUMBA is set); available: "
                         f"{', '.join(available_backends())}")
    previous, _active = _active, name
    try:
        yield name
    finally:
        _active = previous


def kernel(func: Callable | None = None, *, inline: bool = False,
           opt: int | None = None) -> Any:
    """Compile ``func`` with ``numba.njit(cache=True, nogil=True)``; None without numba.

    Compiled at its first call (for the argument types of that call), so a run compiles
    only the kernels it uses; cached in :data:`CACHE_DIR`; at LLVM level
    :func:`kernel_opt`.

    Use as ``@kernel``, ``@kernel(inline=True)`` or ``@kernel(opt=3)``; ``inline=True`` is
    for small per-pixel helpers called by other kernels, so that the call costs nothing;
    ``opt`` is the kernel's own LLVM level, for the few kernels that run measurably
    faster at another than :data:`KERNEL_OPT` (a user's ``NUMBA_OPT`` still applies to
    all).

    Returns
    -------
    numba dispatcher or None
        (``@kernel(inline=True)``: the decorator that makes it.)
    """
    def compile_(f: Callable) -> Callable | None:
        if not AVAILABLE:
            return None
        if opt is not None:
            setattr(f, _OWN_OPT, int(opt))
        # Without numba's reference counting (kernels allocate nothing; a kernel that
        # does fails to compile): no increments and decrements of the array arguments to
        # emit and prune, about 0.7 s less of a first run's compile, the same results.
        return numba.njit(cache=CACHE_DIR is not None, nogil=True,
                          inline="always" if inline else "never",
                          **({"_nrt": False} if _NO_NRT else {}),
                          **({"pipeline_class": _KernelCompiler} if _KernelCompiler else {}))(f)
    return compile_ if func is None else compile_(func)


def _parameters(func: Callable) -> list[tuple[str, Any, Any]]:
    return [(p.name, p.kind, p.default) for p in inspect.signature(func).parameters.values()]


def dispatch(compiled: Callable) -> Callable[[F], F]:
    """Join a numpy reference (the decorated function) and its compiled path.

    The result calls ``compiled`` while :func:`backend` is ``"numba"`` and the reference
    otherwise; it keeps the reference's name and docstring, and exposes both as
    ``.reference`` and ``.compiled``.

    Parameters
    ----------
    compiled : callable
        Same parameters and defaults as the reference (checked here).

    Raises
    ------
    TypeError
        When the two signatures differ.
    """
    def wrap(reference: F) -> F:
        if _parameters(compiled) != _parameters(reference):
            raise TypeError(f"{compiled.__qualname__} and {reference.__qualname__} must take "
                            f"the same parameters")

        @functools.wraps(reference)
        def call(*args: Any, **kwargs: Any) -> Any:
            if _active == "numba":
                return compiled(*args, **kwargs)
            return reference(*args, **kwargs)

        call.reference = reference
        call.compiled = compiled
        return call
    return wrap
