"""The inter-frame term of a sequence: camera motion, the previous labels warped into the
current frame as the reference of the inter-frame cliques, and the flicker that measures
temporal consistency.

Modules, in data-flow order: :mod:`~pcseg.temporal.motion` (camera motion from poses or
RGB-D odometry), :mod:`~pcseg.temporal.warping` (clique modes and label warping) and
:mod:`~pcseg.temporal.flicker`.
"""

from pcseg.temporal.flicker import flicker
from pcseg.temporal.motion import Motion, estimate_motion
from pcseg.temporal.warping import CLIQUE_MODES, previous_labels, warp_labels

__all__ = ["CLIQUE_MODES", "Motion", "estimate_motion", "flicker", "previous_labels",
           "warp_labels"]
