"""World files: parsing, the wall boundary of joined corridors, ground truth."""

from __future__ import annotations

import math

import pytest

from lowres_nav.errors import InputError, UsageError
from lowres_nav.sim.world import builtin_worlds, load_world, parse_world

REQUIRED = {"straight", "side-lights", "dim", "no-lights", "textureless", "l-turn", "t-junction",
            "facing-wall", "near-wall", "distractor", "glass-door", "loop"}


def _seg(name, start, end, width=2.0, **extra):
    return {"name": name, "start": list(start), "end": list(end), "width": width, **extra}


def _world(segments, **top):
    data = {"segments": segments, "goal": {"distance_m": 5.0}}
    data.update(top)
    return parse_world(data, "test.toml")


def test_every_required_world_ships_and_loads():
    names = set(builtin_worlds())
    assert REQUIRED <= names
    for name in names:
        w = load_world(name)
        assert w.description
        assert w.expected in ("ok", "known-failure")
        assert w.inside(w.start_pose[0], w.start_pose[1])
        # physically sensible corridors: 1.6-2.6 m wide (most 2 m; museum's gallery
        # 2.6 m), 2.5-3 m ceiling, camera 0.3-0.5 m
        assert all(1.6 <= s.width <= 2.6 for s in w.segments)
        assert 2.5 <= w.ceiling_m <= 3.0
        assert 0.3 <= w.camera.height_m <= 0.5
        assert 60.0 <= w.camera.hfov_deg <= 70.0
    assert load_world("distractor").expected == "known-failure"
    assert load_world("glass-door").expected == "known-failure"


def test_straight_corridor_walls_are_its_rectangle():
    w = _world([_seg("A", (0, 0), (10, 0))])
    walls = sorted((w.p0, w.p1, w.kind) for w in w.walls)
    assert walls == sorted([((0.0, -1.0), (10.0, -1.0), "side"), ((0.0, 1.0), (10.0, 1.0), "side"),
                            ((0.0, -1.0), (0.0, 1.0), "cap"), ((10.0, -1.0), (10.0, 1.0), "cap")])
    # normals point into the corridor
    for wall in w.walls:
        mx, my = (wall.p0[0] + wall.p1[0]) / 2, (wall.p0[1] + wall.p1[1]) / 2
        assert w.inside(mx + 0.01 * wall.normal[0], my + 0.01 * wall.normal[1])


def test_l_turn_joint_is_closed_with_a_clean_corner():
    w = _world([_seg("A", (0, 0), (10, 0)), _seg("B", (10, 0), (10, 8))])
    total = sum(wall.length for wall in w.walls)
    # outer boundary 11 + 9 + ... : perimeter of the L-shaped union
    # A rect x 0..11, y -1..1 ; B rect x 9..11, y -1..8 -> L polygon perimeter
    assert total == pytest.approx(11 + 9 + 2 + 7 + 9 + 2, abs=1e-9)
    # the corner square beyond the joint is free space, the outside is not
    assert w.inside(10.8, -0.8)
    assert not w.inside(8.5, 1.5)
    # looking down A from its start, the wall ahead is the outer corner wall at x = 11
    assert w.ray_distance(1.0, 0.0, 0.0) == pytest.approx(10.0)
    assert w.ray_distance(10.0, 0.0, math.pi / 2) == pytest.approx(8.0)


def test_t_junction_leaves_the_bar_open_both_ways():
    w = _world([_seg("stem", (0, 0), (12, 0)), _seg("bar", (12, -8), (12, 8))])
    assert w.ray_distance(11.9, 0.0, math.pi / 2) == pytest.approx(8.0)
    assert w.ray_distance(11.9, 0.0, -math.pi / 2) == pytest.approx(8.0)
    assert w.ray_distance(1.0, 0.0, 0.0) == pytest.approx(12.0)  # far wall of the bar at x = 13


def test_loop_has_inner_and_outer_walls():
    w = load_world("loop")
    # a closed loop: going round, every heading hits a wall and the block in the
    # middle is not free space
    assert not w.inside(8.0, 5.0)
    assert w.inside(8.0, 0.0) and w.inside(16.0, 5.0) and w.inside(8.0, 10.0)
    inner = [wall for wall in w.walls if 1.0 <= wall.p0[0] <= 15.0 and 1.0 <= wall.p0[1] <= 9.0]
    assert inner, "the inner block must have walls"


def test_landmarks_are_doors_with_world_coordinates_and_side():
    w = load_world("straight")
    lms = w.landmarks
    assert len(lms) == 6
    assert [lm.id for lm in lms] == list(range(6))
    for lm in lms:
        assert lm.kind == "door"
        assert lm.side in ("left", "right")
        assert lm.x == pytest.approx(lm.at_m)  # segment starts at the origin along +x
        assert lm.y == pytest.approx(1.0 if lm.side == "left" else -1.0)
    truth = w.to_dict()
    assert len(truth["landmarks"]) == 6 and truth["landmarks"][0]["side"] == "left"
    # distractors are not landmarks
    d = load_world("distractor")
    assert all(f.kind == "door" for f in d.landmarks)
    assert any(f.kind == "lit-box" for f in d.features)


def test_lights_rows_off_and_absent():
    seg = _seg("A", (0, 0), (20, 0), lights=[{"first_m": 1.0, "spacing_m": 2.0, "off": [1],
                                               "absent": [2]},
                                              {"offset_m": 0.6, "count": 3}])
    w = _world([seg])
    centre = [li for li in w.lights if li.row == 0.0]
    assert [li.index for li in centre][:3] == [0, 1, 3]
    assert [li.on for li in centre][:2] == [True, False]
    assert all(li.x + li.size_x / 2 <= 20.0 for li in centre)  # all inside the segment
    side = [li for li in w.lights if li.row == 0.6]
    assert len(side) == 3 and all(li.y == pytest.approx(0.6) for li in side)


@pytest.mark.parametrize("data, message", [
    ({"segments": [{"start": [0, 0], "end": [5, 5]}], "goal": {"distance_m": 1}}, "axis-aligned"),
    ({"segments": [{"start": [0, 0], "end": [5, 0], "colour": 1}], "goal": {"distance_m": 1}},
     "unknown key 'colour'"),
    ({"segments": [{"start": [0, 0], "end": [5, 0]}]}, "goal"),
    ({"segments": [{"start": [0, 0], "end": [5, 0]}], "goal": {"distance_m": 1},
      "robot": {"start": [2, 3, 0]}}, "not inside"),
    ({"segments": [{"start": [0, 0], "end": [5, 0], "width": -1}], "goal": {"distance_m": 1}},
     "'width' must be > 0"),
    ({"segments": [], "goal": {"distance_m": 1}}, "at least one"),
    ({"segments": [{"start": [0, 0], "end": [5, 0]}], "goal": {"distance_m": 1},
      "appearance": {"wall": {"style": "shiny"}}}, "style must be"),
])
def test_bad_worlds_are_rejected_with_the_key(data, message):
    with pytest.raises(InputError, match=message):
        parse_world(data, "bad.toml")


def test_load_world_by_path_and_unknown_name(tmp_path):
    p = tmp_path / "mini.toml"
    p.write_text('name = "mini"\n[goal]\ndistance_m = 2.0\n[[segments]]\nstart = [0, 0]\n'
                 'end = [6, 0]\n', encoding="utf-8")
    assert load_world(p).name == "mini"
    with pytest.raises(UsageError, match="unknown world"):
        load_world("no-such-world")
    with pytest.raises(InputError, match="not found"):
        load_world(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [", encoding="utf-8")
    with pytest.raises(InputError, match="not valid TOML"):
        load_world(bad)
