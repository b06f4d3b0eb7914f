"""The ablation's data: pseudo-previous frames and split-wall ground truth (ablation.data)."""


import numpy as np

from pcseg.evaluation import ablation
from pcseg.io import Frame, Intrinsics


def test_pseudo_previous_frame_is_shifted():
    color = np.arange(12 * 16 * 3, dtype=np.uint8).reshape(12, 16, 3)
    depth = np.ones((12, 16), np.float32)
    f = Frame(color, depth, Intrinsics(16, 12, 10, 10, 8, 6), name="x")
    s = ablation.shifted_frame(f, 3, 2)
    assert np.array_equal(s.color[2:, 3:], color[:-2, :-3])
    assert (s.depth_m[:2] == 0).all() and (s.depth_m[:, :3] == 0).all()
    assert (s.depth_m[2:, 3:] == 1).all()


def test_split_walls_truth():
    classes = np.array([[1, 3, 3], [4, 3, 2]])
    instances = np.array([[1, 5, 6], [9, 6, 2]])
    gt, names = ablation.split_wall_truth(classes, instances)
    assert gt.tolist() == [[1, 105, 106], [4, 106, 2]]
    assert names[105] == "wall#5" and names[1] == "floor" and 3 not in names
