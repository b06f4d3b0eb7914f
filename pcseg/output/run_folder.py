"""One run per output folder: write into a temporary sibling of ``--out``, then swap it in.

A command never writes into its ``--out`` folder directly. :class:`RunFolder` creates a
hidden sibling, ``.<name>.pcseg-tmp-<pid>-<token>``, the command writes everything there
(summary.json last) and :meth:`RunFolder.commit` puts it in place: an earlier pcseg output
under ``--out`` is renamed aside to ``.<name>.pcseg-old-<pid>-<token>``, the new folder is
renamed in, and the old one is removed. So ``--out`` always holds one whole run: the
previous one, the new one or (for an instant of a killed swap) none, never a mix. SIGINT
and SIGTERM that arrive during the swap are held back until it is done (a SIGKILL cannot
be).

What is refused, before any work (:func:`check_out`, one line each, :class:`InputError`):
``--out`` that is a file or lies under one, whose parent cannot be written, that holds the
inputs or the current folder, or that is a non-empty folder which is not a pcseg output
(unless ``overwrite``, which replaces that folder as a whole).

A pcseg output is a folder whose summary.json starts with the ``"pcseg_output"`` key
(:func:`summary_head`; summaries of earlier pcseg versions are recognised by their keys).

A run killed with SIGKILL leaves the previous state under ``--out`` and its temporary
sibling beside it; the next run into the same ``--out`` removes such leftovers (of
processes no longer alive) and, if a swap was cut short between its two renames, first
puts the previous output back.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import secrets
import shutil
import signal
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from pcseg.atomic import fsync_dir
from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["OUTPUT_FORMAT", "STAGE_TAG", "OLD_TAG", "RunFolder", "check_out",
           "is_pcseg_output", "summary_head", "clean_leftovers", "staged_folder"]

#: Version of the output folder's layout, the value of summary.json's ``pcseg_output``.
OUTPUT_FORMAT = 1
#: Infix of the temporary sibling a run writes into.
STAGE_TAG = ".pcseg-tmp-"
#: Infix of an earlier output moved aside during the swap.
OLD_TAG = ".pcseg-old-"
#: Bytes of summary.json read to find the ``pcseg_output`` key (it is the first key).
_HEAD_BYTES = 4096
#: Largest summary.json of an earlier pcseg version parsed to recognise it.
_LEGACY_MAX_BYTES = 64 * 2 ** 20


def summary_head(status: str = "complete") -> dict[str, Any]:
    """The first keys of every summary.json: the pcseg output marker and the run's status.

    Parameters
    ----------
    status : {"complete", "interrupted"}

    Returns
    -------
    dict
        ``{"pcseg_output": OUTPUT_FORMAT, "status": status}``; put first in the summary
        so that :func:`is_pcseg_output` reads only the head of the file.
    """
    return {"pcseg_output": OUTPUT_FORMAT, "status": status}


def is_pcseg_output(folder: str | Path) -> bool:
    """Whether ``folder`` holds an output written by pcseg (``label`` or ``sequence``).

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    bool
        True when its summary.json starts with the ``pcseg_output`` key, or is the
        summary of an earlier pcseg version (a JSON object with ``outputs`` and
        ``energy``, or ``frames_labeled`` and ``frames``).
    """
    summary = Path(folder) / "summary.json"
    try:
        with open(summary, "rb") as fh:
            head = fh.read(_HEAD_BYTES)
            if b'"pcseg_output"' in head:
                return True
            if os.fstat(fh.fileno()).st_size > _LEGACY_MAX_BYTES:
                return False
            data = json.loads(head + fh.read())
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and ({"outputs", "energy"} <= data.keys()
                                       or {"frames_labeled", "frames"} <= data.keys())


def _within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _cwd() -> str:
    try:
        return os.getcwd()
    except OSError:  # the current folder was removed
        return ""


def _real(path: str | Path) -> Path:
    return Path(os.path.realpath(os.fspath(path)))


def check_out(out: str | Path, *, overwrite: bool = False,
              inputs: Iterable[str | Path | None] = ()) -> Path:
    """Check an output folder before any work; its real absolute path.

    Parameters
    ----------
    out : str or Path
        The ``--out`` folder (it need not exist).
    overwrite : bool
        Accept a non-empty folder that is not a pcseg output (it will be replaced).
    inputs : iterable of path or None
        Files and folders the run reads; none may lie inside ``out``, which the run
        replaces as a whole.

    Returns
    -------
    Path
        ``out`` with symbolic links resolved.

    Raises
    ------
    InputError
        When ``out`` is a file or under a file, its parent cannot be written, it holds an
        input or the current folder, or it is a non-empty folder that is not a pcseg output
        and ``overwrite`` is false.
    """
    if not os.fspath(out):
        raise InputError("--out is empty; expected a folder")
    shown = repr(os.fspath(out))
    path = _real(out)
    if path.parent == path:
        raise InputError(f"--out {shown} is the file system root; expected a folder for "
                         "this run's outputs")
    if path.exists() and not path.is_dir():
        raise InputError(f"--out {shown} is a file; expected a folder")
    ancestor = path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"--out {shown} is under {str(ancestor)!r}, which is a file; expected "
                         "a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"--out {shown}: cannot write into {str(ancestor)!r} (permission "
                         "denied or read-only file system)")
    for p in inputs:
        if p is not None and _within(_real(p), path):
            raise InputError(f"--out {shown} holds the input {os.fspath(p)!r}; the run "
                             "replaces its --out folder as a whole, so choose a folder outside "
                             "the inputs")
    for name, inside in (("the current folder", _cwd()),
                         ("your home folder", os.path.expanduser("~"))):
        if inside and _within(_real(inside), path):
            raise InputError(f"--out {shown} holds {name}; the run replaces its --out folder "
                             "as a whole, so choose a folder of its own")
    if path.is_dir() and not overwrite and not is_pcseg_output(path):
        try:
            entries = sorted(os.listdir(path))
        except OSError as exc:
            raise InputError(f"--out {shown} cannot be listed: {exc.strerror}") from None
        if entries:
            raise InputError(f"--out {shown} is a non-empty folder that is not a pcseg output "
                             f"({len(entries)} {'entry' if len(entries) == 1 else 'entries'}, e.g. "
                             f"{entries[0]!r}); choose another "
                             "folder or pass --overwrite to replace it as a whole")
    return path


def _owner_alive(name: str, tag: str) -> bool:
    """Whether the process that made leftover ``name`` (``...<tag><pid>-<token>``) runs."""
    try:
        pid = int(name.rsplit(tag, 1)[1].split("-", 1)[0])
    except (IndexError, ValueError):
        return False
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: alive, someone else's
        return True
    return True


def clean_leftovers(out: str | Path) -> None:
    """Remove what killed runs into ``out`` left beside it.

    Temporary siblings (``.<name>.pcseg-tmp-*``) and earlier outputs moved aside
    (``.<name>.pcseg-old-*``) of processes no longer alive are removed; when ``out`` is
    missing because a swap was killed between its two renames, the newest earlier
    output is renamed back first.

    Parameters
    ----------
    out : str or Path
        The output folder (absolute, as returned by :func:`check_out`).
    """
    out = Path(out)
    prefix_tmp, prefix_old = f".{out.name}{STAGE_TAG}", f".{out.name}{OLD_TAG}"
    try:
        entries = [e for e in os.scandir(out.parent)
                   if e.name.startswith((prefix_tmp, prefix_old))]
    except OSError:
        return
    olds = sorted((e for e in entries if e.name.startswith(prefix_old)
                   and not _owner_alive(e.name, OLD_TAG)),
                  key=lambda e: e.stat(follow_symlinks=False).st_mtime)
    if olds and not os.path.lexists(out):
        log.warning("%s: putting back the previous output left aside by a killed run", out)
        os.rename(olds.pop().path, out)
    for e in entries:
        tag = STAGE_TAG if e.name.startswith(prefix_tmp) else OLD_TAG
        if e.name.startswith(prefix_tmp) and _owner_alive(e.name, tag):
            continue
        if tag == OLD_TAG and all(e.path != o.path for o in olds):
            continue
        log.info("removing %s, left by a killed run", e.path)
        shutil.rmtree(e.path, ignore_errors=True)


class RunFolder:
    """The folder one run writes into, put in place of ``out`` when complete.

    Parameters
    ----------
    out : str or Path
        The ``--out`` folder; checked with :func:`check_out` (pass the inputs there
        first, before any work, for a check against them).
    overwrite : bool
        Replace a non-empty folder that is not a pcseg output.
    staged : bool
        False: write into ``out`` itself (the caller stages the folder, as ``pcseg
        batch`` does for its items); :meth:`commit` and :meth:`discard` do nothing.
    inputs : iterable of path or None
        What the run reads (see :func:`check_out`).

    Attributes
    ----------
    out : Path
        Where the output ends up.
    path : Path
        Where to write (the temporary sibling, or ``out`` when not staged); created by
        :meth:`open`.
    """

    def __init__(self, out: str | Path, overwrite: bool = False, staged: bool = True,
                 inputs: Iterable[str | Path | None] = ()) -> None:
        self.out = check_out(out, overwrite=overwrite, inputs=inputs) if staged else Path(out)
        self.overwrite = overwrite
        self.staged = staged
        token = f"{os.getpid()}-{secrets.token_hex(4)}"
        self.path = (self.out.parent / f".{self.out.name}{STAGE_TAG}{token}" if staged
                     else self.out)
        self._old = self.out.parent / f".{self.out.name}{OLD_TAG}{token}"
        self._open = False

    def open(self) -> Path:
        """Create the folder to write into (removing leftovers of killed runs first)."""
        if self.staged:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            clean_leftovers(self.out)
            self.path.mkdir()
        else:
            self.path.mkdir(parents=True, exist_ok=True)
        self._open = True
        return self.path

    def commit(self) -> Path:
        """Put the written folder in place of ``out``; an earlier output there is removed.

        Returns
        -------
        Path
            ``out``.

        Raises
        ------
        InputError
            When, since the check, something that is not a pcseg output appeared under
            ``out`` (and ``overwrite`` is false); the written folder is removed.
        KeyboardInterrupt, pcseg.errors.Interrupted
            For SIGINT / SIGTERM received during the swap: held back until the swap is
            done, then raised with the new output in place.
        """
        if not self.staged:
            return self.out
        with _signals_held():
            self._swap()
        return self.out

    def _swap(self) -> None:
        try:
            if os.path.lexists(self.out):
                if not self.overwrite and self.out.is_dir() and os.listdir(self.out) \
                        and not is_pcseg_output(self.out):
                    raise InputError(f"--out {str(self.out)!r} was filled by something else "
                                     "during the run; not replacing it (pass --overwrite)")
                os.rename(self.out, self._old)
            try:
                os.rename(self.path, self.out)
            except BaseException:
                if os.path.lexists(self._old) and not os.path.lexists(self.out):
                    os.rename(self._old, self.out)
                raise
        except BaseException:
            self.discard()
            raise
        fsync_dir(self.out.parent)
        if os.path.lexists(self._old):
            shutil.rmtree(self._old, ignore_errors=True)
        self._open = False

    def discard(self) -> None:
        """Remove the written folder; ``out`` keeps its previous state."""
        if self.staged and self._open:
            shutil.rmtree(self.path, ignore_errors=True)
            self._open = False


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back until the block is done, then deliver the first one.

    The swap and the removal of the earlier output are short; cut in the middle, they leave
    ``out`` missing (until the next run) or the earlier output's remains beside it. A signal
    that arrives meanwhile is raised as the block ends, so the command still stops with its
    exit status (130 / 143), with the new output in place. Signal handlers can only be set
    in the main thread; elsewhere the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    before = {s: signal.signal(s, lambda n, _frame: held.append(n)) for s in sigs}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
    if held:
        signal.raise_signal(held[0])


@contextlib.contextmanager
def staged_folder(out: str | Path, overwrite: bool = False,
                  staged: bool = True) -> Iterator[Path]:
    """Yield a folder to write into; put it in place of ``out`` if the block succeeds.

    On any exception (or interrupt) the written folder is removed and ``out`` keeps its
    previous state.

    Parameters
    ----------
    out : str or Path
    overwrite : bool
        See :class:`RunFolder`.
    staged : bool
        See :class:`RunFolder`.

    Yields
    ------
    Path
    """
    folder = RunFolder(out, overwrite, staged)
    path = folder.open()
    try:
        yield path
    except BaseException:
        folder.discard()
        raise
    folder.commit()
