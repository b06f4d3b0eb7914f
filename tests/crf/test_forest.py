"""Forest class models (pcseg.crf.forest): our traversal against scikit-learn, safe files."""

import io
import json
import zipfile

import numpy as np
import pytest
from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

from pcseg.crf import forest, models
from pcseg.crf.features.geometry import FEATURE_SETS, GEOMETRY_FEATURES, STRUCTURE_FEATURES
from pcseg.errors import InputError
from pcseg.evaluation.training import forest_from_sklearn

F = len(GEOMETRY_FEATURES)


def fitted(kind=RandomForestClassifier, cols=None, seed=0, n=1500):
    """A small forest on random features where classes depend on a few of them."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, F)).astype(np.float32)
    y = np.where(x[:, 7] > 0.3, 5, np.where(x[:, 8] > 0, 12, 3))
    y[x[:, 0] > 1.2] = 7
    cols = list(range(F)) if cols is None else cols
    sk = kind(n_estimators=7, max_depth=8, min_samples_leaf=3, random_state=seed).fit(x[:, cols], y)
    names = {3: "ceiling", 5: "floor", 7: "objects", 12: "wall"}
    m = forest_from_sklearn(sk, [names[c] for c in sk.classes_], list(sk.classes_), {},
                            tuple(GEOMETRY_FEATURES[c] for c in cols))
    return sk, m, rng.normal(size=(12, 15, F)).astype(np.float32), cols


@pytest.mark.parametrize("kind", [RandomForestClassifier, ExtraTreesClassifier])
def test_probabilities_equal_sklearn(backend, kind):
    sk, m, x, cols = fitted(kind)
    valid = np.ones(x.shape[:2], bool)
    valid[0, :4] = False
    p = forest.forest_probabilities(m, x, valid)
    want = sk.predict_proba(x.reshape(-1, F)[:, cols]).reshape(p.shape)
    assert np.allclose(p[valid], want[valid], atol=1e-6)
    assert (p[~valid] == 0).all()
    assert np.allclose(p[valid].sum(axis=1), 1.0, atol=1e-5)


def test_a_feature_subset_indexes_the_full_feature_vector(backend):
    sk, m, x, cols = fitted(cols=[7, 8, 0])
    p = forest.forest_probabilities(m, x, np.ones(x.shape[:2], bool))
    want = sk.predict_proba(x.reshape(-1, F)[:, cols]).reshape(p.shape)
    assert np.allclose(p, want, atol=1e-6)
    assert set(m.feature[m.children_left >= 0]) <= {0, 7, 8}


def test_unaries_are_clipped_negative_log_probabilities(monkeypatch):
    _, m, x, _ = fitted()

    class Feats:
        valid = np.ones(x.shape[:2], bool)
    monkeypatch.setattr(m, "pixel_features", lambda features: x)
    u = m.unaries(Feats())
    p = m.probabilities(Feats())
    assert u.shape == (12, 15, m.n_labels) and u.dtype == np.float32
    assert np.allclose(u, -np.log(np.maximum(p, 1e-3)), atol=1e-5)
    assert u.max() <= -np.log(1e-3) + 1e-4 and m.refit(None, None) is m


def test_file_round_trip_without_pickle(tmp_path, backend):
    _, m, x, _ = fitted()
    m.extra = {"label_kind": "nyu13"}
    path = tmp_path / "m.npz"
    forest.save_forest(path, m)
    assert forest.is_forest_file(path)
    with np.load(path, allow_pickle=False) as npz:      # plain arrays only
        assert json.loads(str(npz["meta"]))["format"] == forest.FOREST_FORMAT
    back = forest.load_label_model(path)
    assert isinstance(back, forest.ForestModel)
    assert back.ids == m.ids and back.names == m.names and back.extra["label_kind"] == "nyu13"
    valid = np.ones(x.shape[:2], bool)
    assert np.array_equal(forest.forest_probabilities(back, x, valid),
                          forest.forest_probabilities(m, x, valid))


def test_gaussian_json_files_still_load(tmp_path):
    g = models.ClassModel(np.zeros((2, 3)), np.ones((2, 3)), np.zeros((2, 3)), np.ones((2, 3)),
                          ["a", "b"], [1, 3], supervised=True)
    models.save_model(tmp_path / "g.json", g)
    back = forest.load_label_model(tmp_path / "g.json")
    assert isinstance(back, models.ClassModel) and back.ids == [1, 3]


def arrays_of(m):
    return {k: getattr(m, k).copy() for k in ("tree_nodes", "children_left", "children_right",
                                               "feature", "threshold", "value")}


def write_npz(path, meta, arrays):
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    path.write_bytes(buf.getvalue())
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda a, meta: a["value"].__setitem__((0, 0), np.nan), "non-finite"),
    (lambda a, meta: a["children_left"].__setitem__(0, 0), "not after their parent"),
    (lambda a, meta: a["children_right"].__setitem__(0, 10 ** 6), "outside their tree"),
    (lambda a, meta: a["feature"].__setitem__(0, 99), "splits on features outside"),
    (lambda a, meta: a.__setitem__("value", np.ones((len(a["value"]), 300))),
     "1 <= K <= 256"),
    (lambda a, meta: a.__setitem__("tree_nodes", np.ones(3000, np.int64)), "1..2000"),
    (lambda a, meta: meta.__setitem__("version", 9), "has version 9"),
    (lambda a, meta: meta.__setitem__("format", "other"), "is not a pcseg forest model"),
    (lambda a, meta: meta.__setitem__("features", ["L"]), "has features"),
    (lambda a, meta: a.pop("threshold"), "lacks threshold"),
])
def test_bad_files_are_one_line_input_errors(tmp_path, edit, message):
    _, m, _, _ = fitted()
    a, meta = arrays_of(m), m.meta()
    edit(a, meta)
    path = write_npz(tmp_path / "bad.npz", meta, a)
    with pytest.raises(InputError, match=message) as err:
        forest.load_label_model(path)
    assert "\n" not in str(err.value)


def test_pickled_and_corrupt_files_are_refused(tmp_path):
    _, m, _, _ = fitted()
    a = arrays_of(m)
    a["value"] = np.array([object()] * 3, dtype=object)       # would need pickle
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(m.meta())), **a)
    (tmp_path / "p.npz").write_bytes(buf.getvalue())
    with pytest.raises(InputError, match="not a readable forest model"):
        forest.load_forest(tmp_path / "p.npz")
    (tmp_path / "c.npz").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(InputError, match="not a readable forest model"):
        forest.load_label_model(tmp_path / "c.npz")
    with zipfile.ZipFile(tmp_path / "e.npz", "w") as z:
        z.writestr("x.npy", b"")
    with pytest.raises(InputError, match="lacks meta"):
        forest.load_label_model(tmp_path / "e.npz")
    with pytest.raises(InputError, match="does not exist"):
        forest.load_forest(tmp_path / "missing.npz")


def test_split_at_a_float64_midpoint_is_exact(backend):
    """x <= t with float32 x and a float64 threshold between two float32 neighbours."""
    a = np.float32(0.1)
    b = np.nextafter(a, np.float32(1.0))
    t = (np.float64(a) + np.float64(b)) / 2
    m = forest.ForestModel(tree_nodes=np.array([3]), children_left=np.array([1, -1, -1]),
                           children_right=np.array([2, -1, -1]), feature=np.array([7, -2, -2]),
                           threshold=np.array([t, -2.0, -2.0]),
                           value=np.array([[0.5, 0.5], [1.0, 0.0], [0.0, 1.0]]), ids=[1, 2])
    x = np.zeros((1, 2, F), np.float32)
    x[0, 0, 7], x[0, 1, 7] = a, b
    p = forest.forest_probabilities(m, x, np.ones((1, 2), bool))
    assert p[0, :, 0].tolist() == [1.0, 0.0]


def test_version_1_files_are_still_read_and_stay_version_1(tmp_path, backend):
    # A model over the 11 channels before the structure features, saved as version 1.
    sk, m2, x, cols = fitted(cols=[0, 7, 8])
    v1 = forest.ForestModel(**arrays_of(m2), names=m2.names, ids=m2.ids,
                            feature_names=FEATURE_SETS[1])
    assert v1.version == 1 and not v1.uses_structure
    path = tmp_path / "v1.npz"
    forest.save_forest(path, v1)
    with np.load(path, allow_pickle=False) as npz:
        meta = json.loads(str(npz["meta"]))
    assert meta["version"] == 1 and meta["features"] == list(FEATURE_SETS[1])
    back = forest.load_forest(path)
    valid = np.ones(x.shape[:2], bool)
    assert back.version == 1
    assert np.array_equal(forest.forest_probabilities(back, x, valid),
                          forest.forest_probabilities(m2, x, valid))


def test_a_version_1_file_splitting_on_a_structure_channel_is_refused(tmp_path):
    _, m, _, _ = fitted(cols=[0, 7, 8])
    a = arrays_of(m)
    a["feature"][np.flatnonzero(a["children_left"] >= 0)[0]] = len(FEATURE_SETS[1])
    meta = {**m.meta(), "version": 1, "features": list(FEATURE_SETS[1])}
    with pytest.raises(InputError, match=r"splits on features outside 0\.\.10"):
        forest.load_forest(write_npz(tmp_path / "bad.npz", meta, a))
    # And a version 2 file that lists the version 1 features (shifted columns) is refused.
    meta = {**m.meta(), "features": list(FEATURE_SETS[1])}
    with pytest.raises(InputError, match=r"\(version 2\) has features"):
        forest.load_forest(write_npz(tmp_path / "bad2.npz", meta, arrays_of(m)))


def test_uses_structure_says_whether_a_split_reads_a_structure_channel():
    assert not fitted(cols=[0, 7, 8])[1].uses_structure
    first = GEOMETRY_FEATURES.index(STRUCTURE_FEATURES[0])
    _, m, _, _ = fitted(cols=[7, first, first + 1])
    assert m.uses_structure and m.version == forest.FOREST_VERSION == 2
