"""LabelConfig and its presets (pcseg.pipeline.config)."""

import dataclasses

import numpy as np
import pytest

from pcseg.crf import models
from pcseg.errors import InputError
from pcseg.pipeline import LabelConfig
from pcseg.pipeline.config import DEFAULT_TEMPERATURE, PRESET_FIELDS, PRESETS
from pcseg.pipeline.frame import build_terms, frame_inputs


def test_presets_set_the_temperature_and_explicit_values_win():
    assert LabelConfig().preset == "default"
    assert LabelConfig().unary_temperature == DEFAULT_TEMPERATURE > 1
    assert LabelConfig.paper().unary_temperature == 1.0
    assert LabelConfig(preset="paper").unary_temperature == 1.0
    assert LabelConfig.paper(unary_temperature=3).unary_temperature == 3.0
    assert LabelConfig(unary_temperature=2.5, beta=4).unary_temperature == 2.5
    # Only the preset fields differ: the betas and everything the structure mode reads
    # are the same under both presets.
    paper, default = LabelConfig.paper().to_dict(), LabelConfig().to_dict()
    assert {k for k in paper if paper[k] != default[k]} == {"preset", *PRESET_FIELDS}
    assert (default["beta"], default["beta2"], default["beta3"], default["eps"]) == \
        (0.5, 1.0, 3.0, 0.05)


def test_with_preset_and_round_trip():
    cfg = LabelConfig.paper(beta=2.0, solver="expansion")
    moved = cfg.with_preset("default")
    assert (moved.preset, moved.unary_temperature, moved.beta, moved.solver) == \
        ("default", DEFAULT_TEMPERATURE, 2.0, "expansion")
    assert LabelConfig(**cfg.to_dict()) == cfg
    assert dataclasses.replace(cfg, beta=1.0).unary_temperature == 1.0


@pytest.mark.parametrize("kwargs, message", [
    ({"preset": "fast"}, "unknown preset 'fast'; valid choices: default, paper"),
    ({"unary_temperature": 0}, "unary_temperature is 0; expected a finite number > 0"),
    ({"unary_temperature": float("inf")}, "unary_temperature is inf"),
])
def test_bad_presets_and_temperatures(kwargs, message):
    with pytest.raises(InputError, match=message):
        LabelConfig(**kwargs)
    with pytest.raises(InputError, match="valid choices: default, paper"):
        LabelConfig().with_preset("fast")
    assert set(PRESETS) == {"default", "paper"}


def test_only_gaussian_unaries_are_tempered(nyu_small):
    cfg = LabelConfig()
    _, feats, _ = frame_inputs(nyu_small, cfg)
    model, _ = models.kmeans_init(feats.lab, feats.normals, feats.valid, 4)
    paper = build_terms(feats, model, cfg.with_preset("paper"))
    default = build_terms(feats, model, cfg)
    np.testing.assert_allclose(default.unary, paper.unary / DEFAULT_TEMPERATURE,
                               rtol=1e-5, atol=1e-5)
    assert np.array_equal(default.w_right, paper.w_right)
    assert np.array_equal(default.best, paper.best)

    class Plain:          # any other label model (structure, learned): not tempered
        n_labels, names, ids, supervised = 4, ["a"] * 4, [0, 1, 2, 3], True

        def unaries(self, features):
            return model.unaries(features)

    assert np.array_equal(build_terms(feats, Plain(), cfg).unary, paper.unary)


def test_structure_labels_are_the_same_under_both_presets(nyu_small):
    from pcseg.structure import label_structure
    paper, _ = label_structure(nyu_small, LabelConfig.paper(rounds=1))
    default, _ = label_structure(nyu_small, LabelConfig(rounds=1))
    assert np.array_equal(paper.labels, default.labels)
    assert paper.energy == pytest.approx(default.energy)


def test_the_preset_options_make_the_config():
    from pcseg.pipeline import options
    base = {"color": "c", "depth": "d"}
    assert options.label_config(options.resolve("label", base)) == LabelConfig()
    paper = options.label_config(options.resolve("label", {**base, "preset": "paper"}))
    assert paper == LabelConfig.paper()
    hot = options.resolve("sequence", {"input": "s", "preset": "paper", "unary_temperature": 5.0})
    assert options.label_config(hot).unary_temperature == 5.0
    assert options.options_of("label")["preset"].valid_choices() == ("default", "paper")
