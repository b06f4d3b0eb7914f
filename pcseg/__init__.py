"""pcseg: multi-scale CRF labeling of indoor RGB-D frames into labeled point clouds.

The method follows Hamedani & Harati (2014), "Multi Scale CRF Based RGB-D Image
Segmentation Using Inter Frames Potentials". The front door::

    import pcseg
    r = pcseg.label(color, depth_m, (fx, fy, cx, cy), labels="structure")
    r.labels, r.names, r.points, r.to_open3d(), r.save("out/frame")
    for r in pcseg.label_sequence("captures/kitchen", max_frames=50): ...

The stages, in data-flow order: :mod:`pcseg.io` (frames and dataset layouts),
:mod:`pcseg.cloud` (organized cloud, normals, gravity), :mod:`pcseg.crf` (features,
unaries, pairwise models, energy, pyramid, solvers), :mod:`pcseg.pipeline` (one frame, one
sequence), :mod:`pcseg.temporal` (motion and inter-frame cliques), :mod:`pcseg.structure`
(floor / ceiling / walls), :mod:`pcseg.output` (images, PLY, renders, a frame's files),
:mod:`pcseg.evaluation`, :mod:`pcseg.synth`, :mod:`pcseg.batch`; the commands are
:mod:`pcseg.apps`. ``docs/architecture.md`` draws the flow.
"""

from __future__ import annotations

import importlib

from pcseg.errors import InputError
from pcseg.open3d_import import defer_plotly

# Before anything imports Open3D: its plotly and dash imports wait until they are used.
defer_plotly()

__version__ = "0.1.0"

# Public name -> module that defines it. Imported on first use, so that `import pcseg`
# and `pcseg --help` stay fast (the pipeline pulls in Open3D and the compiled kernels).
_LAZY = {
    "label": "pcseg.api",
    "label_sequence": "pcseg.api",
    "LabelResult": "pcseg.api",
    "map": "pcseg.fusion",
    "Intrinsics": "pcseg.io",
    "Frame": "pcseg.io",
    "load_frame": "pcseg.io",
    "open_sequence": "pcseg.io",
    "LabelConfig": "pcseg.pipeline",
}

__all__ = ["InputError", "__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pcseg' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
