"""The map's layout on a synthetic capture whose wall is hidden behind a row of cabinets
(room 11): every wall seen gets its own label, the cabinets stay ``other``."""

import numpy as np
import open3d as o3d

from pcseg.fusion import map_job, transform_points_back
from pcseg.synth import CEILING, FLOOR, OTHER, WALL
from tests import helpers


def test_a_wall_seen_only_above_cabinets_gets_its_own_label(tmp_path):
    # Room 11: its south wall stands behind two cabinets and is seen only in a patch
    # between and above them; a tall cabinet stands beside the north wall in front of
    # its plane. Before the layout took the patch as the wall and let the frames' votes
    # decide planes beside a wall, the cabinet fronts took wall labels (class agreement
    # 0.85 on this capture) and the south wall had none of its own.
    folder, room = helpers.synth_capture(tmp_path / "capture", n_frames=16, seed=11,
                                         width=160, fps=2.0)
    result = map_job({"input": str(folder), "voxel_size": 0.03, "no_render": True,
                      "no_progress": True}, tmp_path / "map")
    lmap = result.map
    world = transform_points_back(lmap.alignment.map_from_world, lmap.points)
    ans = room.scene().compute_closest_points(o3d.core.Tensor(world.astype(np.float32)))
    tri = ans["primitive_ids"].numpy()
    gt_class, gt_instance = room.triangle_classes[tri], room.triangle_instances[tri]
    ids = {"floor": FLOOR, "ceiling": CEILING, "other": OTHER}
    cls = np.array([ids.get(n, WALL) for n in lmap.names])
    agree = float((cls[lmap.labels] == gt_class).mean())
    assert agree >= 0.98, agree
    owners = []
    for inst in np.unique(gt_instance):
        m = gt_instance == inst
        if room.instance_classes[inst] == WALL and m.sum() >= 100:
            owner = int(np.bincount(lmap.labels[m]).argmax())
            assert lmap.names[owner].startswith("wall-"), (inst, lmap.names[owner])
            owners.append(owner)
    assert len(owners) == 3 and len(set(owners)) == 3, owners
    # The cabinets along the south wall are "other", not walls of their own.
    furniture = np.isin(gt_instance, [b.instance for b in room.boxes if b.kind == "furniture"])
    assert (cls[lmap.labels[furniture]] == OTHER).mean() > 0.97
