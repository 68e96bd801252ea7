"""The measurement helpers of lowres_nav.network.learnbench on constructed trajectories."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lowres_nav.network.classifier import select_route
from lowres_nav.network.learnbench import alone_runs, ceiling, shared_along, shared_frames


def _path(n=100, y=0.0, heading=0.0):
    x = np.arange(n) * 0.05
    return np.stack([x, np.full(n, y), np.full(n, heading)], axis=1)


def test_ceiling_takes_the_teach_label_of_the_nearest_pose():
    teach = _path()
    labels = ["forward"] * 50 + ["left"] * 10 + ["forward"] * 39 + [""]
    second = _path() + np.array([0.05, 0.1, 0.0])  # one frame on, 0.1 m aside
    got = ceiling(teach, labels, second)
    assert got[49:59] == ["left"] * 10
    assert got[:49] == ["forward"] * 49 and got[59:] == ["forward"] * 41  # "" as forward


def test_shared_frames_need_the_same_place_and_heading():
    a = _path()
    same = _path(y=0.3)
    other_way = _path(y=0.0, heading=math.pi)
    far = _path(y=2.0)
    assert shared_frames(a, [same]).all()
    assert not shared_frames(a, [other_way]).any()
    assert not shared_frames(a, [far]).any()


def test_shared_along_also_needs_the_same_path_length():
    """Another route that reaches the same corridor only after a 5 m detour is not the
    same route there: the path length along the route tells them apart."""
    a = _path()  # 5 m east from the origin
    assert shared_along(a, _path(y=0.3)).all()
    detour = np.concatenate([np.stack([np.zeros(100), -5 + np.arange(100) * 0.05,
                                       np.full(100, math.pi / 2)], axis=1), a])
    assert not shared_along(a, detour).any()
    assert shared_frames(a, [detour]).all()  # by place and heading alone: shared


def test_selection_from_the_start_sums_the_costs():
    costs = np.array([[1.0, 1.0, 4.0, 4.0, 4.0],
                      [2.0, 2.0, 1.0, 1.0, 1.0]])
    # model 0 fits the first frames, model 1 the rest: chosen once its sum is less
    assert select_route(costs).tolist() == [0, 0, 1, 1, 1]


def test_alone_runs_are_completed_when_they_repeat_the_taught_branches(tmp_path):
    for seed, taken, hits, stop in ((2, ["left", "right"], 0, "route done"),
                                    (3, ["left", "right", "forward"], 0, "route done"),
                                    (4, ["left", "right"], 1, "collision"),
                                    (5, ["left", "right"], 0, "time limit")):
        d = tmp_path / f"r-alone-s{seed}"
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({
            "route": {"taken": taken}, "collisions": hits, "stop_reason": stop,
            "final_pose": [3.0, 4.0, 0.0]}))
    runs = alone_runs(tmp_path, "r", ["left", "right"], teach_end=(0.0, 0.0))
    # one junction too many (drove past the route's end), a collision, never ended
    assert [r["completed"] for r in runs] == [True, False, False, False]
    assert runs[0]["end_error_m"] == 5.0


def test_a_traversal_is_scored_up_to_where_it_left_the_taught_route():
    from lowres_nav.network.learnbench import on_route_frames

    route = {"passages": [{"action": "left", "frame_in": 100},
                          {"action": "forward", "frame_in": 400},
                          {"action": None, "frame_in": 900}]}  # still inside at the end
    assert on_route_frames(route, ["left", "forward"], 1000) == (1000, 2)
    assert on_route_frames(route, ["left", "right"], 1000) == (400, 1)  # another branch
    assert on_route_frames(route, ["left"], 1000) == (400, 1)  # past the route's end
    assert on_route_frames(route, ["right"], 1000) == (100, 0)  # wrong at the first
    assert on_route_frames({"passages": []}, ["left"], 1000) == (1000, 0)


def test_model_answers_replay_the_model_to_each_decision(rng):
    from lowres_nav.network.classifier import train
    from lowres_nav.network.learnbench import model_answers

    from .test_classifier import _toy_route

    frames, labels, odom = _toy_route(rng)  # left at place 4 (1.6-2.0 m), right at place 8
    model = train(frames, labels, odom, prototypes=24)
    events = [{"s_m": 0.2, "junction": "passed", "action": "forward"},  # 1.2 m before
              {"s_m": 1.7, "junction": "turned", "action": "left", "sides": ["left"]},
              {"s_m": 1.7, "note": "not a decision"},
              {"s_m": 3.3, "junction": "passed", "action": "forward", "sides": ["right"]}]
    got = model_answers(model, frames, odom, events)
    assert [g["model"] for g in got] == ["forward", "left", "right"]
    assert got[2]["sides"] == ["right"] and got[0]["sides"] is None


def test_approach_frames_are_the_turn_labels_before_the_robot_turns():
    from lowres_nav.network.classifier import label_actions
    from lowres_nav.network.learnbench import approach_frames, turn_scores

    from .test_classifier import left_turn_path

    x, y, th = left_turn_path()  # corner at frame 200, 1 cm a frame, 30-frame turn
    truth = np.stack([x, y, th], axis=1)
    labels = label_actions(x, y, th)
    ap = approach_frames(labels, truth)
    # the 0.5 m before the corner and the turn's first 15 deg (5 of its 30 frames)
    assert np.nonzero(ap)[0].tolist() == list(range(150, 206))
    # only turns taken at a junction (not the centring's swings, which the rule labels too)
    at = [{"junction": "J", "action": "left", "frame_in": 190, "frame_out": 240}]
    assert np.array_equal(approach_frames(labels, truth, at), ap)
    assert not approach_frames(labels, truth, [dict(at[0], action="right")]).any()
    assert not approach_frames(labels, truth, []).any()
    pred = ["forward"] * 175 + ["left"] * (len(labels) - 175)  # says left 0.25 m late ...
    sc = turn_scores(pred, labels, ap)
    assert sc["left"]["approach_frames"] == 56
    assert sc["left"]["approach_recall"] == pytest.approx(31 / 56)
    # ... and keeps saying it after the turn: precision counts those as wrong
    said = sum(p == "left" for p, lab in zip(pred, labels) if lab)
    hit = sum(p == lab == "left" for p, lab in zip(pred, labels))
    assert sc["left"]["precision"] == pytest.approx(hit / said) and hit / said < 0.5
    assert sc["right"]["approach_frames"] == 0 and math.isnan(sc["right"]["approach_recall"])


def test_selection_counts_sure_frames_and_where_they_became_sure():
    """Two routes that share their first 100 frames: the from-start choice there is a
    guess (counted over all frames, not over the distinguishable ones, and never sure);
    after, right and sure about 17 frames after they part."""
    from dataclasses import dataclass

    from lowres_nav.network.learnbench import selection

    from .test_classifier import _diverging_costs

    costs = _diverging_costs()[:2]

    @dataclass
    class Fake:
        row: int

        def route_costs(self, frames, odom):
            return costs[self.row]

    @dataclass
    class Run:
        frames: np.ndarray
        odom: np.ndarray

    run = Run(np.zeros((160, 24, 32)), _path(160))
    shared = np.zeros((1, 160), bool)
    shared[0, :100] = True  # route b's teach run was on the same path
    res = selection({"a": Fake(0), "b": Fake(1)}, {"a": [run]}, {"a": [shared]}, True,
                    deadband=0.0)  # every difference counts: sure 17 frames after apart
    fs = res["from_start"]
    assert fs["windows"] == 160 and fs["exclusive_windows"] == 60
    assert fs["exclusive_correct"] == 60 and fs["sure_precision"] == 1.0
    assert fs["sure"] == fs["sure_correct"] and 40 <= fs["sure"] <= 46
    b = res["became_sure"][0]
    assert b["apart_frame"] == 100 and 14 <= b["delay_frames"] <= 19
    assert b["sure_right"] is True and res["whole"] == {"a": ["a"]}
    assert res["forget_0.99"]["sure_precision"] == 1.0
    # with the dead band (1.0): 0.2 a frame for 20 frames, then 1.5: sure some 31 frames on
    res = selection({"a": Fake(0), "b": Fake(1)}, {"a": [run]}, {"a": [shared]}, True,
                    deadband=1.0)
    assert 28 <= res["became_sure"][0]["delay_frames"] <= 34


def test_only_routes_in_one_world_can_share_a_corridor():
    from lowres_nav.network.learnbench import _world_of

    assert _world_of("campus-4") == _world_of("campus-1") == "campus"
    assert _world_of("school-2") == "school" != _world_of("wards-1")


def _teach_summary(folder, completed):
    folder.mkdir(parents=True)
    route = {"instructions": ["left", "right"], "completed": completed,
             "taken": ["left", "right"] if completed else ["left", "left"]}
    (folder / "summary.json").write_text(json.dumps({"route": route}))


def test_teach_run_retries_the_next_seed_until_one_completes(tmp_path):
    from lowres_nav.network.learnbench import teach_run

    outcomes = {0: False, 1: False, 2: True, 3: True}
    driven = []

    def drive(folder, seed):
        driven.append(seed)
        _teach_summary(folder, outcomes[seed])

    t = teach_run(tmp_path, "r", drive, tries=4)
    assert driven == [0, 1, 2]  # stops at the first that completed
    assert t["seed"] == 2 and t["dir"] == "r-s2"
    assert [(x["seed"], x["completed"]) for x in t["tried"]] == [(0, False), (1, False),
                                                                  (2, True)]
    assert "did not complete" in t["tried"][0]["why"]
    # a second call drives nothing: the recorded runs are looked at again
    assert teach_run(tmp_path, "r", drive, tries=4)["seed"] == 2 and driven == [0, 1, 2]


def test_teach_run_is_bounded_and_needs_a_drive_for_missing_seeds(tmp_path):
    from lowres_nav.network.learnbench import teach_run

    driven = []

    def drive(folder, seed):
        driven.append(seed)
        _teach_summary(folder, False)

    t = teach_run(tmp_path, "r", drive, tries=3)
    assert driven == [0, 1, 2] and t["seed"] is None and t["dir"] is None
    assert len(t["tried"]) == 3
    # without a drive (no --record) the search stops at the first missing seed
    _teach_summary(tmp_path / "q-s0", False)
    _teach_summary(tmp_path / "q-s2", True)
    t = teach_run(tmp_path, "q", None, tries=4)
    assert t["seed"] is None and [x["seed"] for x in t["tried"]] == [0]
    _teach_summary(tmp_path / "q-s1", True)
    assert teach_run(tmp_path, "q", None, tries=4)["dir"] == "q-s1"


def _passage(j, action, frame_in, frame_out, kind="X"):
    return {"junction": j, "kind": kind, "frame_in": frame_in, "frame_out": frame_out,
            "action": action}


def test_failure_cause_tells_the_model_from_the_follower():
    from lowres_nav.network.learnbench import failure_cause

    taught = ["forward", "left"]
    frame_of = int  # s_m in frames, for the test
    route = {"passages": [_passage("J1", "forward", 100, 140), _passage("J2", "right", 300, 340)]}

    def answers(model, kind="turned", action="right", at=320):
        return [{"s_m": 120, "junction": "passed", "action": "forward", "model": "forward"},
                {"s_m": at, "junction": kind, "action": action, "model": model}]

    c = failure_cause(taught, route, answers("right"), frame_of, None, "route done")
    assert c["cause"] == "model" and c["junction"] == "J2" and c["index"] == 1
    assert (c["taught"], c["took"], c["model"]) == ("left", "right", "right")
    c = failure_cause(taught, route, answers("left"), frame_of, None, "route done")
    assert c["cause"] == "follower: other branch"
    c = failure_cause(taught, route, answers("left", "corner", "right"), frame_of, None, "")
    assert c["cause"] == "follower: not a junction" and c["decision"] == "corner"
    # the only decision near J2 lies well before it: the follower drove through
    c = failure_cause(taught, route, answers("left", at=200), frame_of, None, "")
    assert c["cause"] == "follower: no decision"
    # branches right, then a hit; a junction more; one fewer
    ok = {"passages": [_passage("J1", "forward", 100, 140), _passage("J2", "left", 300, 340)]}
    hit = {"t": 99.5, "x": 0.8, "y": 1.7}
    c = failure_cause(taught, ok, [], frame_of, hit, "collision")
    assert c["cause"] == "collision" and c["at"] == [0.8, 1.7]
    assert failure_cause(taught, ok, [], frame_of, None, "route done") is None
    more = {"passages": ok["passages"] + [_passage("J3", "forward", 500, 540)]}
    assert failure_cause(taught, more, [], frame_of, None, "route done")["cause"] == \
        "past the end"
    fewer = {"passages": ok["passages"][:1]}
    c = failure_cause(taught, fewer, [], frame_of, None, "time limit")
    assert c["cause"] == "stopped early" and c["stop_reason"] == "time limit"


def test_failure_cause_names_the_navigators_own_turn_after_the_taught_branch():
    """campus-4 seed 5 (main 05defbe): the model said "right" at the X, the follower
    turned right, the navigator stopped at a wall 0.3 m into the branch and its turning
    search turned the robot back into the main corridor; the true path went "forward".
    That is the navigator's own turn, not the follower's branch."""
    from lowres_nav.network.learnbench import failure_cause

    taught = ["forward", "right"]
    route = {"passages": [_passage("J1", "forward", 100, 140),
                          _passage("J2", "forward", 300, 420)]}
    answers = [{"s_m": 120, "junction": "passed", "action": "forward", "model": "forward"},
               {"s_m": 320, "junction": "peeked", "action": "right", "model": "right"}]
    c = failure_cause(taught, route, answers, int, None, "route done", own_turns=[380])
    assert c["cause"] == "navigator: own turn" and c["turn_frame"] == 380
    # a navigator turn before the decision, or none: the follower's branch, as before
    for own in ([250], []):
        c = failure_cause(taught, route, answers, int, None, "route done", own_turns=own)
        assert c["cause"] == "follower: other branch" and "turn_frame" not in c


def test_navigator_turns_are_the_turning_frames_the_follower_did_not_steer(tmp_path):
    from lowres_nav.network.learnbench import navigator_turns

    rows = ([("centering", "follow")] * 5 + [("turning", "turn")] * 6 +  # the follower's
            [("centering", "follow")] * 3 + [("turning", "follow")] * 2 +  # too short
            [("wall_stop", "follow")] + [("turning", "follow")] * 7 + [("centering", "follow")])
    (tmp_path / "frames.csv").write_text(
        "index,mode,route_state\n" + "".join(f"{i},{m},{s}\n" for i, (m, s) in
                                               enumerate(rows)), encoding="utf-8")
    assert navigator_turns(tmp_path) == [17]
    assert navigator_turns(tmp_path / "missing") == []


def test_model_at_replays_the_model_to_the_frames_asked(rng):
    from lowres_nav.network.classifier import train
    from lowres_nav.network.learnbench import model_answers, model_at

    n = 300
    odom = np.stack([np.arange(n) * 0.02, np.zeros(n), np.zeros(n)], axis=1)
    frames = rng.integers(0, 255, (n, 24, 32)).astype(np.uint8)
    labels = ["forward"] * 150 + ["left"] * 30 + ["forward"] * 120
    m = train(frames, labels, odom, prototypes=30)
    at = [20, 140, 160, 290]
    got = model_at(m, frames, odom, at)
    # the same as asking at decisions placed at those frames' path lengths
    events = [{"s_m": float(odom[i, 0]), "junction": "passed", "action": "forward"}
              for i in at]
    assert got == [a["model"] for a in model_answers(m, frames, odom, events)]
    assert got[0] == "forward" and "left" in got[1:3]


def test_one_route_gets_its_tables_and_no_selection():
    # selection needs two models: with one the table says so (it used to stack no arrays)
    from lowres_nav.network.learnbench import format_md
    text = format_md({"routes": {}, "selection": None, "left_out": {}})
    assert "Route selection: needs at least two route models." in text
