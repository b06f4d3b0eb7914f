"""pcseg.map: the front door returns the mesh as an Open3D tensor TriangleMesh."""

import numpy as np
import pytest

import pcseg


def test_unknown_options_list_the_valid_ones(synth_capture):
    with pytest.raises(pcseg.InputError, match="valid options: .*voxel_size"):
        pcseg.map(synth_capture[0], voxel=0.02)


def test_map_returns_a_labeled_mesh(synth_capture):
    mesh = pcseg.map(synth_capture[0], max_frames=3, voxel_size=0.05)
    labels = mesh.vertex["label"].numpy().ravel()
    assert labels.dtype == np.int32 and len(labels) == len(mesh.vertex.positions)
    assert len(mesh.triangle.indices) > 0
    assert labels.min() >= 0 and labels.max() < 3 + 8
    conf = mesh.vertex["confidence"].numpy()
    assert ((conf >= 0) & (conf <= 1)).all()


def test_map_can_return_the_labeled_map(synth_capture):
    lmap = pcseg.map(synth_capture[0], max_frames=2, voxel_size=0.06, labels="segments",
                     segments=3, return_map=True)
    assert len(lmap.names) == 3
    assert lmap.alignment.map_from_world.shape == (4, 4)
    assert set(np.unique(lmap.labels)) <= {0, 1, 2}
