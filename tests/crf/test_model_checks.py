"""Tests of pcseg.crf.model_checks: bounds on a model file, through models.load_model."""

import json

import pytest

from pcseg.crf import models
from pcseg.crf.model_checks import MAX_CLASSES, check_model_data
from pcseg.errors import InputError


def _class(i, **kw):
    c = {"id": i, "name": f"c{i}", "color_mean": [50.0, 0.0, 0.0], "color_std": [10.0] * 3,
         "normal_mean": [0.0, -1.0, 0.0], "normal_std": [0.2] * 3}
    c.update(kw)
    return c


def _model(classes):
    return {"format": models.MODEL_FORMAT, "version": models.MODEL_VERSION,
            "features": dict(models.FEATURES), "classes": classes}


def test_a_valid_file_loads(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_model([_class(0), _class(5)])))
    model = models.load_model(path)
    assert model.n_labels == 2 and model.ids == [0, 5]


@pytest.mark.parametrize("classes,message", [
    ([_class(i) for i in range(MAX_CLASSES + 1)], "declares 257 classes; expected at most 256"),
    ([_class(0, id=1.5)], "id 1.5; expected a whole number"),
    ([_class(0, id=True)], "id True"),
    ([_class(0, id="3")], "id '3'"),
    ([_class(0, id=-1)], "id -1"),
    ([_class(0, id=10 ** 6)], "id 1000000"),
    ([_class(0), _class(0)], "repeated class ids"),
    ([_class(0, color_std=[1e-300] * 3)], "color_std .*expected positive finite numbers"),
    ([_class(0, normal_std=[0.0, 1, 1])], "normal_std"),
    ([_class(0, color_std=[1e300] * 3)], "color_std"),
    ([_class(0, color_mean=[True, False, True])], "color_mean .*expected 3 numbers"),
    ([_class(0, normal_mean=[1e9, 0, 0])], "normal_mean"),
    ([_class(0, color_mean=[1, 2])], "color_mean"),
    ([_class(0, name=["x"])], "name"),
    (["not a class"], "class 0 is str"),
])
def test_out_of_bounds_files_are_one_input_error(tmp_path, classes, message):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_model(classes)))
    with pytest.raises(InputError, match=message):
        models.load_model(path)


def test_deeply_nested_json_is_one_input_error(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(InputError, match="not JSON"):
        models.load_model(path)
    path.write_text('{"classes": ' + "[" * 100000)
    with pytest.raises(InputError, match="not JSON"):
        models.load_model(path)


def test_not_a_model_is_left_to_the_loader():
    check_model_data([1, 2, 3])
    check_model_data({"classes": "x"})
    check_model_data({"classes": [{"id": 3}]})  # missing keys: the loader's message
