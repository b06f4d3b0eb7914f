"""The one error type pcseg raises for bad input, and the exit statuses it maps to.

Every public function that takes user data validates it once and raises
:class:`InputError` with a message that names the input, what was observed and what was
expected. The commands turn it into a one-line message and :data:`EXIT_BAD_INPUT`. This
module imports only the standard library, so that commands that need none of the pipeline
(``pcseg synth``, ``pcseg --help``) start without loading it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar

T = TypeVar("T")

#: Everything was done and written.
EXIT_OK = 0
#: Done, but something was not: a picture could not be rendered, a batch item failed.
EXIT_FAILED = 1
#: Bad input or options (:class:`InputError`); nothing was written.
EXIT_BAD_INPUT = 2


class InputError(ValueError):
    """Bad user input: a missing or unreadable file, a wrong shape, an unknown option."""


class Interrupted(BaseException):
    """The run was stopped by a signal (SIGTERM, SIGINT) turned into an exception.

    A BaseException, like :class:`KeyboardInterrupt`, so that ``except Exception`` does not
    swallow it; jobs catch it to mark their output folder interrupted, then re-raise.

    Attributes
    ----------
    signal_number : int
        The signal (``signal.SIGTERM`` = 15); the command exits with 128 + it.
    """

    def __init__(self, signal_number: int, message: str | None = None) -> None:
        super().__init__(message or f"interrupted by signal {signal_number}")
        self.signal_number = signal_number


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
