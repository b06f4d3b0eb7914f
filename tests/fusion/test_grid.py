"""LabelGrid: TSDF fusion with per-voxel label votes, on an exact plane."""

import numpy as np
import pytest

from pcseg.errors import InputError
from pcseg.fusion import LabelGrid, evidence_labels

K = np.array([[100.0, 0, 80], [0, 100.0, 60], [0, 0, 1]])


def _wall(labels_right):
    """A fronto-parallel plane 1.5 m away, labels 0 on the left half, ``labels_right``
    on the right."""
    depth = np.full((120, 160), 1.5, np.float32)
    color = np.full((120, 160, 3), 200, np.uint8)
    labels = np.zeros((120, 160), np.int32)
    labels[:, 80:] = labels_right
    return depth, color, labels


def test_votes_follow_the_frames_and_confidence_is_their_share():
    grid = LabelGrid(3, voxel_size_m=0.02)
    depth, color, labels = _wall(1)
    for shift in (0.0, 0.01, -0.01):
        pose = np.eye(4)
        pose[0, 3] = shift
        grid.integrate(depth, color, labels, K, pose, depth_max_m=3.0, label_stride=1)
    # A fourth frame disagrees on the right half.
    grid.integrate(depth, color, np.where(labels == 1, 2, labels), K, np.eye(4), 3.0, 1)
    mesh = grid.mesh(weight_threshold=1.0)
    assert len(mesh.points) > 1000 and len(mesh.triangles) > 1000
    assert np.allclose(mesh.points[:, 2], 1.5, atol=0.02)
    x = mesh.points[:, 0]
    left, right = x < -0.1, x > 0.1
    assert (mesh.labels[left] == 0).mean() > 0.99
    assert (mesh.labels[right] == 1).mean() > 0.99
    # Right half: three votes for 1 and one for 2 per voxel -> confidence 3/4.
    assert np.median(mesh.confidence[right]) == pytest.approx(0.75, abs=0.05)
    assert np.median(mesh.confidence[left]) == pytest.approx(1.0)
    assert (np.abs(mesh.colors.astype(int) - 200) <= 2).all(axis=1).mean() > 0.95
    assert grid.n_blocks > 0 and grid.memory_bytes > 0 and grid.frames == 4


def test_geometry_without_labels_has_no_votes():
    grid = LabelGrid(2, voxel_size_m=0.04)
    depth, color, _ = _wall(1)
    grid.integrate(depth, color, None, K, np.eye(4), 3.0)
    grid.integrate(depth, color, None, K, np.eye(4), 3.0)
    pts = grid.points()
    assert len(pts.points) > 100
    assert (pts.labels == -1).all() and (pts.confidence == 0).all()


def test_evidence_labels():
    labels, conf = evidence_labels(np.array([[0, 3, 1], [0, 0, 0], [2, 2, 0]], np.float32))
    assert labels.tolist() == [1, -1, 0]
    assert conf.tolist() == pytest.approx([0.75, 0.0, 0.5])


@pytest.mark.parametrize("kwargs", [{"voxel_size_m": 0.0}, {"voxel_size_m": 0.02,
                                                             "sdf_trunc_m": 0.001},
                                    {"n_labels": 0}])
def test_bad_parameters(kwargs):
    args = {"n_labels": 3, **kwargs}
    with pytest.raises(InputError):
        LabelGrid(**args)
