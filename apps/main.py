"""``pcseg`` command: one subcommand per user job, each in its own module of ``pcseg.apps``.

SIGTERM is turned into :class:`pcseg.errors.Interrupted` first thing, and a Ctrl-C or
SIGTERM that arrives while a command's modules are still being imported (before the
command's own error handling, :func:`pcseg.apps.common.run`) ends quietly too: one line,
exit 130 or 143.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading

from pcseg.errors import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    EXIT_SIGINT,
    Interrupted,
    raise_interrupted,
)

COMMANDS = {
    "label": ("pcseg.apps.label", "label one RGB-D frame: labeled PLY, pictures, summary"),
    "sequence": ("pcseg.apps.sequence", "label a whole RGB-D sequence with inter-frame cliques"),
    "map": ("pcseg.apps.map", "fuse a labeled sequence into one labeled 3D map (mesh, plan)"),
    "train": ("pcseg.apps.train", "fit a class model (a forest, or Gaussians) from labeled frames"),
    "eval": ("pcseg.apps.eval", "score labelings against ground truth: CSV, markdown, chart"),
    "ablation": ("pcseg.apps.ablation", "reproduce Table I of the paper: seven CRF variants"),
    "synth": ("pcseg.apps.synth", "write a synthetic RGB-D sequence with exact ground truth"),
    "bench": ("pcseg.apps.bench", "every mode timed as a whole process, beside a baseline"),
    "batch": ("pcseg.apps.batch",
              "label a manifest of frames and sequences: resumable, local or Ray"),
}

USAGE = ("usage: pcseg COMMAND [options]   (pcseg COMMAND --help for each)\n"
         "       pcseg --version\n\ncommands:\n"
         + "\n".join(f"  {name:<10} {doc}" for name, (_, doc) in COMMANDS.items()))


def _dispatch(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return EXIT_OK if argv else EXIT_BAD_INPUT
    if argv[0] in ("-V", "--version"):
        from pcseg import __version__
        print(f"pcseg {__version__}")
        return EXIT_OK
    name = argv[0]
    if name not in COMMANDS:
        print(f"pcseg: unknown command {name!r}; valid commands: {', '.join(COMMANDS)}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    # Ctrl-C / SIGTERM wait until the command's modules are imported: raised inside a C
    # extension's initialisation they leave it half made (an odd exit status, an
    # "initialization failed"); delivered right after, they stop the command cleanly.
    stops = {signal.SIGINT, signal.SIGTERM}
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, stops)
        module = importlib.import_module(COMMANDS[name][0])
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
    return module.main(argv[1:])


def _ignore_late_signals() -> None:
    # The command's work is done and in place. The interpreter's teardown (Open3D's and
    # numba's exit handlers) takes a moment, and Python puts the default SIGTERM action back
    # for it, so a signal then killed a run that had completed (-15, nothing said).
    try:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        pass


def _redeliver_interrupts() -> None:
    # A signal's exception can be raised inside a finalizer (numba's llvmlite objects are
    # freed while kernels compile), where Python only prints it as "Exception ignored in
    # ... Traceback" and goes on. Deliver the signal again a moment later, from ordinary
    # code, so that it stops the command: one line and 130 / 143, no traceback. (Raised
    # from this hook itself it would be ignored and printed in turn.)
    default = sys.unraisablehook

    def hook(unraisable: sys.UnraisableHookArgs) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, (KeyboardInterrupt, Interrupted)):
            again = threading.Timer(0.05, signal.raise_signal,
                                    args=(getattr(exc, "signal_number", signal.SIGINT),))
            again.daemon = True
            again.start()
            return
        default(unraisable)

    sys.unraisablehook = hook


def main(argv: list[str] | None = None) -> int:
    """Run ``pcseg COMMAND ...``; returns the exit status."""
    as_program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if as_program:
        _redeliver_interrupts()
    try:
        signal.signal(signal.SIGTERM, raise_interrupted)
    except ValueError:  # not the main thread: leave signals to the caller
        pass
    prog = "pcseg" + (f" {argv[0]}" if argv and argv[0] in COMMANDS else "")
    try:
        status = _dispatch(argv)
        sys.stdout.flush()
        if as_program:  # not when called in-process (tests, other programs)
            _ignore_late_signals()
        return status
    except KeyboardInterrupt:  # during the imports, before the command's own handling
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except Interrupted as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return exc.exit_status
    except MemoryError:  # while importing: the command's own handling is not there yet
        print(f"{prog}: error: out of memory", file=sys.stderr)
        return EXIT_FAILED
    except ImportError as exc:  # a broken installation: one line, not a traceback
        from pcseg.apps.common import interrupted_status, interruption
        stop = interruption(exc)  # or a signal during a C extension's initialisation
        if stop is not None:
            return interrupted_status(prog, stop)
        print(f"{prog}: error: cannot import {exc.name or ''}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:
        # The reader of stdout went away (`pcseg --help | head -1`): not an error of ours.
        # Point stdout at /dev/null so the interpreter's final flush does not fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a command its pipe closed on


if __name__ == "__main__":
    sys.exit(main())
