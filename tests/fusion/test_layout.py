"""The layout decided on the map: outermost vertical planes are walls, what stands in
front of them is other, the ceiling is above the cameras."""

import numpy as np

from pcseg.fusion import map_layout
from pcseg.structure.params import CEILING, FIRST_WALL, FLOOR, OTHER


def _grid(lo, hi, axis, value, normal, step=0.03):
    axes = [a for a in range(3) if a != axis]
    u = np.arange(lo[0], hi[0], step)
    v = np.arange(lo[1], hi[1], step)
    uu, vv = np.meshgrid(u, v)
    p = np.zeros((uu.size, 3))
    p[:, axes[0]], p[:, axes[1]], p[:, axis] = uu.ravel(), vv.ravel(), value
    return p, np.tile(np.asarray(normal, float), (len(p), 1))


def _room():
    parts = {
        "floor": _grid((-2, -1.5), (2, 1.5), 2, 0.0, (0, 0, 1)),
        "ceiling": _grid((-2, -1.5), (2, 1.5), 2, 2.5, (0, 0, -1)),
        "west": _grid((-1.5, 0), (1.5, 2.5), 0, -2.0, (1, 0, 0)),
        "east": _grid((-1.5, 0), (1.5, 2.5), 0, 2.0, (-1, 0, 0)),
        "south": _grid((-2, 0), (2, 2.5), 1, -1.5, (0, 1, 0)),
        # A cabinet front 0.5 m in front of the west wall, 1 m tall: other.
        "cabinet": _grid((-1.0, 0), (1.0, 1.0), 0, -1.5, (1, 0, 0)),
        # A table top at 0.75 m: other, not floor.
        "table": _grid((0.5, -0.5), (1.2, 0.3), 2, 0.75, (0, 0, 1)),
    }
    names = list(parts)
    pts = np.concatenate([parts[k][0] for k in names])
    nrm = np.concatenate([parts[k][1] for k in names])
    which = np.concatenate([np.full(len(parts[k][0]), i) for i, k in enumerate(names)])
    return pts, nrm, which, names


def test_walls_floor_ceiling_and_furniture():
    pts, nrm, which, names = _room()
    areas = np.full(len(pts), 0.03 ** 2)
    # The frames voted wall on the cabinet front (it looks like a wall from close up).
    votes = np.full(len(pts), OTHER)
    votes[which == names.index("cabinet")] = FIRST_WALL
    layout = map_layout(pts, nrm, areas, votes, np.ones(len(pts)), camera_top_m=1.6,
                        voxel_size_m=0.03)
    lab = layout.labels
    assert (lab[which == names.index("floor")] == FLOOR).all()
    assert (lab[which == names.index("ceiling")] == CEILING).all()
    assert (lab[which == names.index("cabinet")] == OTHER).all()
    assert (lab[which == names.index("table")] == OTHER).all()
    wall_labels = [np.bincount(lab[which == names.index(w)]).argmax()
                   for w in ("west", "east", "south")]
    assert all(k >= FIRST_WALL for k in wall_labels)
    assert len(set(wall_labels)) == 3
    assert len(layout.walls) == 3 and layout.names[:3] == ["floor", "ceiling", "other"]
    # Wall-1 is the largest (the 4 m south wall).
    assert wall_labels[2] == FIRST_WALL
    west = layout.walls[wall_labels[0] - FIRST_WALL]
    assert np.allclose(west.normal, [1, 0, 0], atol=1e-6)
    assert abs(west.offset_m + 2.0) < 0.02


def test_a_ceiling_needs_to_be_above_the_cameras():
    pts, nrm, which, names = _room()
    layout = map_layout(pts, nrm, np.full(len(pts), 0.03 ** 2), np.full(len(pts), OTHER),
                        np.ones(len(pts)), camera_top_m=2.6, voxel_size_m=0.03)
    assert (layout.labels[which == names.index("ceiling")] != CEILING).all()
