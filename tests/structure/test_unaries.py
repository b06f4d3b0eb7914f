"""pcseg.structure.unaries: the compiled structure unaries and Lab moments against their
numpy references, and the properties the label model relies on."""

from dataclasses import replace

import numpy as np
import pytest

from pcseg.compiled import use_backend
from pcseg.pipeline import frame_inputs
from pcseg.structure import FIRST_WALL, FLOOR, OTHER, StructureParams, fit_colors, prepare_structure
from pcseg.structure.unaries import (
    color_caps,
    combined_unaries,
    geometric_costs,
    lab_moments,
    structure_unaries,
)
from pcseg.structure.walls import Wall
from pcseg.synth import box_room


@pytest.fixture(scope="module")
def scene():
    """A noisy box room, its features and structure model, with walls added so that every
    case of the kernel runs: a second (two-sided) plane 0.4 m in front of the first wall,
    and a wall direction not seen in the frame."""
    room = box_room(width=160, height=120, depth_noise=0.01, seed=3)
    model, _ = prepare_structure(room.frame)
    _, features, _ = frame_inputs(room.frame)
    first = model.walls[0]
    proud = first.planes[0].copy()
    proud[3] -= 0.4
    walls = [Wall(first.name, first.direction, np.vstack([first.planes[0], proud]),
                  first.area_m2), *model.walls[1:],
             Wall("wall-9", np.array([1.0, 0.0, 0.0]))]
    return features, model, walls


def _both(fn):
    out = {}
    for name in ("numpy", "numba"):
        with use_backend(name):
            out[name] = fn()
    return out["numpy"], out["numba"]


@pytest.mark.parametrize("params", [StructureParams(), StructureParams(ceiling_max_tilt_deg=90.0,
                                                                       wall_back_margin_m=1e9)])
def test_geometric_costs_compiled_matches_reference(numba_backend, scene, params):
    features, model, walls = scene
    h, w = features.valid.shape

    def run():
        best = np.empty((h, w), np.int32)
        return geometric_costs(features, model.gravity, walls, params, best), best

    (ref, ref_best), (fast, fast_best) = _both(run)
    assert fast.shape == ref.shape == (h, w, FIRST_WALL + len(walls))
    assert fast.dtype == np.float32
    valid = features.valid
    assert (fast[~valid] == 0).all() and (fast_best[~valid] == -1).all()
    # float64 scalars against float32 arrays: a pixel right at a threshold may differ.
    close = np.isclose(fast, ref, rtol=1e-5, atol=1e-3).all(axis=2)
    assert close.mean() > 0.999
    assert (fast_best == ref_best).mean() > 0.999
    assert (ref_best[valid] == ref[valid].argmin(axis=1)).all()
    # The unseen wall costs absent_cost; the proud plane lowers its wall's cost somewhere.
    assert np.allclose(fast[valid][:, -1], params.absent_cost)
    alone = geometric_costs(features, model.gravity, model.walls, params)
    assert (fast[..., FIRST_WALL] <= alone[..., FIRST_WALL] + 1e-4).all()
    assert (fast[..., FIRST_WALL] < alone[..., FIRST_WALL] - 1.0).any()


def test_combined_unaries_compiled_matches_reference(numba_backend, scene):
    features, model, walls = scene
    params = replace(model.params, color_weight=1.5)
    geom = geometric_costs(features, model.gravity, model.walls, params)
    # Spread means and widths, so that the caps bite for some labels and not others.
    rng = np.random.default_rng(0)
    mean = model.color_mean + rng.normal(0, 8, model.color_mean.shape)
    std = model.color_std * rng.uniform(0.3, 1.5, model.color_std.shape)

    def run():
        best = np.empty(features.valid.shape, np.int32)
        return combined_unaries(features, geom, mean, std, params, best), best

    (ref, ref_best), (fast, fast_best) = _both(run)
    assert fast.dtype == np.float32 and fast.shape == ref.shape
    np.testing.assert_allclose(fast, ref, rtol=1e-5, atol=1e-3)
    assert np.array_equal(fast_best, ref_best)
    valid = features.valid
    assert (fast[~valid] == 0).all() and (fast_best[~valid] == -1).all()
    # The colour term adds at most color_weight * cap above the best label's colour cost.
    color = (fast - geom)[valid] / params.color_weight
    spread = color - color.min(axis=1, keepdims=True)
    assert (spread <= color_caps(params, geom.shape[2]) + 1e-3).all()
    assert spread[:, FLOOR].max() > params.floor_color_cap - 1e-3  # some floor caps bite


def test_structure_unaries_compiled_matches_reference(numba_backend, scene):
    """Geometry, colour and the skirting rule in one pass, against the reference (the
    geometry given or computed in the pass)."""
    features, model, walls = scene
    params = replace(model.params, skirting_m=0.3)  # a band wide enough to hold pixels
    k = FIRST_WALL + len(walls)
    rng = np.random.default_rng(4)
    mean = np.resize(model.color_mean, (k, 3)) + rng.normal(0, 8, (k, 3))
    std = np.resize(model.color_std, (k, 3)) * rng.uniform(0.3, 1.5, (k, 3))
    geom = geometric_costs(features, model.gravity, walls, params)

    def run(given):
        best = np.empty(features.valid.shape, np.int32)
        u = structure_unaries(features, model.gravity, walls, mean, std, params,
                              geom if given else None, best)
        return u, best

    (ref, ref_best), (fast, fast_best) = _both(lambda: run(True))
    _, (inline, inline_best) = _both(lambda: run(False))
    np.testing.assert_allclose(fast, ref, rtol=1e-5, atol=1e-3)
    assert (fast_best == ref_best).mean() > 0.999
    np.testing.assert_allclose(inline, fast, rtol=1e-5, atol=1e-3)
    assert (inline_best == fast_best).mean() > 0.999
    # The rule bites: some foot pixels cost less than without it, none more.
    plain = combined_unaries(features, geom, mean, std, params)
    valid = features.valid
    assert (fast[valid] <= plain[valid] + 1e-3).all()
    assert (fast[valid] < plain[valid] - 1e-3).any()
    # At the foot a wall pays no more for colour than "other" (a board of any colour),
    # also when the "other" Gaussian has taken the foot's colour (a dark board).
    height = model.gravity.height_m(features.points)
    foot = valid & (height < params.skirting_m) & (
        geom[..., FIRST_WALL:].min(axis=2) < params.other_cost)
    assert foot.sum() > 100
    mean[OTHER] = np.median(features.lab[foot], axis=0)
    std[OTHER] = 1.0
    plain = combined_unaries(features, geom, mean, std, params)
    for backend in ("numpy", "numba"):
        with use_backend(backend):
            u = structure_unaries(features, model.gravity, walls, mean, std, params, geom)
        color = (u - geom)[foot]
        assert (color[:, FIRST_WALL:] <= color[:, OTHER:OTHER + 1] + 1e-3).all()
    before = (plain - geom)[foot]
    assert (before[:, FIRST_WALL:] > before[:, OTHER:OTHER + 1] + 1e-3).any()  # it bites
    off = structure_unaries(features, model.gravity, walls, mean, std,
                            replace(params, skirting_m=0.0), geom)
    np.testing.assert_allclose(off, plain, rtol=1e-6, atol=1e-5)


@pytest.mark.usefixtures("backend")
def test_model_unaries_and_argmin(scene):
    features, model, _ = scene
    u, best = model.unaries_and_argmin(features)
    assert np.array_equal(model.unaries(features), u)
    valid = features.valid
    assert (best[~valid] == -1).all()
    assert (best[valid] == u[valid].argmin(axis=1)).all()
    assert set(np.unique(best[valid])) >= {FLOOR, FIRST_WALL}


def test_lab_moments_compiled_matches_reference(numba_backend):
    rng = np.random.default_rng(1)
    lab = rng.uniform(-50, 100, (40, 50, 3)).astype(np.float32)
    labels = rng.integers(-1, 7, (40, 50)).astype(np.int32)  # 5 and 6 out of range
    (c0, s0, q0), (c1, s1, q1) = _both(lambda: lab_moments(lab, labels, 5))
    assert np.array_equal(c0, c1) and c0.sum() == ((labels >= 0) & (labels < 5)).sum()
    np.testing.assert_allclose(s1, s0, rtol=1e-12)
    np.testing.assert_allclose(q1, q0, rtol=1e-12)
    k = 3
    np.testing.assert_allclose(s1[k], lab[labels == k].astype(np.float64).sum(axis=0), rtol=1e-12)


@pytest.mark.usefixtures("backend")
def test_fit_colors_statistics():
    rng = np.random.default_rng(2)
    lab = rng.normal(50, 10, (30, 40, 3)).astype(np.float32)
    labels = np.zeros((30, 40), np.int32)
    labels[:, 20:] = 3
    lab[:, 20:] += 30
    labels[0, :5] = 1           # 5 pixels: fewer than min_pixels
    labels[5, :] = -1
    prev_mean, prev_std = np.full((4, 3), 7.0), np.full((4, 3), 9.0)
    mean, std = fit_colors(lab, labels, 4, prev_mean, prev_std)
    for k in (0, 3):
        x = lab[labels == k].astype(np.float64)
        np.testing.assert_allclose(mean[k], x.mean(axis=0), rtol=1e-9)
        np.testing.assert_allclose(std[k], x.std(axis=0), rtol=1e-6)
    assert np.array_equal(mean[1], prev_mean[1]) and np.array_equal(std[1], prev_std[1])
    # "other" has no pixel: previous kept, then widened to all labeled pixels' spread.
    every = lab[labels >= 0].astype(np.float64)
    np.testing.assert_allclose(std[OTHER], np.maximum(prev_std[OTHER], every.std(axis=0)),
                               rtol=1e-6)
    mean2, std2 = fit_colors(lab, labels, 4)
    np.testing.assert_allclose(mean2[1], every.mean(axis=0), rtol=1e-9)
