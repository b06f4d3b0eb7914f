"""Temporary facade during the layout move (replaced by the package's own exports)."""
from pcseg.batch.run import *  # noqa: F401,F403
from pcseg.batch import run as _impl


def __getattr__(name):
    return getattr(_impl, name)
