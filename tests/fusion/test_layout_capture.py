"""The map's layout on a synthetic capture whose wall is hidden behind a row of cabinets
(room 11): every wall seen gets its own label, the cabinets stay ``other``."""

import numpy as np

from pcseg.fusion import map_job
from pcseg.synth import OTHER
from tests import helpers


def test_a_wall_seen_only_above_cabinets_gets_its_own_label(tmp_path):
    # Room 11: its south wall stands behind two cabinets and is seen only in a patch
    # between and above them; a tall cabinet stands beside the north wall in front of
    # its plane. Before the layout took the patch as the wall and let the frames' votes
    # decide planes beside a wall, the cabinet fronts took wall labels (class agreement
    # 0.85 on this capture) and the south wall had none of its own.
    folder, room = helpers.synth_capture(tmp_path / "capture", n_frames=16, seed=11,
                                         width=160, fps=2.0)
    # Every frame: at 2 fps the default keyframes (every 2nd, 1 fps) see the patch in too
    # few frames (agreement 0.95); this test is of the layout, not of the keyframes.
    result = map_job({"input": str(folder), "voxel_size": 0.03, "no_render": True,
                      "fuse_every": 1, "no_progress": True}, tmp_path / "map")
    lmap = result.map
    truth = helpers.map_truth(lmap, room)
    assert truth.agreement >= 0.98, truth.agreement
    names = list(truth.owners.values())
    assert len(names) == 3 and len(set(names)) == 3, truth.owners
    assert all(n.startswith("wall-") for n in names), truth.owners
    # The cabinets along the south wall are "other", not walls of their own.
    cabinets = [b.instance for b in room.boxes if b.kind == "furniture"]
    furniture = np.isin(truth.gt_instance, cabinets)
    assert (truth.vertex_class[furniture] == OTHER).mean() > 0.97
