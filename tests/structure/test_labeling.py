"""pcseg.structure.labeling: floor / ceiling / wall-N / other labels of generated rooms with
exact ground truth."""

import pytest

from pcseg.cloud.planes import angle_deg
from pcseg.structure import CLASS_IDS, label_structure
from pcseg.synth import box_room

CORRIDOR = dict(half_x=1.5, camera_xy=(0.0, -2.0), pitch_down_deg=8)  # left, right, back walls


def accuracy(room, result):
    """Share of labeled pixels whose structure class is right, and share labeled."""
    pred = result.model.structure_class(result.labels)
    ok = result.labels >= 0
    return float((pred[ok] == room.classes[ok]).mean()), float(ok.mean())


@pytest.mark.parametrize("room_args", [
    dict(),
    dict(pitch_down_deg=35, roll_deg=8),
    dict(yaw_deg=60, room_yaw_deg=17, roll_deg=-5),
    dict(uniform_color=True),                       # geometry alone
    dict(uniform_color=True, depth_noise=0.004, roll_deg=4),
    dict(CORRIDOR, uniform_color=True),
    dict(width=160, height=120),
], ids=["level", "tilted", "turned", "grey", "grey-noisy", "corridor", "small"])
def test_generated_room_is_labeled_right(room_args):
    room = box_room(**{"width": 320, "height": 240, **room_args})
    result, gravity = label_structure(room.frame)
    assert angle_deg(gravity.up, room.up_camera) < 2.0
    acc, labeled = accuracy(room, result)
    assert labeled > 0.97          # only the border without normals is unlabeled
    assert acc >= 0.98, acc
    names = result.model.names
    assert names[:3] == ["floor", "ceiling", "other"] and names[3] == "wall-1"
    assert result.model.ids[:3] == [CLASS_IDS["floor"], CLASS_IDS["ceiling"], CLASS_IDS["other"]]
