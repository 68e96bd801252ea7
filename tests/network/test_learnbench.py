"""The measurement helpers of lowres_nav.network.learnbench on constructed trajectories."""

from __future__ import annotations

import json
import math

import numpy as np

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
