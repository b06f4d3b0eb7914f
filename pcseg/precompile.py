"""A first run's kernels compiled by two processes: the command and a helper (issue 14).

numba compiles a kernel at its first call, so a command's first run on an empty cache
compiles its kernels one after the other (about 7 s for ``pcseg sequence`` on one core).
When the command may use more than one CPU, :func:`start` has a helper process (a fork of
the command) compile the same kernels into the same cache from the last the command will
need back to the first, while the command compiles them from the first on as it meets
them. numba looks a kernel up in its on-disk cache before it compiles it, so each process
loads what the other has finished; they meet in the middle, and at most the kernel one of
them is compiling then is compiled twice. Nothing depends on the helper: it changes when a
kernel is compiled, never what the command computes, and a command whose helper is slow,
gone or out of date compiles what it misses itself.

The kernels and their argument types are recorded per command in
``precompile_kernels.json``, in the order of first use, by
``benchmarks/kernel_manifest.py`` from runs on the shipped frames (a test checks it
against fresh runs). The helper starts only when a listed kernel is missing from the
cache, on Linux, never on one CPU (the process's affinity: it would only take turns with
the command) and not with ``PCSEG_COMPILE_AHEAD=0``; the command stops it when it ends.
``pcseg.apps.common.run`` starts it for ``pcseg label``, ``sequence`` and ``map``; the
library never does on its own.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import multiprocessing
import os
import re
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from pcseg import compiled

log = logging.getLogger(__name__)

#: The kernels of each command, in the order of their first use (see the module's doc).
MANIFEST = Path(__file__).with_name("precompile_kernels.json")

#: The environment variable that turns the helper off ("0").
SWITCH = "PCSEG_COMPILE_AHEAD"

_ARRAY = re.compile(r"(readonly )?array\((\w+), ([1-9])d, ([CFA])\)")


class KernelCall(NamedTuple):
    """One kernel and the numba types of its arguments, as the manifest lists them."""

    module: str
    name: str
    args: tuple[str, ...]

    def signature(self) -> tuple[Any, ...]:
        """The numba types of the arguments (:func:`numba_type` of each)."""
        return tuple(numba_type(a) for a in self.args)


def manifest(path: Path = MANIFEST) -> dict[str, list[KernelCall]]:
    """The kernels each command compiles, by command (``"sequence segments icm"``, ...).

    Parameters
    ----------
    path : Path
        The manifest (default: the one installed with pcseg).

    Returns
    -------
    dict of str to list of KernelCall
        In the order of first use.
    """
    data = json.loads(Path(path).read_text())
    return {key: [KernelCall(m, n, tuple(a)) for m, n, a in calls]
            for key, calls in data["commands"].items()}


def numba_type(text: str) -> Any:
    """The numba type that prints as ``text`` (``"array(float32, 2d, C)"``, ``"int64"``).

    Only what kernels take: arrays (C, F or any layout, read-only or not) of numba's
    scalar types, and those scalars.

    Raises
    ------
    ValueError
        For any other text.
    """
    from numba.core import types

    def scalar(name: str) -> Any:
        t = getattr(types, "boolean" if name == "bool" else name, None)
        if not isinstance(t, (types.Integer, types.Float, types.Boolean)):
            raise ValueError(f"not a numba array or scalar type a kernel takes: {text!r}")
        return t

    m = _ARRAY.fullmatch(text)
    if m:
        return types.Array(scalar(m[2]), int(m[3]), m[4], readonly=bool(m[1]))
    return scalar(text)


def _dispatcher(call: KernelCall) -> Any:
    return getattr(importlib.import_module(call.module), call.name)


def missing(calls: Sequence[KernelCall]) -> list[KernelCall]:
    """The kernels of ``calls`` that numba's cache does not hold for these types.

    Reads each kernel's cache index, as numba does before it compiles (its key: the
    types, this machine's CPU, the kernel's bytecode; the index is void once the source
    file changed); nothing is compiled or loaded.
    """
    out = []
    for call in calls:
        d = _dispatcher(call)
        key = d._cache._index_key(call.signature(), d.targetctx.codegen())
        if key not in d._cache._cache_file._load_index():
            out.append(call)
    return out


def _cpus() -> int:
    return len(os.sched_getaffinity(0))


def start(command: str, environ: dict[str, str] | None = None) -> Any:
    """Start the helper for ``command`` when it would help; the process, or None.

    The helper is a fork of this process (:mod:`multiprocessing`'s ``fork`` start
    method), so that it compiles at once, with the kernels' modules and numba already
    imported (a new interpreter spends about 1.8 s importing them). Start it before the
    command starts threads of its own.

    Parameters
    ----------
    command : str
        A key of :func:`manifest`: the command, its label mode and solver (``"sequence
        structure icm"``).
    environ : dict, optional
        The environment to read (default ``os.environ``).

    Returns
    -------
    multiprocessing.Process or None
        None without numba or a cache folder, with ``PCSEG_COMPILE_AHEAD=0``, on one CPU,
        on systems other than Linux (forking a process with macOS's frameworks loaded is
        not safe), for a command the manifest does not list and when the cache holds all
        its kernels. Pass it to :func:`stop` when the command ends.
    """
    env = os.environ if environ is None else environ
    if (not compiled.AVAILABLE or compiled.CACHE_DIR is None or env.get(SWITCH) == "0"
            or compiled.backend() != "numba" or not sys.platform.startswith("linux")
            or _cpus() < 2):
        return None
    try:
        calls = manifest().get(command)
        todo = missing(calls) if calls else []
    except Exception as exc:  # numba's cache internals moved: the command compiles alone
        log.debug("no kernels compiled ahead: %s: %s", type(exc).__name__, exc)
        return None
    if not todo:
        return None
    compiled.say_compiling(f"{len(todo)} of them by a second process, from the last used "
                           "back")
    # A fork copies unwritten output buffers, and the child would write them again.
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    helper = multiprocessing.get_context("fork").Process(
        target=_helper, args=(todo,), name="pcseg-precompile", daemon=True)
    helper.start()
    return helper


def stop(helper: Any) -> None:
    """End the helper of :func:`start` (if any) if it is still compiling.

    numba writes a cache file under a temporary name and renames it, so a helper stopped
    in the middle leaves no broken entry.
    """
    if helper is None:
        return
    if helper.is_alive():
        helper.terminate()
        helper.join(5)
        if helper.is_alive():
            helper.kill()
    helper.join()


def compile_ahead(calls: Sequence[KernelCall]) -> None:
    """Compile (or load from the cache) the kernels of ``calls``, the last first."""
    for call in reversed(calls):
        _dispatcher(call).compile(call.signature())


def _helper(calls: Sequence[KernelCall]) -> None:
    """The forked helper: quiet (the command says what happens), stopped by SIGTERM or
    Ctrl-C at once, behind the command where the two compete for a CPU."""
    logging.disable(logging.CRITICAL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # ignored as the command is
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    with contextlib.suppress(OSError):
        os.nice(5)
    compile_ahead(calls)
