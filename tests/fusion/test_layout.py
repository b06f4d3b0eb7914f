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


def test_a_free_standing_front_with_the_room_behind_it_is_not_a_wall():
    # A cabinet turned 40 degrees in the middle of the room: its front is the outermost
    # (only) plane of its direction, but the south wall and the floor go on behind it.
    pts, nrm, which, names = _room()
    u = np.arange(-0.5, 0.5, 0.03)
    h = np.arange(0.0, 0.9, 0.03)
    uu, hh = np.meshgrid(u, h)
    d = np.array([np.cos(np.radians(40)), np.sin(np.radians(40)), 0.0])
    axis = np.cross([0, 0, 1.0], d)
    front = (0.3 * d)[None] + uu.reshape(-1, 1) * axis[None]
    front[:, 2] = hh.ravel()
    pts = np.concatenate([pts, front])
    nrm = np.concatenate([nrm, np.tile(d, (len(front), 1))])
    which = np.concatenate([which, np.full(len(front), len(names))])
    layout = map_layout(pts, nrm, np.full(len(pts), 0.03 ** 2), np.full(len(pts), OTHER),
                        np.ones(len(pts)), camera_top_m=1.6, voxel_size_m=0.03)
    assert (layout.labels[which == len(names)] == OTHER).all()
    assert len(layout.walls) == 3


def test_wall_points_are_not_lost_to_small_planes_of_a_stray_direction():
    # Noise on a far wall: its points scatter by a centimetre and many normals tilt by
    # 28 degrees, enough for a direction of its own whose planes cut across the wall in
    # thin slices. The slices are too small to be walls; they must not keep the wall's
    # points (which would then be "other").
    pts, nrm, which, names = _room()
    rng = np.random.default_rng(0)
    south = np.flatnonzero(which == names.index("south"))
    pts[south, 1] += rng.normal(0, 0.008, len(south))
    tilted = rng.choice(south, len(south) * 6 // 10, replace=False)
    a = np.radians(28)
    nrm[tilted] = [np.sin(a), np.cos(a), 0.0]
    layout = map_layout(pts, nrm, np.full(len(pts), 0.03 ** 2), np.full(len(pts), OTHER),
                        np.ones(len(pts)), camera_top_m=1.6, voxel_size_m=0.03)
    lab = layout.labels[south]
    # 88 % before the small planes gave their points back; the rest are the points the
    # noise puts more than 0.6 voxel in front of the plane, voted "other" here (pictures).
    assert (lab >= FIRST_WALL).mean() > 0.95
    assert len(np.unique(lab[lab >= FIRST_WALL])) == 1


def test_wall_directions_near_square_are_made_square():
    from pcseg.fusion.layout import _square_to
    ref = np.array([0.0, 1.0, 0.0])

    def heading(deg):
        return np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0])

    # 1.7 degrees off square (a wall seen only in part): squared, still a unit vector.
    assert np.allclose(_square_to(heading(1.7), ref, 2.5), [1, 0, 0], atol=1e-9)
    assert np.allclose(_square_to(heading(268.5), ref, 2.5), [0, -1, 0], atol=1e-9)
    # A real diagonal wall, or squaring turned off, is left alone.
    assert np.allclose(_square_to(heading(40), ref, 2.5), heading(40))
    assert np.allclose(_square_to(heading(1.7), ref, 0), heading(1.7))


def _layout_of(parts, votes_by_part, camera_top_m=1.6):
    """map_layout of named point grids, each voted one label by the frames."""
    names = list(parts)
    pts = np.concatenate([parts[k][0] for k in names])
    nrm = np.concatenate([parts[k][1] for k in names])
    which = np.concatenate([np.full(len(parts[k][0]), i) for i, k in enumerate(names)])
    votes = np.concatenate([np.full(len(parts[k][0]), votes_by_part.get(k, OTHER))
                            for k in names])
    layout = map_layout(pts, nrm, np.full(len(pts), 0.03 ** 2), votes, np.ones(len(pts)),
                        camera_top_m=camera_top_m, voxel_size_m=0.03)
    return {k: layout.labels[which == i] for i, k in enumerate(names)}, layout


def _walls_room():
    """The test room's floor and three walls (no north wall), up to the cameras' view."""
    return {
        "floor": _grid((-2, -1.5), (2, 1.5), 2, 0.0, (0, 0, 1)),
        "west": _grid((-1.5, 0), (1.5, 1.4), 0, -2.0, (1, 0, 0)),
        "east": _grid((-1.5, 0), (1.5, 1.4), 0, 2.0, (-1, 0, 0)),
        "south": _grid((-2, 0), (2, 1.4), 1, -1.5, (0, 1, 0)),
    }


WALL_VOTES = {"west": FIRST_WALL, "east": FIRST_WALL, "south": FIRST_WALL}


def test_a_wall_seen_only_above_a_row_of_cabinets_is_a_wall_and_they_are_other():
    # The north wall (y = 1.5) stands behind a row of cabinets 0.5 m deep and 1 m tall
    # along it; the cameras (pitched down) see it only in a 0.4 x 0.3 m patch above them:
    # smaller and lower than a wall plane needs to be. The cabinet fronts are the
    # outermost large plane of that direction; the floor under them is hidden.
    parts = _walls_room()
    f_pts, f_nrm = parts["floor"]
    parts["floor"] = (f_pts[f_pts[:, 1] < 1.0], f_nrm[f_pts[:, 1] < 1.0])
    parts["patch"] = _grid((0.2, 1.0), (0.6, 1.3), 1, 1.5, (0, -1, 0))
    parts["cabinets"] = _grid((-1.8, 0.0), (1.8, 1.0), 1, 1.0, (0, -1, 0))
    parts["tops"] = _grid((-1.8, 1.0), (1.8, 1.5), 2, 1.0, (0, 0, 1))
    lab, layout = _layout_of(parts, {**WALL_VOTES, "patch": FIRST_WALL})
    assert (lab["cabinets"] == OTHER).all()
    assert (lab["patch"] >= FIRST_WALL).all() and len(np.unique(lab["patch"])) == 1
    owners = {k: int(np.bincount(lab[k]).argmax()) for k in ("west", "east", "south", "patch")}
    assert all(v >= FIRST_WALL for v in owners.values())
    assert len(set(owners.values())) == 4 and len(layout.walls) == 4
    north = layout.walls[owners["patch"] - FIRST_WALL]
    assert np.allclose(north.normal, [0, -1, 0], atol=1e-6) and abs(north.offset_m + 1.5) < 0.02
    # Voted "other" by the frames, the patch is not enough for a wall: the cabinet
    # fronts then stay as they were without it (the outermost plane of the direction).
    lab, layout = _layout_of(parts, WALL_VOTES)
    assert (lab["patch"] < FIRST_WALL).all()


def test_a_plane_beside_a_wall_and_in_front_of_it_is_what_the_frames_voted():
    # An L-shaped corner: the south wall runs at y = -1.5 for x < 0 and at y = -1.0 for
    # x > 0, with a step wall at x = 0 between them. Up to the cameras' height the inner
    # segment looks like a cabinet standing beside the wall; the votes decide.
    parts = _walls_room()
    f_pts, f_nrm = parts["floor"]
    room = (f_pts[:, 0] < 0) | (f_pts[:, 1] > -1.0)
    parts["floor"] = (f_pts[room], f_nrm[room])
    parts["south"] = _grid((-2, 0), (0, 1.4), 1, -1.5, (0, 1, 0))
    parts["inner"] = _grid((0, 0), (2, 1.4), 1, -1.0, (0, 1, 0))
    parts["step"] = _grid((-1.5, 0), (-1.0, 1.4), 0, 0.0, (-1, 0, 0))
    e_pts, e_nrm = parts["east"]
    parts["east"] = (e_pts[e_pts[:, 1] > -1.0], e_nrm[e_pts[:, 1] > -1.0])
    lab, layout = _layout_of(parts, {**WALL_VOTES, "inner": FIRST_WALL, "step": FIRST_WALL})
    owners = [int(np.bincount(lab[k]).argmax()) for k in ("south", "inner", "step", "east")]
    assert all(k >= FIRST_WALL for k in owners) and len(set(owners)) == 4
    # The same plane voted "other" (a cabinet beside the wall): other.
    lab, _ = _layout_of(parts, {**WALL_VOTES, "step": FIRST_WALL})
    assert (lab["inner"] == OTHER).all()
    assert (lab["south"] >= FIRST_WALL).all()


def test_a_small_recess_behind_a_wall_is_part_of_that_wall():
    # A window reveal 0.2 m deep in the south wall: the outermost plane of its direction,
    # small and voted wall, but the wall in front covers it; it does not take the wall's
    # place or get a label of its own.
    parts = _walls_room()
    s_pts, s_nrm = parts["south"]
    hole = (np.abs(s_pts[:, 0]) < 0.3) & (s_pts[:, 2] > 0.9) & (s_pts[:, 2] < 1.3)
    parts["south"] = (s_pts[~hole], s_nrm[~hole])
    parts["reveal"] = _grid((-0.3, 0.9), (0.3, 1.3), 1, -1.7, (0, 1, 0))
    lab, layout = _layout_of(parts, {**WALL_VOTES, "reveal": FIRST_WALL})
    assert len(layout.walls) == 3
    south = np.unique(lab["south"])
    assert len(south) == 1 and south[0] >= FIRST_WALL
    assert (lab["reveal"] == south[0]).all()


def test_a_front_with_the_floor_going_on_beyond_it_is_not_a_wall():
    # No south wall was seen; a cabinet front at y = -1.0 (x < 0) is the outermost plane
    # of its direction, voted wall by the frames, but the floor beside it reaches
    # y = -1.5: the room goes on beyond it.
    parts = _walls_room()
    del parts["south"]
    f_pts, f_nrm = parts["floor"]
    seen = (f_pts[:, 0] > 0) | (f_pts[:, 1] > -1.0)
    parts["floor"] = (f_pts[seen], f_nrm[seen])
    parts["front"] = _grid((-1.5, 0), (0, 1.0), 1, -1.0, (0, 1, 0))
    lab, layout = _layout_of(parts, {**WALL_VOTES, "front": FIRST_WALL})
    assert (lab["front"] == OTHER).all()
    assert len(layout.walls) == 2


def test_a_front_beside_a_wall_the_frames_called_other_is_not_a_wall():
    # Room 46: a tall cabinet stands against the south wall (y = -1.5) for x < 0.4; the
    # wall is seen only in a strip beside it, up to the cameras' view (1 m). Each frame
    # took the cabinet front for the wall of that direction and voted the strip `other`.
    # The map knows the strip for the outermost wall; the front 0.4 m in front of it and
    # beside it is then a cabinet, whatever the frames voted on it.
    parts = _walls_room()
    f_pts, f_nrm = parts["floor"]
    seen = (f_pts[:, 0] > 0.4) | (f_pts[:, 1] > -1.1)
    parts["floor"] = (f_pts[seen], f_nrm[seen])
    parts["south"] = _grid((0.5, 0), (2, 1.0), 1, -1.5, (0, 1, 0))
    parts["front"] = _grid((-1.9, 0), (0.4, 1.0), 1, -1.1, (0, 1, 0))
    parts["side"] = _grid((-1.5, 0), (-1.1, 1.0), 0, 0.4, (1, 0, 0))
    votes = {"west": FIRST_WALL, "east": FIRST_WALL, "front": FIRST_WALL}
    lab, layout = _layout_of(parts, votes)
    assert (lab["front"] == OTHER).all()
    owners = [int(np.bincount(lab[k]).argmax()) for k in ("west", "east", "south")]
    assert all(k >= FIRST_WALL for k in owners) and len(set(owners)) == 3
    assert len(layout.walls) == 3
    # Voted a wall as well, the strip says nothing against the frames' reading of the
    # front: as in an L-shaped room, the front is a wall of its own.
    lab, layout = _layout_of(parts, {**votes, "south": FIRST_WALL})
    assert (lab["front"] >= FIRST_WALL).all() and len(np.unique(lab["front"])) == 1
    assert len(layout.walls) == 4
    # Within a recess's depth (0.15 m; a wall jog, an alcove): frames take the nearer,
    # larger plane for the wall and the one behind for a recess in it by design, so their
    # `other` on the strip does not overrule their wall votes on the front.
    parts["front"] = _grid((-1.9, 0), (0.4, 1.0), 1, -1.35, (0, 1, 0))
    parts["side"] = _grid((-1.5, 0), (-1.35, 1.0), 0, 0.4, (1, 0, 0))
    lab, layout = _layout_of(parts, votes)
    assert (lab["front"] >= FIRST_WALL).all() and len(np.unique(lab["front"])) == 1
