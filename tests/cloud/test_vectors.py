"""pcseg.cloud.vectors: the same rows and bits as numpy's boolean indexing and norm."""

import numpy as np
import pytest

from pcseg.cloud.vectors import masked_rows, norms


def _cloud(dtype, shape=(37, 41, 3), seed=0):
    rng = np.random.default_rng(seed)
    a = (rng.standard_normal(shape) * rng.choice([1e-20, 1e-3, 1.0, 1e3, 1e18],
                                                  shape)).astype(dtype)
    a.reshape(-1, 3)[:5] = [[0, 0, 0], [np.inf, 1, 2], [np.nan, 0, 1], [-0.0, 3, 4],
                            [np.finfo(dtype).max, 1, 1]]
    return a


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # max squared, both
def test_norms_are_numpys_bit_for_bit(dtype):
    a = _cloud(dtype)
    got = norms(a)
    want = np.linalg.norm(a, axis=-1)
    assert got.dtype == want.dtype and got.shape == want.shape
    # Same bits, NaN and inf in the same places (array_equal with equal_nan would not
    # tell -0.0 from 0.0; the bytes do).
    assert got.tobytes() == want.tobytes()
    assert norms(a[3, 4]) == np.linalg.norm(a[3, 4])  # one vector: a scalar
    flat = a.reshape(-1, 3)[::2]  # strided rows
    assert norms(flat).tobytes() == np.linalg.norm(flat, axis=1).tobytes()
    assert norms(np.array([[3.0, 4.0, 12.0]]))[0] == 13.0


def test_norms_reject_other_shapes_and_integers():
    with pytest.raises(ValueError, match="3-vectors"):
        norms(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="3-vectors"):
        norms(np.zeros((4, 3), np.int32))


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int32])
def test_masked_rows_are_boolean_indexing(dtype):
    rng = np.random.default_rng(1)
    cloud = rng.integers(-100, 100, (23, 19, 3)).astype(dtype)
    mask = rng.random((23, 19)) < 0.3
    got = masked_rows(cloud, mask)
    assert got.dtype == cloud.dtype and np.array_equal(got, cloud[mask])
    # A copy, not a view into the cloud.
    got[...] = 7
    assert not np.shares_memory(got, cloud) and not (cloud == 7).all()
    points = cloud.reshape(-1, 3)
    rows = mask.ravel()
    assert np.array_equal(masked_rows(points, rows), points[rows])
    # Non-contiguous input (every other column) and wider rows.
    assert np.array_equal(masked_rows(cloud[:, ::2], mask[:, ::2]), cloud[:, ::2][mask[:, ::2]])
    wide = rng.random((6, 5, 7))
    assert np.array_equal(masked_rows(wide, wide[..., 0] > 0.5), wide[wide[..., 0] > 0.5])
    assert masked_rows(points, np.zeros(len(points), bool)).shape == (0, 3)


def test_masked_rows_reject_a_mask_of_another_shape():
    with pytest.raises(ValueError, match=r"mask has shape \(4, 4\); expected \(4, 5\)"):
        masked_rows(np.zeros((4, 5, 3)), np.ones((4, 4), bool))
