"""Driving by a route model alone: each turn taken re-anchors the model's place along the
route to where the teach run took that turn (select7's branch: library-2 seed 1 and
wards-1 seed 3 reached their later turns 1.3-2.1 m off the teach run's path)."""

from __future__ import annotations

import math

import numpy as np

from lowres_nav.network.classifier import label_actions, train
from lowres_nav.network.follower import FollowerConfig, RouteFollower

from .test_follower_rules import DT, V, Drive, frame
from .test_model_cue import TURN_AT, _teach_left_turn, _x_junction_by


def _leg(start, heading: float, metres: float) -> np.ndarray:
    n = int(metres / (V * DT))
    k = np.arange(1, n + 1)[:, None] * V * DT
    xy = np.asarray(start[:2]) + k * np.array([math.cos(heading), math.sin(heading)])
    return np.concatenate([xy, np.full((n, 1), heading)], axis=1)


def _turn(at, frm: float, to: float) -> np.ndarray:
    th = np.linspace(frm, to, 61)[1:]
    return np.stack([np.full(60, at[0]), np.full(60, at[1]), th], axis=1)


def _teach_two_lefts():
    """8 m, left in place, 6 m, left in place, 4 m: the teach run's turns at 8 m and
    14 m of path."""
    a = np.concatenate([[[0.0, 0.0, 0.0]], _leg((0, 0), 0.0, 8.0)])
    b = _turn(a[-1], 0.0, math.pi / 2)
    c = _leg(a[-1], math.pi / 2, 6.0)
    d = _turn(c[-1], math.pi / 2, math.pi)
    e = _leg(c[-1], math.pi, 4.0)
    odom = np.concatenate([a, b, c, d, e])
    labels = label_actions(odom[:, 0], odom[:, 1], odom[:, 2])
    return train(np.stack([frame()] * len(odom)), labels, odom, prototypes=60)


def _drive(model, metres: float, x0: float = 0.0) -> None:
    for k in range(int(metres / (V * DT))):
        model.predict(frame(), (x0 + k * V * DT, 0.0, 0.0))


def test_a_turn_taken_sets_the_place_to_the_taught_turns():
    model = _teach_two_lefts()
    _drive(model, 9.5)  # the turn taken 1.5 m further on than the teach run's
    assert abs(model.odometry_m - 9.5) < 0.05
    assert model.anchor_turn("right") is None  # no right turn taught: left as it was
    before, after = model.anchor_turn("left")
    assert abs(before - 9.5) < 0.05 and abs(after - 8.0) < 0.05
    assert abs(model.odometry_m - 8.0) < 0.05
    # the second left, 6 m on: the next taught left, not the one anchored to already
    for k in range(int(5.0 / (V * DT))):
        model.predict(frame(), (9.5, k * V * DT, math.pi / 2))
    before, after = model.anchor_turn("left")
    assert abs(before - 13.0) < 0.05 and abs(after - 14.0) < 0.05
    # and none left after it
    assert model.anchor_turn("left") is None


def test_a_turn_far_from_any_taught_one_does_not_move_the_place():
    model = _teach_two_lefts()
    _drive(model, 4.0)  # 4 m short of the first taught left (within_m 3)
    assert model.anchor_turn("left") is None
    assert abs(model.odometry_m - 4.0) < 0.05
    model.reset()
    _drive(model, 4.0)
    assert model.anchor_turn("left", within_m=4.5) is not None


def test_the_follower_anchors_the_model_at_the_turn_it_took():
    """An X whose centre the drive reaches 1.6 m further on than the teach run turned
    (the model's turn voted on the approach wins there): after the turn the model's place
    is the taught turn's, so its path (and its route's end) counts from there."""
    model = _teach_left_turn()
    d = _x_junction_by(model, approach_m=7.0, settled=True)  # the X's centre ~9.6 m
    assert d.f.taken == ["left"]
    turned = [e for e in d.f.events if e.get("junction") == "turned"]
    assert turned and turned[0]["s_m"] > TURN_AT + 1.4
    assert abs(turned[0]["model_place_m"][1] - TURN_AT) < 0.05
    s_turn = turned[0]["s_m"]
    d.drive(1.0, frame())
    assert abs(model.odometry_m - (TURN_AT + d.f._s - s_turn)) < 0.1


def test_no_anchor_with_instructions():
    model = _teach_left_turn()
    d = Drive(["left"])
    d.f = RouteFollower(d.nav, ["left"], FollowerConfig(side_percept="step"), model=model)
    d.drive(7.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    for _ in range(900):
        d.step(frame())
        if d.f.taken and d.f.state == "follow":
            break
    assert d.f.taken == ["left"]
    assert all("model_place_m" not in e for e in d.f.events)
    assert model.odometry_m > TURN_AT + 1.4


def test_the_learnbench_replay_anchors_as_the_follower_does():
    """learnbench.model_answers (what the model said at each decision, replayed on the
    recorded frames) re-anchors at each turn taken, so it tells what the follower was
    told: the drive turned 1.5 m late, 4 m on the taught second left is still 2 m ahead
    (unanchored, the odometry's place put it 0.5 m ahead: "left")."""
    from lowres_nav.network.learnbench import model_answers

    model = _teach_two_lefts()
    a = np.concatenate([[[0.0, 0.0, 0.0]], _leg((0, 0), 0.0, 9.5)])
    b = _turn(a[-1], 0.0, math.pi / 2)
    c = _leg(a[-1], math.pi / 2, 4.1)
    odom = np.concatenate([a, b, c])
    frames = np.stack([frame()] * len(odom))
    events = [{"s_m": 9.5, "junction": "turned", "action": "left", "sides": ["left"]},
              {"s_m": 13.5, "junction": "passed", "action": "forward", "sides": ["right"]}]
    got = model_answers(model, frames, odom, events)
    # (at the late turn itself the match is past the taught one: the follower's recall
    # of the turn voted on the approach decided there)
    assert [g["model"] for g in got] == ["forward", "forward"]
    model.reset()
    assert model_answers(model, frames, odom, events[1:])[0]["model"] == "left"
