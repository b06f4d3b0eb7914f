"""Plane fits of a map's structure surfaces (:mod:`pcseg.fusion.quality`)."""

import numpy as np

from pcseg.fusion.quality import plane_fits


def _room_corner(foot_m=0.06, seed=0):
    """A floor (z = 0) and a vertical wall (x = 1) whose foot rounds into the floor, as
    marching cubes leaves a TSDF's corner: the last ``foot_m`` of the wall bow out."""
    rng = np.random.default_rng(seed)
    fy, fx = rng.uniform(0, 1, (2, 4000))
    floor = np.stack([fx * 0.95, fy, np.zeros_like(fx)], axis=1)
    wy, wz = rng.uniform(0, 1, 4000), rng.uniform(0, 1.0, 4000)
    # A quarter circle of radius foot_m joining the wall to the floor.
    bow = np.where(wz < foot_m, foot_m - np.sqrt(np.maximum(0, foot_m ** 2 - (foot_m - wz) ** 2)),
                   0.0)
    wall = np.stack([1.0 - bow, wy, wz], axis=1)
    points = np.concatenate([floor, wall]) + rng.normal(0, 0.002, (8000, 3))
    labels = np.repeat([0, 1], 4000)
    return points, labels, ["floor", "wall-1"]


def test_a_rounded_wall_foot_tilts_the_fit_unless_the_junction_is_left_out():
    points, labels, names = _room_corner()
    # The bow lies within the 3 cm inlier band where it leaves the wall: it pulls the fit.
    tilted = plane_fits(points, labels, names)["wall-1"]
    fair = plane_fits(points, labels, names, junction_m=0.06)["wall-1"]
    assert tilted["tilt_from_vertical_deg"] > 0.1
    assert fair["tilt_from_vertical_deg"] < 0.03
    assert fair["vertices"] == tilted["vertices"] == 4000 > fair["fit_vertices"]
    floor = plane_fits(points, labels, names, junction_m=0.06)["floor"]
    assert floor["fit_vertices"] == 4000 and abs(floor["height_m"]) < 0.002
