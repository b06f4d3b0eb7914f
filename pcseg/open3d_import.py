"""Open3D without its plotly and dash imports until they are used.

``import open3d`` imports ``open3d.visualization.draw_plotly``, which imports plotly and
dash: about 0.3 s of every pcseg process's start-up (a third of Open3D's import) for three
functions pcseg never calls, ``get_plotly_fig``, ``draw_plotly`` and ``draw_plotly_server``.
:func:`defer_plotly` (``import pcseg`` calls it) puts a stand-in module in that module's
place before Open3D is imported. The three functions keep their names in
``open3d.visualization``; the first call of one imports the real module and calls it, and
so does reading any other attribute of the stand-in. A process that imported Open3D before
pcseg is left as it is.
"""

from __future__ import annotations

import importlib.util
import sys
import threading
import types
from pathlib import Path

#: The Open3D module whose import pulls in plotly and dash.
MODULE = "open3d.visualization.draw_plotly"
#: What ``open3d.visualization`` imports from it.
NAMES = ("get_plotly_fig", "draw_plotly", "draw_plotly_server")

_lock = threading.Lock()


class _Deferred(types.ModuleType):
    """Stands in for :data:`MODULE` until one of its attributes is used."""

    def __getattr__(self, name: str):
        if name.startswith("__"):  # the import system's probes (__path__, ...)
            raise AttributeError(name)
        return getattr(_real(), name)


def _real() -> types.ModuleType:
    """The real :data:`MODULE`, imported on first use."""
    with _lock:
        module = sys.modules.get(MODULE)
        if not isinstance(module, _Deferred):
            return module
        spec = module.__spec__
        real = importlib.util.module_from_spec(spec)
        sys.modules[MODULE] = real
        try:
            spec.loader.exec_module(real)
        except BaseException:
            sys.modules[MODULE] = module
            raise
        return real


def _forward(name: str):
    def call(*args, **kwargs):
        return getattr(_real(), name)(*args, **kwargs)
    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"Open3D's visualization.{name} (its module is imported on first call)."
    return call


def defer_plotly() -> bool:
    """Put the stand-in for :data:`MODULE` in place if Open3D is not imported yet.

    Returns
    -------
    bool
        Whether the stand-in is in place (False: Open3D already imported, not installed,
        or without that module).
    """
    if "open3d" in sys.modules or MODULE in sys.modules:
        return isinstance(sys.modules.get(MODULE), _Deferred)
    try:
        package = importlib.util.find_spec("open3d")
    except (ImportError, ValueError):
        return False
    if package is None or not package.submodule_search_locations:
        return False
    path = Path(list(package.submodule_search_locations)[0]) / "visualization" / "draw_plotly.py"
    if not path.is_file():
        return False
    stand_in = _Deferred(MODULE)
    stand_in.__spec__ = importlib.util.spec_from_file_location(MODULE, path)
    stand_in.__file__ = str(path)
    for name in NAMES:
        setattr(stand_in, name, _forward(name))
    sys.modules[MODULE] = stand_in
    return True
