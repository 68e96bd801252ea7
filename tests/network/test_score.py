"""Diagnosing a route that was not completed (`network.score.diagnose_route`): true
junction visits on a constructed straight path against the follower's decisions."""

from lowres_nav.network.score import describe_diagnosis, diagnose_route, path_lengths

# a straight path along x, one pose per 0.1 m: frame i is at s = 0.1 i m
POSES = [(0.1 * i, 0.0, 0.0) for i in range(400)]
PATH = path_lengths(POSES)


def _visit(name, s_in, s_out, action):
    return {"junction": name, "kind": "X", "frame_in": round(10 * s_in),
            "frame_out": round(10 * s_out), "from": "west", "to": "east", "action": action}


def _used(s_m, action, kind="passed"):
    return {"s_m": s_m, "junction": kind, "action": action, "sides": ["left"]}


def _route(instructions, visits, completed=False, beyond=5.0):
    return {"instructions": instructions, "passages": visits, "completed": completed,
            "taken": [v["action"] for v in visits], "beyond_last_m": beyond}


J0 = _visit("J0", 2.0, 4.0, "forward")  # decisions belong to it from 2.5 m before to 1.5 after


def test_path_lengths_add_up():
    assert PATH[0] == 0.0 and abs(PATH[-1] - 39.9) < 1e-9


def test_a_completed_route_has_no_diagnosis():
    r = _route(["forward"], [J0], completed=True)
    assert diagnose_route(r, [_used(4.5, "forward")], PATH, False) is None


def test_a_forward_passed_uncounted_makes_the_next_junction_wrong():
    visits = [J0, _visit("J1", 10.0, 12.0, "forward")]
    # the follower counted only J1, with the route's first instruction (forward)
    d = diagnose_route(_route(["forward", "left"], visits), [_used(12.5, "forward")], PATH,
                       False)
    assert d["cause"] == "uncounted forward" and d["uncounted"] == "J0"
    assert d["junction"] == "J1" and d["instructed"] == "left" and d["took"] == "forward"
    assert "uncounted forward at J0" in describe_diagnosis(d)


def test_an_instruction_used_between_junctions_is_an_extra_count():
    visits = [J0, _visit("J1", 10.0, 12.0, "left")]
    events = [_used(4.5, "forward"), _used(7.0, "forward"), _used(11.0, "left", "turned")]
    d = diagnose_route(_route(["forward", "forward", "left"], visits), events, PATH, False)
    assert d["cause"] == "extra count" and d["at_m"] == [7.0] and d["junction"] == "J1"


def test_a_junction_driven_through_where_a_turn_was_due_is_a_missed_turn():
    visits = [J0, _visit("J1", 10.0, 12.0, "forward")]
    d = diagnose_route(_route(["forward", "left"], visits), [_used(4.5, "forward")], PATH,
                       True)
    assert d["cause"] == "missed turn" and d["junction"] == "J1" and d["collision"]
    assert describe_diagnosis(d).endswith("[collided]")


def test_the_instructed_turn_decided_but_not_driven_is_a_wrong_branch():
    visits = [J0, _visit("J1", 10.0, 12.0, "forward")]
    events = [_used(4.5, "forward"), _used(11.0, "left", "turned")]
    d = diagnose_route(_route(["forward", "left"], visits), events, PATH, False)
    assert d["cause"] == "wrong branch" and d["decided"] == "left" and d["at_m"] == 11.0


def test_decisions_outside_a_visits_window_do_not_belong_to_it():
    # a turn used 3 m before the square is not this junction's decision but one between
    visits = [J0, _visit("J1", 10.0, 12.0, "forward")]
    events = [_used(4.5, "forward"), _used(7.0, "left", "turned")]
    d = diagnose_route(_route(["forward", "left"], visits), events, PATH, False)
    assert d["cause"] == "extra count" and d["at_m"] == [7.0]
    # 2 m before it, it is
    events = [_used(4.5, "forward"), _used(8.0, "left", "turned")]
    d = diagnose_route(_route(["forward", "left"], visits), events, PATH, False)
    assert d["cause"] == "wrong branch"


def test_endings():
    two = [J0, _visit("J1", 10.0, 12.0, "forward")]
    d = diagnose_route(_route(["forward"], two), [_used(4.5, "forward")], PATH, False)
    assert d["cause"] == "past the end" and d["junction"] == "J1"
    # more instructions used than junctions visited: the route ended early
    d = diagnose_route(_route(["forward", "forward"], [J0]),
                       [_used(4.5, "forward"), _used(7.0, "forward")], PATH, False)
    assert d["cause"] == "extra count" and d["junction"] is None and d["at_m"] == [7.0]
    assert "ended early" in describe_diagnosis(d)
    d = diagnose_route(_route(["forward", "forward"], [J0]), [_used(4.5, "forward")], PATH,
                       True)
    assert d["cause"] == "collision" and d["after_junctions"] == 1
    d = diagnose_route(_route(["forward", "forward"], [J0]), [_used(4.5, "forward")], PATH,
                       False, "time limit")
    assert d["cause"] == "short of the end" and d["stop_reason"] == "time limit"
    d = diagnose_route(_route(["forward"], [J0], beyond=0.6), [_used(4.5, "forward")], PATH,
                       False)
    assert d["cause"] == "short of the end" and d["beyond_last_m"] == 0.6
