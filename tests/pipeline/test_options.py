"""The declared options of ``pcseg label`` / ``pcseg sequence`` and what is built from them."""

import dataclasses

import pytest

from pcseg.errors import InputError
from pcseg.pipeline import options
from pcseg.pipeline.config import LabelConfig


def test_model_defaults_are_label_config_defaults():
    config = {f.name: f.default for f in dataclasses.fields(LabelConfig)}
    model = [o for o in options.OPTIONS if o.group == "model"]
    shared = [o for o in model if o.name in config]
    assert len(shared) == 14          # 12, and preset, unary_temperature
    for o in shared:
        assert o.default == config[o.name], o.name
    assert options.label_config(options.resolve("label", {"color": "c", "depth": "d"})) == \
        LabelConfig()


def test_one_option_per_name_and_command():
    for command in options.COMMANDS:
        names = [o.name for o in options.OPTIONS if command in o.commands]
        assert len(names) == len(set(names)), command
        assert list(options.options_of(command)) == names
    assert options.options_of("sequence")["input"].flag is None
    assert options.options_of("label")["depth_max"].flag == "--depth-max"


def test_choices_list_the_default_first():
    fmt = options.options_of("sequence")["format"]
    assert fmt.valid_choices()[:2] == ("auto", "tum")
    assert "auto" not in fmt.help_text().split("one of ")[1]
    assert options.options_of("label")["solver"].valid_choices() == ("icm", "expansion")
    assert options.options_of("label")["beta"].valid_choices() is None


def test_the_parsers_are_built_from_the_table():
    from pcseg.apps import label, sequence
    for command, module in (("label", label), ("sequence", sequence)):
        args = vars(module.build_parser().parse_args(
            ["--color", "c", "--depth", "d", "--out", "o"] if command == "label"
            else ["folder", "--out", "o"]))
        declared = options.options_of(command)
        assert set(args) == set(declared) | {"verbose", "quiet"}
        for name, o in declared.items():
            if name not in ("color", "depth", "input", "out"):
                assert args[name] == (False if o.type is bool else o.default), name


def test_resolve_fills_defaults_and_rejects_unknown_or_missing():
    o = options.resolve("sequence", {"input": "s", "segments": 7})
    assert o.segments == 7 and o.clique == "warped" and o.no_progress is False
    assert o.depth_scale is None and not hasattr(o, "out")
    with pytest.raises(InputError, match="unknown option 'colour' of pcseg label"):
        options.resolve("label", {"colour": "c"})
    with pytest.raises(InputError, match="needs color, depth"):
        options.resolve("label", {})
    with pytest.raises(InputError, match="unknown option 'out'"):
        options.resolve("label", {"color": "c", "depth": "d", "out": "o"})
