"""The exit statuses of pcseg's commands and jobs: done, done but a picture is missing, bad
input.

Bad input is :class:`pcseg.errors.InputError`; a command reports it in one line and exits
with :data:`EXIT_BAD_INPUT`. This module imports nothing, so that the commands that need
none of the pipeline (``pcseg synth``, ``pcseg --help``) start without loading it;
:mod:`pcseg.pipeline.jobs` re-exports the statuses with the jobs that return them.
"""

from __future__ import annotations

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT"]

#: Everything was done and written.
EXIT_OK = 0
#: Done, but something was not: a picture could not be rendered, a batch item failed.
EXIT_FAILED = 1
#: Bad input or options (:class:`pcseg.errors.InputError`); nothing was written.
EXIT_BAD_INPUT = 2
