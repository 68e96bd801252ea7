"""Junction squares derived from the floor plan: kinds, branches, the [[junctions]] tables."""

from __future__ import annotations

import pytest

from lowres_nav.errors import InputError
from lowres_nav.sim.world import action_between, compass_of, load_world, parse_world


def _seg(name, start, end, width=2.0):
    return {"name": name, "start": list(start), "end": list(end), "width": width}


def _world(segments, **top):
    data = {"segments": segments, "goal": {"distance_m": 5.0}}
    data.update(top)
    return parse_world(data, "test.toml")


def test_cross_tee_and_corner_kinds_and_branches():
    w = _world([_seg("h", (0, 0), (20, 0)), _seg("x", (5, -6), (5, 6)),
                _seg("t", (12, 0), (12, 6)), _seg("c", (20, 0), (20, -5))])
    by_xy = {(j.x, j.y): j for j in w.junctions}
    assert by_xy[(5.0, 0.0)].kind == "X"
    assert set(by_xy[(5.0, 0.0)].branches) == {"east", "north", "west", "south"}
    assert by_xy[(12.0, 0.0)].kind == "T"
    assert set(by_xy[(12.0, 0.0)].branches) == {"east", "west", "north"}
    corner = by_xy[(20.0, 0.0)]
    assert corner.kind == "L" and set(corner.branches) == {"west", "south"}
    # the square is the overlap of the two corridors
    assert (corner.x0, corner.x1, corner.y0, corner.y1) == (19.0, 21.0, -1.0, 1.0)
    assert w.junction_at(5.5, 0.5).kind == "X" and w.junction_at(8.0, 0.0) is None


def test_a_single_corridor_has_no_junction_and_old_files_still_load():
    assert _world([_seg("a", (0, 0), (10, 0))]).junctions == []
    assert [j.kind for j in load_world("t-junction").junctions] == ["T"]
    assert [j.kind for j in load_world("loop").junctions] == ["L"] * 4


def test_network_worlds_have_the_promised_junctions():
    kinds = {name: sorted(j.kind for j in load_world(name).junctions)
             for name in ("campus", "wards", "crossings")}
    assert kinds["campus"] == ["L", "L", "T", "T", "X", "X"]
    assert kinds["wards"].count("X") >= 1 and kinds["wards"].count("T") >= 2
    assert kinds["crossings"] == ["X", "X"]
    truth = load_world("campus").to_dict()["junctions"]
    assert {"name", "x", "y", "square", "kind", "branches"} <= set(truth[0])


def test_junction_tables_name_and_check():
    segs = [_seg("h", (0, 0), (20, 0)), _seg("x", (5, -6), (5, 6))]
    w = _world(segs, junctions=[{"name": "hall", "at": [5.2, -0.4], "kind": "X"}])
    assert [j.name for j in w.junctions] == ["hall"]
    with pytest.raises(InputError, match="no junction"):
        _world(segs, junctions=[{"at": [15, 0]}])
    with pytest.raises(InputError, match="not 'T'"):
        _world(segs, junctions=[{"at": [5, 0], "kind": "T"}])
    with pytest.raises(InputError, match="unknown key"):
        _world(segs, junctions=[{"at": [5, 0], "size": 3}])


def test_compass_and_actions():
    assert compass_of(0.1) == "east" and compass_of(3.0) == "west" and compass_of(-1.4) == "south"
    assert action_between("east", "north") == "left"
    assert action_between("north", "east") == "right"
    assert action_between("south", "south") == "forward"
    assert action_between("west", "east") == "back"
