"""The Kinect-like corruption of synthetic frames (:class:`NoiseModel`).

:func:`pcseg.synth.render_frame` applies it: axial depth noise, holes (grazing incidence,
projector shadows, the far side of depth discontinuities, random dropouts and blobs),
the measurement range, millimetre quantisation, colour noise and blur.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NoiseModel:
    """Kinect-v1-like depth and colour corruption.

    Axial depth noise follows Nguyen, Izadi & Lovell (2012),
    ``sigma(z, theta) = a + b (z - z0)^2 + c / sqrt(z) * theta^2 / (pi/2 - theta)^2``
    (theta the incidence angle, clipped to 70 degrees in the last term).

    Attributes
    ----------
    sigma_a_m, sigma_b_per_m, sigma_z0_m, sigma_angle_m : float
        The coefficients a, b, z0, c above.
    max_incidence_deg : float
        Holes where the ray meets the surface more obliquely than this.
    projector_baseline_m : float
        Projector offset along camera +x; surface points the projector cannot see
        (its shadow, beside depth discontinuities) become holes. 0 disables.
    edge_jump : float
        A pixel whose 8-neighbour is closer by more than ``edge_jump * z`` (the far
        side of a depth discontinuity) becomes a hole.
    dropout_fraction : float
        Fraction of pixels dropped at random.
    dropout_blobs : float
        Mean number of small elliptic holes per frame.
    min_depth_m, max_depth_m : float
        Measurement range; outside it depth is 0.
    quantize_mm : bool
        Round depth to whole millimetres.
    color_sigma : float
        Standard deviation of the colour noise, in 8-bit levels.
    color_blur_px : float
        Standard deviation of a Gaussian blur of the colour image (lens softness, and
        anti-aliasing of the one-ray-per-pixel edges); 0 disables.
    """

    sigma_a_m: float = 0.0012
    sigma_b_per_m: float = 0.0019
    sigma_z0_m: float = 0.4
    sigma_angle_m: float = 0.0001
    max_incidence_deg: float = 78.0
    projector_baseline_m: float = 0.075
    edge_jump: float = 0.05
    dropout_fraction: float = 0.002
    dropout_blobs: float = 3.0
    min_depth_m: float = 0.4
    max_depth_m: float = 8.0
    quantize_mm: bool = True
    color_sigma: float = 2.0
    color_blur_px: float = 0.6

    def sigma_m(self, z_m: np.ndarray | float,
                incidence_rad: np.ndarray | float | None = None) -> np.ndarray:
        """Axial standard deviation of the depth noise.

        Parameters
        ----------
        z_m : (...) float
            Depths in metres.
        incidence_rad : (...) float, optional
            Incidence angles of the rays on the surface; without them, the angular term
            is left out.

        Returns
        -------
        (...) float64
            Standard deviation in metres.
        """
        z = np.asarray(z_m, dtype=np.float64)
        s = self.sigma_a_m + self.sigma_b_per_m * (z - self.sigma_z0_m) ** 2
        if incidence_rad is not None:
            th = np.minimum(np.asarray(incidence_rad, dtype=np.float64), math.radians(70))
            s = s + (self.sigma_angle_m / np.sqrt(np.maximum(z, 1e-3)) * th ** 2
                     / (math.pi / 2 - th) ** 2)
        return s
