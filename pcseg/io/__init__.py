"""Temporary facade during the layout move."""
from pcseg.io.frames import *  # noqa: F401,F403
from pcseg.io import frames as _impl


def __getattr__(name):
    return getattr(_impl, name)
