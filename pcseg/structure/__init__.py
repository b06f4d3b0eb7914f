"""Temporary facade during the layout move (replaced by the package's own exports)."""
from pcseg.structure.model import *  # noqa: F401,F403
from pcseg.structure import model as _impl


def __getattr__(name):
    return getattr(_impl, name)
