"""Pieces every pcseg command shares: parsers, logging set-up and the error exit.

The options of ``pcseg label`` and ``pcseg sequence`` are declared once, in
:data:`pcseg.pipeline.options.OPTIONS`; :func:`command_parser` builds those two commands'
parsers from that table, and :func:`add_declared` adds declared options to the parsers of
the other commands (``train``, ``eval``, ``ablation``). The exit statuses are the library's
(:mod:`pcseg.errors`). The library is imported only where it is needed, so that a
command's ``--help`` stays quick.

Every failure that reaches a command ends in ONE line on stderr and an exit status
(:func:`run`): bad input (:class:`~pcseg.errors.InputError`, a bad command line) 2;
Ctrl-C 130; SIGTERM (turned into :class:`~pcseg.errors.Interrupted` by
:func:`install_signal_handlers`) 143; anything else, including running out of memory or a
disk that fills up, 1, with the traceback at ``-vv``.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pcseg.errors import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_SIGINT,
    InputError,
    Interrupted,
    raise_interrupted,
    received_signal,
)

if TYPE_CHECKING:
    from pcseg.pipeline.options import Option

__all__ = ["Formatter", "Parser", "parser", "command_parser", "add_declared", "job_options",
           "add_logging_args", "setup_logging", "install_signal_handlers", "check_out_writable",
           "interruption", "interrupted_status", "run"]

LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows defaults and keeps the examples' line breaks.

    No "(default: None)": an option without a value by default either needs none or says in
    its help what happens without it; nor "(default: False)" after a plain flag.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or (action.const is True and action.default is False):
            return action.help
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (not the whole usage) and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def parser(prog: str, description: str, examples: str) -> argparse.ArgumentParser:
    """An argument parser with pcseg's help layout: defaults shown, examples at the end."""
    return Parser(prog=prog, description=description, epilog="examples:\n" + examples,
                  formatter_class=Formatter)


def _add_option(p: argparse.ArgumentParser | argparse._ArgumentGroup,
                option: Option) -> None:
    """One declared option as an argparse argument."""
    help_text = option.help_text()
    if option.positional:
        p.add_argument(option.name, help=help_text)
    elif option.type is bool:
        p.add_argument(option.flag, action="store_true", help=help_text)
    else:
        kwargs: dict[str, Any] = {"default": option.default, "help": help_text}
        if option.type is not str:
            kwargs["type"] = option.type
        if option.required:
            kwargs["required"] = True
        if option.metavar:
            kwargs["metavar"] = option.metavar
        p.add_argument(option.flag, **kwargs)


def _add_options(p: argparse.ArgumentParser, options: list[Option]) -> None:
    """``options`` in order, each in its --help section (created on first use)."""
    groups: dict[str | None, Any] = {None: p}
    for option in options:
        if option.group not in groups:
            groups[option.group] = p.add_argument_group(option.group)
        _add_option(groups[option.group], option)


def command_parser(command: str, description: str, examples: str) -> argparse.ArgumentParser:
    """The parser of ``pcseg label`` or ``pcseg sequence``, from the declared options.

    Parameters
    ----------
    command : {"label", "sequence"}
    description, examples : str
        The --help text before and after the options.

    Returns
    -------
    argparse.ArgumentParser
        Its namespace holds one attribute per option (the option's name), plus
        ``verbose`` and ``quiet``.
    """
    from pcseg.pipeline import options as table
    p = parser(f"pcseg {command}", description, examples)
    _add_options(p, list(table.options_of(command).values()))
    add_logging_args(p)
    return p


def add_declared(p: argparse.ArgumentParser | argparse._ArgumentGroup, command: str,
                 names: Sequence[str] | None = None, group: str | None = None) -> None:
    """Declared options of ``command`` as arguments of ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the arguments go (a section of the caller's ``--help``).
    command : {"label", "sequence"}
        Whose declaration (:func:`pcseg.pipeline.options.options_of`) is used.
    names : sequence of str, optional
        The options, by name, in this order.
    group : str, optional
        Without ``names``: every option of this ``--help`` section of ``command``
        (``"model"``), in declared order.
    """
    from pcseg.pipeline import options as table
    declared = table.options_of(command)
    chosen = ([declared[n] for n in names] if names is not None
              else [o for o in declared.values() if o.group == group])
    for option in chosen:
        _add_option(p, option)


def job_options(args: argparse.Namespace) -> dict[str, Any]:
    """The job's options of a parsed command line (without ``out`` and the logging ones)."""
    return {k: v for k, v in vars(args).items() if k not in ("out", "verbose", "quiet")}


def add_logging_args(p: argparse.ArgumentParser) -> None:
    """``-v`` / ``--verbose`` (repeatable) and ``-q`` / ``--quiet``."""
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")


def setup_logging(args: argparse.Namespace) -> None:
    """Log to stderr at the level of ``args.verbose`` / ``args.quiet`` (default INFO)."""
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format=LOG_FORMAT)


def install_signal_handlers() -> None:
    """SIGTERM raises :class:`~pcseg.errors.Interrupted` (as Ctrl-C raises
    KeyboardInterrupt), so that a job can mark its output and the command exits 143 with
    one line instead of dying silently. Only from the main thread (Python's rule)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, raise_interrupted)


def check_out_writable(out: str | Path, folder: bool = True) -> None:
    """Refuse, before any work, an output that cannot be written.

    The nearest existing ancestor of ``out`` must be a folder in which a file can be
    created (a probe file is made and removed: this catches read-only file systems and
    permissions, which ``os.access`` misses for root), and its file system must have
    free space.

    Parameters
    ----------
    out : str or Path
    folder : bool
        ``out`` is an output folder (an existing file there is refused); False: an output
        file (``pcseg train``'s model), which may exist and is replaced.

    Raises
    ------
    InputError
        Naming the path and why.
    """
    out = Path(out)
    if str(out) == "":
        raise InputError("--out is empty; expected an output folder")
    probe = out if folder else out.parent
    while not probe.exists() and not probe.is_symlink() and probe.parent != probe:
        probe = probe.parent
    if not probe.exists():  # a dangling symlink on the way
        raise InputError(f"--out {str(out)!r}: {str(probe)!r} is a broken symbolic link")
    if not probe.is_dir():
        what = "is" if probe == out else f"is under {str(probe)!r}, which is"
        raise InputError(f"--out {str(out)!r} {what} an existing file; expected a folder")
    try:
        fd, name = tempfile.mkstemp(prefix=".pcseg-probe-", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(f"--out {str(out)!r}: cannot write in {str(probe)!r} "
                         f"({exc.strerror or exc})") from None
    try:
        st = os.statvfs(probe)
    except OSError:
        return
    if st.f_bavail * st.f_frsize < 2 ** 20:
        raise InputError(f"--out {str(out)!r}: no free space on the file system of "
                         f"{str(probe)!r}")


def interruption(exc: BaseException) -> BaseException | None:
    """The KeyboardInterrupt or :class:`~pcseg.errors.Interrupted` behind ``exc``, if any.

    A signal that arrives while a C extension initialises comes out as that module's
    ImportError ("initialization failed"), with the interruption as its cause or context.
    """
    seen = set()
    first = exc
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (KeyboardInterrupt, Interrupted)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    if isinstance(first, ImportError) and received_signal() is not None:
        return Interrupted(received_signal())  # the extension dropped the chain
    return None


def interrupted_status(prog: str, exc: BaseException) -> int:
    """Print the one line of an interruption; its exit status (130 or 128 + signal)."""
    if isinstance(exc, Interrupted):
        print(f"{prog}: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_status
    print(f"{prog}: interrupted", file=sys.stderr)
    return EXIT_SIGINT


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


#: Commands whose ``--out`` is a file, not a folder.
FILE_OUTPUTS = ("pcseg train",)


def run(prog: str, func: Callable[[Any], int], args: Any) -> int:
    """Call ``func(args)``; its exit status. Every failure becomes one line on stderr.

    - bad input (:class:`~pcseg.errors.InputError`, an ``--out`` that cannot be written,
      checked first by :func:`check_out_writable`): :data:`pcseg.errors.EXIT_BAD_INPUT`;
    - Ctrl-C: 130 (128 + SIGINT); SIGTERM (:class:`~pcseg.errors.Interrupted`): 143;
    - anything else (a full disk, out of memory, a bug): :data:`pcseg.errors.EXIT_FAILED`,
      with the traceback at ``-vv``.
    """
    verbose = getattr(args, "verbose", 0) or 0
    install_signal_handlers()
    helper = None
    try:
        out = getattr(args, "out", None)
        if isinstance(out, (str, Path)):
            check_out_writable(out, folder=prog not in FILE_OUTPUTS)
        helper = _start_helper(prog, args)
        return func(args)
    except InputError as exc:
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except Interrupted as exc:
        print(f"{prog}: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_status
    except BrokenPipeError:
        raise  # pcseg.apps.main's: the reader of stdout went away
    except MemoryError:
        if verbose > 1:
            traceback.print_exc()
        print(f"{prog}: error: out of memory (try a smaller image, --max-pixels, fewer "
              "--segments or --levels)", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:  # a full or read-only disk while writing, a vanished file
        if verbose > 1:
            traceback.print_exc()
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:
        stop = interruption(exc)
        if stop is not None:
            return interrupted_status(prog, stop)
        if verbose > 1:
            traceback.print_exc()
        hint = "" if verbose > 1 else " (run with -vv for the traceback)"
        print(f"{prog}: internal error: {type(exc).__name__}: {_one_line(exc)}{hint}",
              file=sys.stderr)
        return EXIT_FAILED
    finally:
        if helper is not None:
            from pcseg import precompile
            precompile.stop(helper)


#: The commands that label frames, and so compile kernels (see :mod:`pcseg.precompile`).
LABELING = ("pcseg label", "pcseg sequence", "pcseg map")


def precompile_key(prog: str, args: Any) -> str:
    """The command as :mod:`pcseg.precompile` lists its kernels: ``"sequence structure
    icm"`` (the command, its label mode and solver)."""
    return " ".join([prog.split()[-1], str(getattr(args, "labels", "")),
                     str(getattr(args, "solver", ""))])


def _start_helper(prog: str, args: Any) -> Any:
    """A first run's helper compiling the command's kernels ahead, or None."""
    if prog not in LABELING:
        return None
    from pcseg import precompile
    return precompile.start(precompile_key(prog, args))
