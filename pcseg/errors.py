"""The one error type pcseg raises for bad input, and the exit statuses it maps to.

Every public function that takes user data validates it once and raises
:class:`InputError` with a message that names the input, what was observed and what was
expected. The commands turn it into a one-line message and :data:`EXIT_BAD_INPUT`. This
module imports only the standard library, so that commands that need none of the pipeline
(``pcseg synth``, ``pcseg --help``) start without loading it.
"""

from __future__ import annotations

import signal
from collections.abc import Iterable
from typing import TypeVar

T = TypeVar("T")

#: Everything was done and written.
EXIT_OK = 0
#: Done, but something was not: a picture could not be rendered, a batch item failed.
EXIT_FAILED = 1
#: Bad input or options (:class:`InputError`); nothing was written.
EXIT_BAD_INPUT = 2
#: Stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_SIGINT = 128 + signal.SIGINT
#: Stopped by SIGTERM (128 + SIGTERM).
EXIT_SIGTERM = 128 + signal.SIGTERM


class InputError(ValueError):
    """Bad user input: a missing or unreadable file, a wrong shape, an unknown option."""


class Interrupted(BaseException):
    """The run was asked to stop by a signal (SIGTERM; Ctrl-C stays KeyboardInterrupt).

    A BaseException, like :class:`KeyboardInterrupt`, so that no ``except Exception`` on
    the way swallows it: a job that catches it (to mark its output folder interrupted)
    re-raises it, and the command turns it into one line and :attr:`exit_status`.

    Parameters
    ----------
    signal_number : int
        The signal received (``signal.SIGTERM`` = 15); the command exits with 128 + it.
    message : str, optional
        Default: ``"stopped by SIGTERM"``.

    Attributes
    ----------
    signal_number : int
    """

    def __init__(self, signal_number: int = signal.SIGTERM, message: str | None = None) -> None:
        self.signal_number = int(signal_number)
        try:
            name = signal.Signals(self.signal_number).name
        except ValueError:
            name = f"signal {self.signal_number}"
        super().__init__(message or f"stopped by {name}")

    @property
    def exit_status(self) -> int:
        """128 + the signal number, as a shell reports a command the signal ended."""
        return 128 + self.signal_number


_received: list[int] = []


def raise_interrupted(signal_number: int, frame: object = None) -> None:
    """A signal handler raising :class:`Interrupted` (``signal.signal(SIGTERM, ...)``).

    The signal is also remembered (:func:`received_signal`): raised inside a C extension's
    initialisation it may come out as that module's ImportError instead.

    Parameters
    ----------
    signal_number : int
    frame : frame or None
        Unused (the signal module's handler signature).
    """
    _received.append(int(signal_number))
    raise Interrupted(signal_number)


def received_signal() -> int | None:
    """The last signal :func:`raise_interrupted` handled in this process, or None."""
    return _received[-1] if _received else None


def check_choice(name: str, value: T, choices: Iterable[object]) -> T:
    """Raise :class:`InputError` unless ``value`` is one of ``choices``.

    Parameters
    ----------
    name : str
        What the value is, as the user knows it (``"solver"``).
    value : object
        The value given.
    choices : iterable of str
        The valid values, listed in the message.
    """
    choices = list(choices)
    if value not in choices:
        raise InputError(f"unknown {name} {value!r}; valid choices: {', '.join(map(str, choices))}")
    return value
