"""Temporary facade during the layout move (replaced by the package's own exports)."""
from pcseg.synth.room import *  # noqa: F401,F403
from pcseg.synth import room as _impl


def __getattr__(name):
    return getattr(_impl, name)
