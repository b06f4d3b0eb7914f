"""pcseg.structure.pictures: pictures flush with a wall found from colour, and the model's
use of them as evidence for "other" in the wall unaries."""

from dataclasses import replace

import numpy as np
import pytest

from pcseg import synth
from pcseg.cloud.gravity import estimate_gravity
from pcseg.errors import InputError
from pcseg.pipeline import LabelConfig, frame_inputs, label_frame
from pcseg.structure import FIRST_WALL, OTHER, StructureParams, structure_model
from pcseg.structure.pictures import picture_mask
from pcseg.structure.unaries import geometric_costs
from pcseg.structure.walls import find_walls


def _room(seed, n_pictures):
    sf = next(iter(synth.make_sequence(seed, 1, 320, 240, noise=True, n_pictures=n_pictures)))
    inputs = frame_inputs(sf.frame)
    features = inputs.features
    gravity = estimate_gravity(features)
    walls = find_walls(features, gravity, max_walls=4)
    labels = np.empty(features.valid.shape, np.int32)
    geometric_costs(features, gravity, walls, StructureParams(), labels)
    return sf, features, gravity, walls, labels, inputs


@pytest.fixture(scope="module")
def pictured():
    """A room with pictures on the wall in view (seed 104: two of them, about 4000 px that
    the geometry gives to the wall)."""
    return _room(104, 6)


def test_the_mask_finds_the_pictures_the_geometry_gives_to_the_wall(pictured):
    sf, features, gravity, walls, labels, _ = pictured
    mask = picture_mask(features, labels, walls, gravity.up)
    picture_on_wall = (sf.classes == synth.OTHER) & (labels >= FIRST_WALL)
    assert picture_on_wall.sum() > 2000
    # Most of the pictures found, little else: the mask's edges are the working grid's.
    assert (mask & picture_on_wall).sum() >= 0.9 * picture_on_wall.sum()
    assert (mask & ~picture_on_wall).sum() <= 0.05 * mask.sum()
    # Never a pixel the geometry does not give to a wall.
    assert not (mask & (labels < FIRST_WALL)).any()


@pytest.mark.parametrize("seed", [11, 21])
def test_no_picture_no_region(seed):
    """Skirting boards and the shadow a cabinet casts up a corner differ in colour from
    the wall but are neither compact, nor of another hue, nor textured."""
    _, features, gravity, walls, labels, _ = _room(seed, 0)
    assert not picture_mask(features, labels, walls, gravity.up).any()


def test_a_plain_wall_and_no_wall_give_nothing(pictured):
    _, features, gravity, walls, labels, _ = pictured
    assert not picture_mask(features, labels, [], gravity.up).any()
    # The same frame with the pictures' colours painted over with the wall's.
    lab = features.lab.copy()
    wall = labels >= FIRST_WALL
    lab[wall] = np.median(lab[wall], axis=0)
    plain = replace(features, lab=lab)
    assert not picture_mask(plain, labels, walls, gravity.up).any()


def test_the_model_raises_the_wall_cost_only_on_pictures(pictured):
    sf, features, gravity, walls, labels, _ = pictured
    off = structure_model(features, gravity, params=StructureParams(picture_cost=0.0))
    on = structure_model(features, gravity)
    g_off, g_on = off._cache["geom"][1], on._cache["geom"][1]
    changed = (g_on != g_off).any(axis=2)
    mask = picture_mask(features, labels, walls, gravity.up)
    assert changed.any() and not (changed & ~mask).any()
    rows, cols = np.nonzero(changed)
    np.testing.assert_allclose(g_on[rows, cols, FIRST_WALL:] - g_off[rows, cols, FIRST_WALL:],
                               StructureParams().picture_cost, rtol=1e-5)
    np.testing.assert_array_equal(g_on[rows, cols, :FIRST_WALL], g_off[rows, cols, :FIRST_WALL])


def test_pictures_are_labeled_other(pictured):
    sf, features, gravity, _, _, inputs = pictured
    picture = sf.classes == synth.OTHER
    shares = []
    for cost in (0.0, StructureParams().picture_cost):
        model = structure_model(inputs.features, gravity,
                                params=StructureParams(picture_cost=cost))
        result = label_frame(sf.frame, LabelConfig(), model=model, inputs=inputs)
        shares.append(np.mean(result.labels[picture] == OTHER))
    assert shares[1] > shares[0] + 0.05


def test_a_negative_picture_cost_is_refused():
    with pytest.raises(InputError, match="picture_cost"):
        StructureParams(picture_cost=-1.0)
