"""pcseg.structure.walls: wall directions and their planes."""

from pcseg.cloud.planes import angle_deg
from pcseg.structure import label_structure
from pcseg.synth import box_room

CORRIDOR = dict(half_x=1.5, camera_xy=(0.0, -2.0), pitch_down_deg=8)  # left, right, back walls


def test_wall_directions_get_separate_labels(wall_purity):
    # Looking down a corridor: left and right walls face each other (opposite normals),
    # the back wall is at right angles to both.
    room = box_room(**CORRIDOR)
    result, _ = label_structure(room.frame)
    purity = wall_purity(room, result)
    assert set(purity) == {0, 1, 2}
    labels = {name for name, _ in purity.values()}
    assert len(labels) == 3 and all(n.startswith("wall-") for n in labels)
    assert all(share > 0.95 for _, share in purity.values()), purity
    walls = {w.name: w for w in result.model.walls}
    for w, (name, _) in purity.items():
        assert angle_deg(walls[name].direction, room.wall_normals_camera[w]) < 3.0
