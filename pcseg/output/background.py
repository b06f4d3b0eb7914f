"""Writing files on a background thread, so that encoding is off a loop's critical path.

``pcseg sequence`` encodes one 16-bit label PNG per frame (about 1.5 ms at 640x480, and
the file written under a temporary name). :class:`BackgroundWriter` runs such writes on one thread,
in submission order, behind a bounded queue: the loop hands over the next write and goes
on labeling, and waits only when the writer is ``max_pending`` writes behind (so memory
stays bounded). OpenCV's encoder and file writes release the GIL, so the writing overlaps
the labeling. A failed write (a full disk) is raised in the caller at its next
:meth:`~BackgroundWriter.submit` or at :meth:`~BackgroundWriter.drain`.

With ``threaded=False`` (a process that may run on one CPU only) the writes are done in
:meth:`~BackgroundWriter.submit` itself: a second thread on the same CPU would overlap
nothing.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["BackgroundWriter"]

_STOP = object()


class BackgroundWriter:
    """Call write functions on one background thread, in order, at most ``max_pending`` queued.

    Parameters
    ----------
    max_pending : int
        Writes queued before :meth:`submit` waits.
    threaded : bool
        False: no thread, :meth:`submit` makes the call itself (its error raised there).

    Notes
    -----
    The arguments of a submitted call must not change afterwards (pass arrays the caller
    does not reuse).
    """

    def __init__(self, max_pending: int = 4, threaded: bool = True) -> None:
        if max_pending < 1:
            raise ValueError(f"max_pending is {max_pending}; expected >= 1")
        self._queue: queue.Queue = queue.Queue(maxsize=max_pending)
        self._error: BaseException | None = None
        self._closed = False
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="pcseg-writer",
                                            daemon=True)
            self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is _STOP:
                    return
                if self._error is None:  # after a failure, skip the rest
                    func, args, kwargs = item
                    func(*args, **kwargs)
            except BaseException as exc:  # re-raised in the caller's thread
                self._error = exc
            finally:
                self._queue.task_done()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def submit(self, func: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        """Queue ``func(*args, **kwargs)``; waits while ``max_pending`` writes are queued.

        Raises
        ------
        BaseException
            The error of an earlier write that failed.
        """
        self._raise()
        if self._closed or (self._thread is not None and not self._thread.is_alive()):
            raise RuntimeError("the background writer is closed")
        if self._thread is None:
            func(*args, **kwargs)
            return
        self._queue.put((func, args, kwargs))

    def drain(self) -> None:
        """Wait until every submitted write is done; raise the error of one that failed."""
        if self._thread is not None:
            self._queue.join()
        self._raise()

    def close(self) -> None:
        """Finish the queued writes and stop the thread; raise the error of one that failed."""
        self._closed = True
        if self._thread is not None and self._thread.is_alive():
            self._queue.put(_STOP)
            self._thread.join()
        self._raise()

    def __enter__(self) -> BackgroundWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
