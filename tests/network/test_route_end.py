"""Driving by a route model alone: the drive stops where the model's teach run ended."""

from __future__ import annotations

import math

import numpy as np

from lowres_nav.network.classifier import train
from lowres_nav.network.follower import FollowerConfig, RouteFollower

from .test_follower_rules import DT, V, Drive, _junction_right_only, _run_until_handback, frame


def _straight_model(metres: float):
    """A model taught on a straight corridor of ``metres`` (the follower's constructed
    frames at its speed)."""
    n = int(metres / (V * DT)) + 1
    frames = np.stack([frame()] * n)
    odom = np.stack([np.arange(n) * V * DT, np.zeros(n), np.zeros(n)], axis=1)
    return train(frames, ["forward"] * (n - 20) + [""] * 20, odom, prototypes=8)


def _drive(model, metres: float) -> Drive:
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=model)
    d.drive(metres, frame())
    return d


def test_the_model_alone_stops_at_its_routes_end():
    model = _straight_model(6.0)
    assert abs(model.end_m - 6.0) < 0.02
    d = _drive(model, 9.0)
    assert d.f.finished and d.f.state == "done"
    moving = [r for r in d.recs if r.v > 0]
    # stopped end_margin_m short of the teach run's end, not driven on to the 9 m
    assert abs(d.x - (model.end_m - model.end_margin_m)) < 0.05
    assert len(moving) < len(d.recs) and d.recs[-1].v == 0.0


def test_a_model_whose_end_is_not_known_drives_on():
    model = _straight_model(6.0)
    model.end_m = float("nan")
    d = _drive(model, 9.0)
    assert not d.f.finished and d.recs[-1].v > 0
    # with instructions the model's end does not end the route either
    model = _straight_model(6.0)
    d = Drive(["forward"])
    d.f = RouteFollower(d.nav, ["forward"], FollowerConfig(side_percept="step"), model=model)
    d.drive(9.0, frame())
    assert not d.f.finished


def test_a_model_turn_to_the_side_not_seen_is_looked_at_as_an_instructed_one():
    """Driving by a model alone, a junction with only its right side seen and the model
    saying "left" (its teach run turned left there): the follower looks left from the
    centre, as it does for an instructed "left", instead of driving on."""
    n = int(12.0 / (V * DT)) + 1
    odom = np.stack([np.arange(n) * V * DT, np.zeros(n), np.zeros(n)], axis=1)
    for look, taken, turn in ((lambda dth: frame(ahead=6), ["left"], math.pi / 2),
                              (lambda dth: frame(ahead=6) if abs(dth) < 0.1
                               else frame(ahead=0), [], 0.0)):
        # a model keeps its place along the route: a fresh one for each drive
        model = train(np.stack([frame()] * n), ["left"] * n, odom, prototypes=8)
        d = Drive([])
        d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=model)
        _junction_right_only(d)
        turned = _run_until_handback(d, look)
        assert d.f.taken == taken and abs(turned - turn) < 0.05


def test_a_one_sided_stop_asks_the_model_as_a_junction_does():
    """Driving by a model alone, a stop with only the left side seen: a model saying
    "right" (its teach run turned right at a T reached from its stem) makes the follower
    look right and turn there; a model saying "forward" turns into the seen side as a
    corner, without a look."""
    from .test_follower_rules import _approach_with_left_opening

    n = int(12.0 / (V * DT)) + 1
    odom = np.stack([np.arange(n) * V * DT, np.zeros(n), np.zeros(n)], axis=1)
    # a T from its stem: a corridor both ways (the seen side is looked at too)
    right = lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1 else frame(ahead=0)
    left = lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)
    for label, look, taken, turn, peeked in (("right", right, ["right"], -math.pi / 2, True),
                                              ("forward", left, [], math.pi / 2, False)):
        model = train(np.stack([frame()] * n), [label] * n, odom, prototypes=8)
        d = Drive([])
        d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=model)
        _approach_with_left_opening(d)
        turned = d.stop_at_end(look, frames=900)
        assert d.f.taken == taken and abs(turned - turn) < 0.05
        assert any("peek" in e for e in d.f.events) == peeked
