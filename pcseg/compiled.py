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
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import logging
import os
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from pcseg.errors import InputError, check_choice

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])

#: Every backend name, in order of preference.
BACKENDS = ("numba", "numpy")

try:
    if os.environ.get("PCSEG_NO_NUMBA"):
        raise ImportError("disabled by PCSEG_NO_NUMBA")
    import numba
    AVAILABLE = True
except ImportError as exc:  # numba is optional: the numpy paths are the reference
    numba = None
    AVAILABLE = False
    log.debug("numba kernels unavailable (%s); using numpy", exc)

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
        return numba.njit(cache=True, nogil=True, inline="always" if inline else "never")(f)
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
