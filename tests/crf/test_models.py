import json

import numpy as np
import pytest

from pcseg.crf import models
from pcseg.errors import InputError


def two_class_image():
    lab = np.zeros((10, 10, 3), np.float32)
    normals = np.zeros((10, 10, 3), np.float32)
    lab[:, :5] = (30, 5, 5)
    lab[:, 5:] = (80, -5, 20)
    normals[:, :5] = (0, -1, 0)
    normals[:, 5:] = (0, 0, -1)
    rng = np.random.default_rng(0)
    lab += rng.normal(0, 1.0, lab.shape).astype(np.float32)
    return lab, normals, np.ones((10, 10), bool)


def test_kmeans_finds_the_two_halves_and_unary_prefers_them():
    lab, normals, valid = two_class_image()
    model, labels = models.kmeans_init(lab, normals, valid, 2, seed=1)
    left, right = labels[:, :5], labels[:, 5:]
    assert len(np.unique(left)) == 1 and len(np.unique(right)) == 1
    assert left[0, 0] != right[0, 0]
    u = models.unaries(model, lab, normals, valid)
    assert (u.argmin(axis=2) == labels).all()


def test_gaussian_cost_formula():
    x = np.array([[[1.0, 2.0]]], np.float32)
    mean = np.array([[0.0, 0.0]])
    std = np.array([[1.0, 2.0]])
    expect = (np.log(np.sqrt(2 * np.pi) * 1.0) + 0.5) + (np.log(np.sqrt(2 * np.pi) * 2.0) + 4 / 8)
    assert models.gaussian_cost(x, mean, std)[0, 0, 0] == pytest.approx(expect, rel=1e-6)


def test_model_file_round_trip(tmp_path):
    lab, normals, valid = two_class_image()
    model, labels = models.kmeans_init(lab, normals, valid, 2)
    path = tmp_path / "m.json"
    models.save_model(path, model)
    back = models.load_model(path)
    assert back.supervised
    np.testing.assert_allclose(back.color_mean, model.color_mean)
    np.testing.assert_allclose(back.normal_std, model.normal_std)
    assert back.names == model.names


@pytest.mark.parametrize("edit,message", [
    (lambda d: d.update(version=99), "version 99"),
    (lambda d: d.update(format="other"), "not a pcseg class model"),
    (lambda d: d["classes"][0].update(color_mean=[1, 2]), "color_mean"),
    (lambda d: d.update(classes=[]), "no classes"),
    (lambda d: d.update(features={"color": "rgb"}), "features"),
    (lambda d: d["classes"][1].update(normal_std=[0, 1, 1]), "positive"),
])
def test_bad_model_files(tmp_path, edit, message):
    lab, normals, valid = two_class_image()
    model, _ = models.kmeans_init(lab, normals, valid, 2)
    data = model.to_json()
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=message):
        models.load_model(path)


def test_model_with_wrong_number_of_classes(tmp_path):
    lab, normals, valid = two_class_image()
    model, _ = models.kmeans_init(lab, normals, valid, 2)
    models.save_model(tmp_path / "m.json", model)
    with pytest.raises(InputError, match="2 classes but 5"):
        models.load_model(tmp_path / "m.json", n_labels=5)


def test_unaries_equal_the_gaussian_costs(backend):
    rng = np.random.default_rng(1)
    lab = rng.normal(50, 20, (30, 40, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (30, 40, 3)).astype(np.float32)
    valid = rng.random((30, 40)) > 0.2
    labels = np.where(valid, rng.integers(0, 4, (30, 40)), -1)
    model = models.fit(lab, normals, labels, 4)
    fast = models.unaries(model, lab, normals, valid)
    ref = models.gaussian_cost(lab, model.color_mean, model.color_std) + \
        models.gaussian_cost(normals, model.normal_mean, model.normal_std)
    ref[~valid] = 0
    np.testing.assert_allclose(fast, ref, rtol=1e-5, atol=1e-4)


def test_fit_fast_and_reference_agree(numba_backend):
    from pcseg.compiled import use_backend
    rng = np.random.default_rng(8)
    lab = rng.normal(50, 20, (30, 40, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (30, 40, 3)).astype(np.float32)
    labels = rng.integers(-1, 4, (30, 40)).astype(np.int32)
    fast = models.fit(lab, normals, labels, 5)
    with use_backend("numpy"):
        ref = models.fit(lab, normals, labels, 5)
    for name in ("color_mean", "color_std", "normal_mean", "normal_std"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-5)


def test_temperature_divides_the_unaries_and_keeps_their_argmin(backend):
    rng = np.random.default_rng(3)
    lab = rng.normal(50, 20, (20, 30, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (20, 30, 3)).astype(np.float32)
    valid = rng.random((20, 30)) > 0.2
    model = models.fit(lab, normals, np.where(valid, rng.integers(0, 3, (20, 30)), -1), 3)
    plain = models.unaries(model, lab, normals, valid)
    best1, best16 = np.empty((20, 30), np.int32), np.empty((20, 30), np.int32)
    models.unaries(model, lab, normals, valid, best1)
    tempered = models.unaries(model, lab, normals, valid, best16, temperature=16.0)
    np.testing.assert_allclose(tempered, plain / 16.0, rtol=1e-5, atol=1e-5)
    assert (best16 == best1).all() and (best16[~valid] == -1).all()
    # Temperature 1 is the plain negative log-likelihood, bit for bit (the paper preset).
    assert np.array_equal(models.unaries(model, lab, normals, valid, temperature=1.0), plain)
    for bad in (0.0, -2.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="unary temperature is"):
            models.unaries(model, lab, normals, valid, temperature=bad)


def test_kmeans_start_holds_no_stacked_copy_of_the_features():
    import tracemalloc

    rng = np.random.default_rng(3)
    h, w = 600, 800
    lab = rng.normal(50, 20, (h, w, 3)).astype(np.float32)
    normals = rng.normal(0, 1, (h, w, 3)).astype(np.float32)
    valid = rng.random((h, w)) > 0.2
    models.kmeans_init(lab, normals, valid, 4)  # compiled kernels, caches: not counted
    tracemalloc.start()
    try:
        model, labels = models.kmeans_init(lab, normals, valid, 4)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # An (N, 6) float64 stack of the features alone is 48 bytes a valid pixel.
    assert peak / valid.sum() < 30, peak / valid.sum()
    assert (labels[valid] >= 0).all() and (labels[~valid] == -1).all()
    # The pooled moments behind the standardisation are the plain mean and deviation.
    n, mean, std = models._pooled_moments(lab, normals, valid)
    x = np.concatenate([lab[valid], normals[valid]], axis=1).astype(np.float64)
    assert n == valid.sum()
    np.testing.assert_allclose(mean, x.mean(axis=0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(std, x.std(axis=0), rtol=1e-9)
