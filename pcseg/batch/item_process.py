"""The item process: where a batch item's job runs, isolated from the batch.

An engine worker starts an item process (:data:`ITEM_COMMAND`, which calls :func:`serve`)
and keeps it for the next items, so that imports and compiled kernels are paid once per
worker; :class:`ItemProcess` is the worker's end. The two talk in JSON lines: a request
(``id``, ``job``, ``options``, ``out``, ``log``) on the item process's stdin, a reply
(``rc``, ``error``, ``clean``, ``seconds``) on the file descriptor named by
``PCSEG_BATCH_REPLY_FD``. The job (:func:`pcseg.pipeline.jobs.run_job`) writes its stdout
and stderr into the request's log file.

A failing item does not take the batch with it: a job's bad input is exit status 2 with
the command's message in the log; an exception, an exit or a signal (a segfault, the
kernel's out-of-memory killer), resident memory over ``memory_limit_mb`` or a run over
``timeout_s`` end the item process, which the worker replaces. Item processes die with
their parent (Linux ``PR_SET_PDEATHSIG``), so a killed batch leaves nothing running.
"""

from __future__ import annotations

import json
import logging
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["ITEM_COMMAND", "ItemProcess", "serve", "run_request", "die_with_parent"]

#: The item process's command after the Python interpreter (``python -c ...``).
ITEM_COMMAND = ("-c", "from pcseg.batch import serve; serve()")
#: Seconds between looks at a running item (its reply, its memory, the clock).
POLL_S = 0.2
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
# As the commands log (pcseg.apps.common.setup_logging), into the item's log.txt.
LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


def die_with_parent() -> None:
    """Linux: get SIGKILL when the parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def run_request(request: dict[str, Any]) -> int:
    """Run the job of one request, as its command would: the exit status.

    Parameters
    ----------
    request : dict
        ``job`` (``"label"`` or ``"sequence"``), ``options`` and ``out``.

    Returns
    -------
    rc : int
        0 done, 1 done but a picture could not be rendered, 2 bad input (the command's
        ``pcseg <job>: error: ...`` line is on stderr, the item's log), 130 interrupted.
    """
    from pcseg.errors import InputError
    from pcseg.pipeline.jobs import EXIT_BAD_INPUT, run_job

    prog = f"pcseg {request['job']}"
    try:
        # The batch stages the item's folder itself (items/.tmp-*), so the job writes into it.
        return run_job(request["job"], request["options"], request["out"],
                       staged=False).exit_status
    except InputError as exc:
        # The error line of the command, which the batch reads back as the item's error.
        sys.stderr.write(f"{prog}: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        return 130


def serve(run: Callable[[dict[str, Any]], int] = run_request) -> None:
    """Main loop of an item process: run the requested jobs one after another.

    Reads one JSON request per line on stdin, runs ``run(request)`` with stdout and stderr
    sent to the request's ``log`` file, and answers one JSON line (``rc``, ``error``,
    ``seconds``, ``clean``) on the file descriptor named by ``PCSEG_BATCH_REPLY_FD``. Exits
    at the end of stdin, and when its parent dies.

    Parameters
    ----------
    run : callable
        ``run(request) -> exit status``; default :func:`run_request`. An exception it
        raises fails the item (``clean`` false: the worker replaces the process).
    """
    import faulthandler
    import traceback

    die_with_parent()
    if os.getppid() != int(os.environ.get("PCSEG_BATCH_PARENT", os.getppid())):
        os._exit(1)
    threads = int(os.environ.get("PCSEG_BATCH_THREADS", "0") or 0)
    faulthandler.enable()
    logging.basicConfig(level=logging.INFO, format=LOG_FORMAT)
    reply = os.fdopen(int(os.environ["PCSEG_BATCH_REPLY_FD"]), "w", buffering=1)
    for line in sys.stdin.buffer:
        req = json.loads(line)
        t0 = time.perf_counter()
        log_fd = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        rc, error, clean = 1, None, True
        try:
            if threads:
                import cv2
                cv2.setNumThreads(threads)
            rc = run(req)
            rc = 0 if rc is None else int(rc)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except BaseException as exc:  # anything else: the item fails, the process restarts
            traceback.print_exc()
            rc, clean = 1, False
            error = f"{type(exc).__name__}: {exc}"[:500]
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in (*saved, log_fd):
                os.close(fd)
        reply.write(json.dumps({"rc": rc, "error": error, "clean": clean,
                                "seconds": time.perf_counter() - t0}) + "\n")


def _signal_name(num: int) -> str:
    try:
        return signal.Signals(num).name
    except ValueError:
        return f"signal {num}"


def _rss_mib(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return 0.0


class ItemProcess:
    """A supervised item process (see :func:`serve`).

    Parameters
    ----------
    threads : int or None
        Threads of the item's numeric libraries (OpenMP, BLAS, numba, OpenCV).
    command : sequence of str, optional
        The process's arguments after the Python interpreter; default
        :data:`ITEM_COMMAND`. Another command must serve the same protocol (the tests run
        one that fails on purpose).
    """

    def __init__(self, threads: int | None, command: Sequence[str] | None = None):
        self.threads = threads
        self.command = self.command_of(command)
        self.items = 0
        read_fd, write_fd = os.pipe()
        env = dict(os.environ, PCSEG_BATCH_REPLY_FD=str(write_fd),
                   PCSEG_BATCH_PARENT=str(os.getpid()), PCSEG_BATCH_THREADS=str(threads or 0))
        if threads:
            env.update({name: str(threads) for name in THREAD_ENV})
        # The item process must find pcseg (and its commands) wherever this process found it.
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            self.proc = subprocess.Popen(
                [sys.executable, *self.command],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                pass_fds=(write_fd,), env=env, start_new_session=True)
        finally:
            os.close(write_fd)
        self.reply_fd = read_fd
        self.buffer = b""

    @staticmethod
    def command_of(command: Sequence[str] | None) -> tuple[str, ...]:
        """The arguments after the interpreter that ``command`` stands for."""
        return tuple(command or ITEM_COMMAND)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self) -> None:
        if self.alive():
            self.proc.kill()
        self.proc.wait()
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        os.close(self.reply_fd)

    def run(self, request: dict[str, Any], timeout_s: float | None = None,
            memory_limit_mb: float | None = None) -> tuple[int, str | None, bool]:
        """Run one request.

        Parameters
        ----------
        request : dict
            See :func:`serve`.
        timeout_s, memory_limit_mb : float, optional
            Kill the process when the item runs longer or uses more resident memory.

        Returns
        -------
        rc : int
        error : str or None
            Why the item failed, when the process did not answer (killed, exited, over a
            limit) or the job raised.
        clean : bool
            False when the process must be replaced.
        """
        self.items += 1
        t0 = time.monotonic()
        try:
            self.proc.stdin.write((json.dumps(request) + "\n").encode())
            self.proc.stdin.flush()
        except OSError:
            pass  # died already: reported below
        reason = None
        while True:
            ready, _, _ = select.select([self.reply_fd], [], [], POLL_S)
            if ready:
                chunk = os.read(self.reply_fd, 65536)
                self.buffer += chunk
                if b"\n" in self.buffer:
                    line, self.buffer = self.buffer.split(b"\n", 1)
                    reply = json.loads(line)
                    return reply["rc"], reply.get("error"), reply.get("clean", True)
                if not chunk:
                    break
            if not self.alive():
                break
            if memory_limit_mb:
                rss = _rss_mib(self.proc.pid)
                if rss > memory_limit_mb:
                    reason = (f"out of memory: the item process used {rss:.0f} MiB, over the "
                              f"memory limit of {memory_limit_mb:g} MiB")
                    break
            if timeout_s and time.monotonic() - t0 > timeout_s:
                reason = f"timed out after {timeout_s:g} s"
                break
        if self.alive():
            self.proc.kill()
        rc = self.proc.wait()
        if reason is None:
            if rc < 0:
                reason = f"the item process was killed by {_signal_name(-rc)}"
                if -rc == signal.SIGKILL:
                    reason += " (out of memory? the kernel's OOM killer sends SIGKILL)"
            else:
                reason = f"the item process exited with status {rc} while labeling"
        return (rc if rc != 0 else 1), reason, False
