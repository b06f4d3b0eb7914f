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


def _wall_scene(layout):
    """Organized cloud of a fronto-parallel wall 3 m away (120x160, camera level) with
    rectangles ``(rows, cols, depth_m)`` at other depths, and its known gravity."""
    import numpy as np

    from pcseg.cloud.gravity import GravityEstimate
    from pcseg.cloud.organized import organized_cloud
    from pcseg.io import Intrinsics

    intr = Intrinsics(160, 120, 140.0, 140.0, 79.5, 59.5)
    depth = np.full((120, 160), 3.0, np.float32)
    for rows, cols, z in layout:
        depth[rows, cols] = z
    return organized_cloud(depth, intr), GravityEstimate(np.array([0.0, -1.0, 0.0]))


def test_a_window_recess_is_not_the_wall_plane():
    # A window recessed 20 cm covers a third of the wall: the farthest plane, but a
    # recess in the larger plane just in front of it.

    from pcseg.structure import OTHER, StructureParams, find_walls, geometric_unaries
    cloud, gravity = _wall_scene([(slice(20, 80), slice(40, 120), 3.2)])
    (wall,) = find_walls(cloud, gravity)
    assert abs(wall.planes[0][3] - 3.0) < 0.03
    (old,) = find_walls(cloud, gravity, recess_max_m=0.0)
    assert abs(old.planes[0][3] - 3.2) < 0.03
    u = geometric_unaries(cloud, gravity, [wall], StructureParams())
    best = u.argmin(axis=2)
    assert (best[30:70, 50:110] == OTHER).mean() > 0.95   # the recess (blinds)
    assert (best[90:, :] == 3).mean() > 0.95              # the wall around it


def test_a_proud_stretch_cut_off_by_the_view_is_wall_and_a_cupboard_is_not():
    # Left: a stretch of wall 20 cm proud of the rest, cut off by the top of the image.
    # Middle: a cupboard 50 cm in front whose top edge is seen, wall above it.
    from pcseg.structure import OTHER, StructureParams, find_walls, geometric_unaries
    cloud, gravity = _wall_scene([(slice(0, 120), slice(0, 45), 2.8),
                                  (slice(60, 120), slice(75, 115), 2.5)])
    (wall,) = find_walls(cloud, gravity)
    offsets = sorted(round(float(p[3]), 1) for p in wall.planes)
    assert offsets == [2.8, 3.0]
    best = geometric_unaries(cloud, gravity, [wall], StructureParams()).argmin(axis=2)
    assert (best[10:110, 5:40] == 3).mean() > 0.95      # the proud stretch
    assert (best[70:110, 80:110] == OTHER).mean() > 0.95  # the cupboard front
    (old,) = find_walls(cloud, gravity, top_min_share=1.0)
    assert len(old.planes) == 1


def test_a_vertical_surface_high_up_is_not_ceiling():
    # A mirror or picture above eye level faces the camera, not down.
    from pcseg.structure import CEILING, OTHER, StructureParams, geometric_unaries
    cloud, gravity = _wall_scene([])
    high = slice(0, 30)  # 0.9-1.3 m above the camera
    best = geometric_unaries(cloud, gravity, [], StructureParams()).argmin(axis=2)
    assert (best[high] == OTHER).all()
    old = StructureParams(ceiling_max_tilt_deg=90.0)
    assert (geometric_unaries(cloud, gravity, [], old).argmin(axis=2)[high] == CEILING).any()


def _synthetic_view(seed):
    """The first noisy 320x240 frame of synthetic room ``seed``: the synthetic frame, its
    features and its gravity."""
    from pcseg import synth
    from pcseg.cloud.gravity import estimate_gravity
    from pcseg.pipeline.frame import frame_inputs

    sf = next(iter(synth.make_sequence(seed, 1, 320, 240, noise=True)))
    _, features, _ = frame_inputs(sf.frame)
    return sf, features, estimate_gravity(features)


def test_a_wardrobe_filling_the_view_with_the_wall_beside_it_is_not_a_wall():
    # Synthetic room 3: a wardrobe front fills the right half of the view, nothing of its
    # direction lies behind it; the wall it stands against is seen beside it, and goes on
    # behind the front's plane. That wall crossing the front makes it furniture.
    import numpy as np

    from pcseg.structure import OTHER, find_walls, geometric_unaries

    sf, features, gravity = _synthetic_view(3)
    other = (sf.classes == 4) & features.valid
    ids, counts = np.unique(sf.instances[other], return_counts=True)
    front = other & (sf.instances == ids[counts.argmax()])  # the wardrobe
    assert front.mean() > 0.3
    walls = find_walls(features, gravity)
    best = geometric_unaries(features, gravity, walls).argmin(axis=2)
    assert (best[front] == OTHER).mean() > 0.9
    wall = (sf.classes == 3) & features.valid
    assert (best[wall] >= 3).mean() > 0.8  # the wall beside it stays wall
    old = find_walls(features, gravity, crossing_share=1.0)
    assert len(old) == len(walls) + 1
    best = geometric_unaries(features, gravity, old).argmin(axis=2)
    assert (best[front] >= 3).mean() > 0.5


def test_a_low_cabinet_side_with_its_top_edge_in_view_is_not_a_wall():
    # Synthetic room 22: the side of a 0.7 m cabinet beside the camera is the only plane
    # of its direction, no floor lies behind it and no wall crosses it; its top edge is
    # in view well below any wall's top, so it is furniture.
    import numpy as np

    from pcseg.structure import OTHER, find_walls, geometric_unaries

    sf, features, gravity = _synthetic_view(22)
    walls = find_walls(features, gravity)
    old = find_walls(features, gravity, furniture_top_m=0.0)
    assert len(old) == len(walls) + 1
    (side,) = [w for w in old if all(angle_deg(w.direction, v.direction) > 25 for v in walls)]
    n, d = side.planes[0][:3], side.planes[0][3]
    inliers = features.valid & (np.abs(features.points @ n + d) < 0.03) & (
        features.normals @ n > 0.9)
    assert (sf.classes[inliers] == 4).mean() > 0.9  # the plane is furniture indeed
    best = geometric_unaries(features, gravity, walls).argmin(axis=2)
    assert (best[inliers] == OTHER).mean() > 0.9
    assert (geometric_unaries(features, gravity, old).argmin(axis=2)[inliers] >= 3).mean() > 0.5
    wall = (sf.classes == 3) & features.valid
    assert (best[wall] >= 3).mean() > 0.9  # the room's walls stay wall


def test_a_small_plane_behind_a_furniture_front_is_the_wall():
    # A front 1.5 m away fills the view; past its right edge a strip of the wall 3 m
    # away shows, under the smallest wall area: behind everything else of its direction,
    # it is the room's boundary, and the front is not. A small plane in front of a
    # large one (a box before the wall) does not count.
    from pcseg.structure import OTHER, StructureParams, find_walls, geometric_unaries
    cloud, gravity = _wall_scene([(slice(0, 120), slice(0, 154), 1.5),
                                  (slice(50, 120), slice(154, 160), 1.5)])
    (wall,) = find_walls(cloud, gravity)
    assert abs(wall.planes[0][3] - 3.0) < 0.03
    best = geometric_unaries(cloud, gravity, [wall], StructureParams()).argmin(axis=2)
    assert (best[5:45, 155:160] == 3).mean() > 0.9    # the strip of wall
    assert (best[10:110, 10:140] == OTHER).mean() > 0.95  # the front
    (old,) = find_walls(cloud, gravity, behind_min_area_m2=1.0)
    assert abs(old.planes[0][3] - 1.5) < 0.03
    # A small box 0.5 m before the wall, mid-height, stays out of the wall's planes.
    cloud, gravity = _wall_scene([(slice(50, 70), slice(70, 85), 2.5)])
    (wall,) = find_walls(cloud, gravity)
    assert [round(float(p[3]), 1) for p in wall.planes] == [3.0]


def test_a_strip_of_wall_beside_a_wardrobe_is_wall():
    # Synthetic room 14: a wardrobe's front (dropped as furniture: the back wall crosses
    # it) fills the right half of the view; the wall it stands against shows as two
    # strips, beside it and over its top, 0.15 m^2 in all: too small a plane alone, but
    # behind the front, so the wall of that direction.
    import numpy as np

    from pcseg.structure import find_walls, geometric_unaries

    sf, features, gravity = _synthetic_view(14)
    wall = (sf.classes == 3) & features.valid
    ids, counts = np.unique(sf.instances[wall], return_counts=True)
    strip = wall & (sf.instances == ids[counts.argmin()])
    assert 1000 < strip.sum() < 3000
    walls = find_walls(features, gravity)
    old = find_walls(features, gravity, behind_min_area_m2=1.0)
    assert len(walls) == len(old) + 1
    best = geometric_unaries(features, gravity, walls).argmin(axis=2)
    assert (best[strip] >= 3).mean() > 0.8
    assert (geometric_unaries(features, gravity, old).argmin(axis=2)[strip] >= 3).mean() < 0.2
    other = (sf.classes == 4) & features.valid
    assert (best[other] < 3).mean() > 0.97  # the wardrobe and the chests stay off the walls


def test_two_walls_at_30_degrees_are_two_directions():
    # Synthetic room 107 (a polygonal room): two walls 32 degrees apart, the weaker one's
    # azimuth peak within reach of the stronger one's flank but separated from it by a
    # valley of the histogram: it is a wall direction of its own, and its pixels wall.
    from pcseg.structure import find_walls, geometric_unaries

    sf, features, gravity = _synthetic_view(107)
    walls = find_walls(features, gravity)
    old = find_walls(features, gravity, peak_dip=0.0)
    assert len(walls) == len(old) + 1
    angles = sorted(angle_deg(a.direction, b.direction) for a in walls for b in walls
                    if a is not b)
    assert 25 < angles[0] < 40  # the new direction is about 30 degrees from another
    wall = (sf.classes == 3) & features.valid
    best = geometric_unaries(features, gravity, walls).argmin(axis=2)
    before = geometric_unaries(features, gravity, old).argmin(axis=2)
    assert (best[wall] >= 3).mean() > 0.97
    assert (before[wall] >= 3).mean() < 0.9
    other = (sf.classes == 4) & features.valid
    assert (best[other] < 3).mean() > (before[other] < 3).mean() - 0.01


def test_the_strip_of_wall_behind_three_pieces_of_furniture_is_found():
    # Synthetic room 132: in one direction a tall cupboard's side, a chest's front and a
    # box's face are the three large planes; the wall they stand against shows as a
    # strip 0.1 m^2 between them, 0.4 m behind the side. The attempts left after the
    # large planes still look for it, so the side is furniture and the strip wall.
    import numpy as np

    from pcseg.structure import find_walls, geometric_unaries

    sf, features, gravity = _synthetic_view(132)
    walls = find_walls(features, gravity)
    best = geometric_unaries(features, gravity, walls).argmin(axis=2)
    wall = (sf.classes == 3) & features.valid
    other = (sf.classes == 4) & features.valid
    ids, counts = np.unique(sf.instances[wall], return_counts=True)
    strip = wall & (sf.instances == ids[counts.argmin()])
    assert (best[strip] >= 3).mean() > 0.8
    assert (best[other] < 3).mean() > 0.97
    old = find_walls(features, gravity, behind_min_area_m2=1.0)
    assert (geometric_unaries(features, gravity, old).argmin(axis=2)[other] < 3).mean() < 0.8
