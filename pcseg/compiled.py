"""The one place where the compiled (numba) or the numpy path of every kernel is chosen.

Every operation with a compiled inner loop is written twice, side by side in the module
that owns its concept: the numpy reference (the public function itself, whose body is
the definition) and a compiled path that calls a numba kernel. :func:`dispatch` joins
the two into one public function that picks a path at every call from :func:`backend`::

    @kernel
    def _lbp_kernel(gray, out): ...            # the loop, compiled by numba

    def _lbp_codes_numba(gray): ...            # allocates, calls _lbp_kernel

    @dispatch(_lbp_codes_numba)
    def lbp_codes(gray): ...                   # docstring and numpy reference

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
to 0.5 s of compile that way, with the same results and speed (issue 14).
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

        def __init__(self) -> None:
            self.said = False
            self.lock = threading.Lock()

        def on_start(self, event: Any) -> None:
            func = getattr(event.data.get("dispatcher"), "py_func", None)
            # `or ""`: a function made by exec() without a __name__ has __module__ None,
            # and this listener sees every numba compile of the process, not only ours.
            if self.said or not (getattr(func, "__module__", None) or "").startswith("pcseg"):
                return
            with self.lock:
                if self.said:
                    return
                self.said = True
            where = f"cached in {CACHE_DIR}" if CACHE_DIR else "not cached: no writable folder"
            log.info("compiling the numba kernels once (some seconds; %s, later runs "
                     "load them)", where)

        def on_end(self, event: Any) -> None:
            pass

    _numba_event.register("numba:compile", _FirstCompile())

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


def kernel(func: Callable | None = None, *, inline: bool = False) -> Any:
    """Compile ``func`` with ``numba.njit(cache=True, nogil=True)``; None without numba.

    Compiled at its first call (for the argument types of that call), so a run compiles
    only the kernels it uses; cached in :data:`CACHE_DIR`.

    Use as ``@kernel`` or ``@kernel(inline=True)``; ``inline=True`` is for small
    per-pixel helpers called by other kernels, so that the call costs nothing.

    Returns
    -------
    numba dispatcher or None
        (``@kernel(inline=True)``: the decorator that makes it.)
    """
    def compile_(f: Callable) -> Callable | None:
        if not AVAILABLE:
            return None
        return numba.njit(cache=CACHE_DIR is not None, nogil=True,
                          inline="always" if inline else "never")(f)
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
