"""pcseg: multi-scale CRF labeling of indoor RGB-D frames into labeled point clouds.

The method follows Hamedani & Harati (2014), "Multi Scale CRF Based RGB-D Image
Segmentation Using Inter Frames Potentials"; see ``DESIGN.md`` of the project for the
energy written out.
"""

from pcseg.errors import InputError

__all__ = ["InputError"]
__version__ = "0.1.0"
