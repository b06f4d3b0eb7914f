"""Where the items run: a local process pool or a Ray cluster.

``local``  a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes
           (:class:`LocalEngine`).
``ray``    one Ray task per item (``pip install pcseg[ray]``) on a local cluster started for
           the run (``ray.init(num_cpus=workers)``) or an existing one (``address``)
           (:class:`RayEngine`). The output folder and the inputs must be on a file system
           the workers share.

Both run :func:`pcseg.batch.worker.run_item` on their workers; a worker that dies gets
its item a ``failed`` record (:func:`pcseg.batch.worker.failed_record`).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from pcseg.batch.worker import failed_record, run_item, worker_init
from pcseg.errors import InputError

__all__ = ["ENGINES", "LocalEngine", "RayEngine", "start_engine", "stop_ray"]

ENGINES = ("local", "ray")


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT while processes are started: they inherit the blocked signal, so a
    terminal's Ctrl-C (sent to the whole process group) reaches only the batch, which stops
    them itself; a Ctrl-C meanwhile is delivered to the batch at the end of the block."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    except (AttributeError, OSError, ValueError):
        old = None
    try:
        yield
    finally:
        if old is not None and signal.SIGINT not in old:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


class LocalEngine:
    """Items on a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes.

    An engine keeps ``pending`` (its submitted items) and ``capacity`` (items it runs at
    once); :meth:`submit` starts an item, :meth:`wait` returns the (spec, record) pairs of
    the items finished within a timeout, :meth:`close` stops it.
    """

    name = "local"

    def __init__(self, workers: int):
        import multiprocessing
        self.workers = workers
        self.capacity = workers
        self._ctx = multiprocessing.get_context("spawn")
        self.pool = self._new_pool()
        self.pending = {}

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                      initializer=worker_init, initargs=(os.getpid(),))

    def submit(self, spec: dict[str, Any]) -> None:
        with _sigint_blocked():  # the pool starts its processes here
            self.pending[self.pool.submit(run_item, spec)] = spec

    def wait(self, timeout: float) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        done, _ = cf.wait(list(self.pending), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out, broken = [], False
        for fut in done:
            spec = self.pending.pop(fut)
            try:
                out.append((spec, fut.result()))
            except cf.process.BrokenProcessPool as exc:
                broken = True
                out.append((spec, failed_record(spec, f"the batch worker process died "
                                                          f"({exc})")))
            except Exception as exc:
                out.append((spec, failed_record(spec, f"{type(exc).__name__}: {exc}")))
        if broken:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new_pool()
        return out

    def close(self, kill: bool = False) -> None:
        if kill:
            for proc in list(getattr(self.pool, "_processes", {}).values()):
                proc.kill()
        self.pool.shutdown(wait=not kill, cancel_futures=True)


class RayEngine:
    """One Ray task per item, on a local cluster started for the run or on ``address``.

    The output folder and the inputs must be on a file system the workers share.
    """

    name = "ray"

    def __init__(self, workers: int | None, address: str | None):
        try:
            import ray
        except ImportError:
            raise InputError("--engine ray needs Ray, which is not installed here; install it "
                             "with: pip install 'pcseg[ray]' (or pip install 'ray>=2.9')") from None
        self.ray = ray
        kwargs = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                      configure_logging=False)
        # Ray's core installs its own SIGINT / SIGTERM handlers (SIGTERM: a C++ stack dump
        # and exit 1); the command's handlers are put back so that a signal stops the batch
        # the same way on both engines.
        main = threading.current_thread() is threading.main_thread()
        handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} \
            if main else {}
        try:
            with _sigint_blocked():  # the cluster's processes: stopped by the batch
                if address:
                    ray.init(address=address, **kwargs)
                else:
                    ray.init(address="local", num_cpus=workers, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise InputError(f"could not start or reach a Ray cluster "
                             f"({'address ' + repr(address) if address else 'local'}): {exc}") \
                from None
        finally:
            for num, handler in handlers.items():
                if handler is not None:
                    signal.signal(num, handler)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = workers or max(1, cpus)
        self.remote = ray.remote(num_cpus=1, max_retries=0)(run_item)
        self.pending = {}

    def submit(self, spec: dict[str, Any]) -> None:
        self.pending[self.remote.remote(spec)] = spec

    def wait(self, timeout: float) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        refs = list(self.pending)
        try:
            ready, _ = self.ray.wait(refs, num_returns=len(refs), timeout=timeout,
                                     fetch_local=True)
        except SystemError as exc:
            _raise_interrupt(exc)
            raise
        out = []
        for ref in ready:
            spec = self.pending.pop(ref)
            try:
                out.append((spec, self.ray.get(ref)))
            except SystemError as exc:
                _raise_interrupt(exc)
                raise
            except Exception as exc:  # WorkerCrashedError, OutOfMemoryError, RayTaskError...
                msg = str(exc).strip().splitlines()
                out.append((spec, failed_record(
                    spec, f"Ray {type(exc).__name__}: {msg[0] if msg else ''}")))
        return out

    def close(self, kill: bool = False) -> None:
        if kill:
            for ref in list(self.pending):
                try:
                    self.ray.cancel(ref, force=True)
                except Exception:
                    pass
        self.ray.shutdown()


def _raise_interrupt(exc: BaseException) -> None:
    """Raise the interrupt behind ``exc``, if any.

    A signal handler's exception (KeyboardInterrupt, :class:`pcseg.errors.Interrupted`)
    raised while Ray's compiled ``wait`` / ``get`` checks for signals comes out as a
    ``SystemError`` ("returned a result with an exception set") whose context is the
    interrupt: the batch must see the interrupt.
    """
    seen = exc.__cause__ or exc.__context__
    while seen is not None:
        if not isinstance(seen, Exception):  # KeyboardInterrupt, Interrupted
            raise seen.with_traceback(None) from None
        seen = seen.__cause__ or seen.__context__


def stop_ray() -> None:
    """Shut down Ray if this process started or joined a cluster (a run interrupted while
    the cluster was starting)."""
    ray = sys.modules.get("ray")
    try:
        if ray is not None and ray.is_initialized():
            ray.shutdown()
    except Exception:  # stopping anyway: nothing more to do
        pass


def start_engine(engine: str, workers: int | None,
                 address: str | None = None) -> LocalEngine | RayEngine:
    """Start engine ``engine`` (one of :data:`ENGINES`) of ``workers`` workers."""
    return LocalEngine(workers) if engine == "local" else RayEngine(workers, address)
