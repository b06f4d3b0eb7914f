"""pcseg.structure.check: the wall/floor check passes on a good labeling and fails on
merged floor and wall."""

import json

import pytest

from pcseg.errors import InputError
from pcseg.structure import label_structure, wall_floor_check
from pcseg.synth import box_room


def test_check_passes_and_fails_on_merged_floor_and_wall(wall_purity):
    room = box_room()
    result, gravity = label_structure(room.frame)
    names, labels, cloud = result.names, result.labels, result.cloud
    good = wall_floor_check(labels, names, cloud, gravity)
    assert good["pass"], good["failures"]
    assert good["floor"]["tilt_from_up_deg"] < 2.0
    assert good["floor"]["within_distance_fraction"] > 0.95
    assert all(abs(w["angle_to_floor_deg"] - 90) < 3 for w in good["walls"])
    json.dumps(good)

    floor, wall1 = names.index("floor"), names.index("wall-1")
    back = wall_purity(room, result)[2][0]
    merged_as_floor = labels.copy()
    merged_as_floor[labels == names.index(back)] = floor
    bad = wall_floor_check(merged_as_floor, names, cloud, gravity)
    assert not bad["pass"]
    assert any("merged" in f for f in bad["failures"]), bad["failures"]

    merged_as_wall = labels.copy()
    merged_as_wall[labels == floor] = wall1
    bad = wall_floor_check(merged_as_wall, names, cloud, gravity)
    assert not bad["pass"] and bad["floor"] is None
    assert any("floor label has 0 points" in f for f in bad["failures"])
    assert any("merged" in f for f in bad["failures"])

    no_floor_name = ["ground" if n == "floor" else n for n in names]
    bad = wall_floor_check(labels, no_floor_name, cloud, gravity)
    assert not bad["pass"] and bad["failures"][0] == "no floor label"

    with pytest.raises(InputError, match="unknown check thresholds"):
        wall_floor_check(labels, names, cloud, gravity, floor_cm=3)
