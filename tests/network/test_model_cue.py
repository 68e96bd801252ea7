"""Driving by a route model alone: the model's turn is a junction cue when no opening
was seen (round 5: clinic-2's first X and wards-2's T were driven through undecided)."""

from __future__ import annotations

import math

import numpy as np

from lowres_nav.network.classifier import label_actions, train
from lowres_nav.network.follower import FollowerConfig, RouteFollower

from .test_follower_rules import DT, V, Drive, frame

TURN_AT = 8.0  # m along the corridor where the teach run turned left in place


def _teach_left_turn():
    """A teach run on the constructed corridor: ``TURN_AT`` m straight, a 90-degree left
    turn in place, 4 m on; labelled by the reference's rule from its poses."""
    n1 = int(TURN_AT / (V * DT)) + 1
    straight = np.stack([np.arange(n1) * V * DT, np.zeros(n1), np.zeros(n1)], axis=1)
    turn = np.stack([np.full(60, straight[-1, 0]), np.zeros(60),
                     np.linspace(0, math.pi / 2, 61)[1:]], axis=1)
    n2 = int(4.0 / (V * DT))
    on = np.stack([np.full(n2, straight[-1, 0]), np.arange(1, n2 + 1) * V * DT,
                   np.full(n2, math.pi / 2)], axis=1)
    odom = np.concatenate([straight, turn, on])
    labels = label_actions(odom[:, 0], odom[:, 1], odom[:, 2])
    return train(np.stack([frame()] * len(odom)), labels, odom, prototypes=40)


def test_turn_place_is_where_the_teach_run_turned():
    model = _teach_left_turn()
    assert model.turn_place() is None  # at the start: no turn within 1.5 m
    for k in range(int((TURN_AT - 1.0) / (V * DT))):  # 1 m before the turn
        model.predict(frame(), (k * V * DT, 0.0, 0.0))
    action, place = model.turn_place()
    assert action == "left" and abs(place - TURN_AT) < 0.05
    assert abs(model.odometry_m - (TURN_AT - 1.0)) < 0.05


def _drive_through(look, metres: float = 12.0):
    """Drive the taught corridor by the model alone, no opening ever seen; the frames
    show ``look(heading change)``. Returns the drive."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=_teach_left_turn())
    for _ in range(int(metres / (V * DT)) + 600):
        d.step(look(math.remainder(d.th, 2 * math.pi)))
        if d.x >= metres:
            break
    return d


def test_a_model_turn_with_no_opening_seen_is_looked_at_and_taken():
    """No opening seen, the model says "left" on the approach: the follower looks left at
    the taught turn's place and, a corridor there, turns into it. Before the cue it drove
    straight through (the model was never asked)."""
    d = _drive_through(lambda dth: frame(ahead=6))
    assert d.f.taken == ["left"]
    assert abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.05
    # not before the taught place (these frames all look alike: the model's "left"
    # comes only as the robot passes it, and the look is then at once)
    assert TURN_AT - 0.05 <= d.x <= TURN_AT + 0.6
    assert any(e.get("note") == "model cue" and e["side"] == "left" for e in d.f.events)


def test_a_model_cue_with_a_wall_there_looks_once_more_then_drives_on():
    """The look finds a wall (the teach run turned short of the branch, or the turn was
    not there): back to the axis and on, one more look 0.8 m further, then nothing more
    for that taught turn; nothing taken."""
    d = _drive_through(lambda dth: frame(ahead=6) if abs(dth) < 0.1 else frame(ahead=0),
                       metres=11.0)  # (the model's route ends at 11.5 m)
    assert d.f.taken == []
    assert d.x >= 11.0 and abs(math.remainder(d.th, 2 * math.pi)) < 0.05
    assert sum(e.get("note") == "model cue" for e in d.f.events) == 1
    looks = [e["s_m"] for e in d.f.events if e.get("peek") == "left"]
    assert len(looks) == 2 and abs(looks[1] - looks[0] - 0.8) < 0.05


def test_a_model_look_that_sees_the_branch_half_in_view_takes_the_turn():
    """campus-4 and library-2 seed 1 (main f43a0a0): the cue look at the taught turn's
    place, turned 0.15 rad askew, read 2.9-3.0 rows of floor (the branch half in view),
    under ``peek_open_rows`` (4): "not a junction", the taught turn missed. With floor
    above ``blocked_rows`` the model's turn is taken; a wall (2 rows or none) still is
    not, twice looked at (the test above)."""
    d = _drive_through(lambda dth: frame(ahead=6) if abs(dth) < 0.1 else frame(ahead=3))
    assert d.f.taken == ["left"]
    assert abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.05
    assert TURN_AT - 0.05 <= d.x <= TURN_AT + 0.6
    took = [e for e in d.f.events if e.get("junction") == "peeked"]
    assert len(took) == 1 and took[0]["peek_floor_ahead"] == 3.0
    assert "half in view" in took[0]["note"] and took[0]["reaim_rad"] == 0.0
    # more floor in the right columns: the branch goes on to the right of the view (the
    # robot faced its near wall, campus-4 seed 1): re-aimed 0.2 rad to the right
    d = _drive_through(lambda dth: frame(ahead=6) if abs(dth) < 0.1 else
                       frame(left=0, right=5, ahead=3))
    assert d.f.taken == ["left"]
    assert abs(math.remainder(d.th - (math.pi / 2 - 0.2), 2 * math.pi)) < 0.05
    d = _drive_through(lambda dth: frame(ahead=6) if abs(dth) < 0.1 else frame(ahead=2),
                       metres=11.0)
    assert d.f.taken == [] and abs(math.remainder(d.th, 2 * math.pi)) < 0.05


def test_a_second_look_finds_the_branch_further_on():
    """The branch begins 0.5 m past where the first look was: the second look finds it
    and the follower turns there."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=SaysLeftEarly())
    for _ in range(int(12.0 / (V * DT)) + 900):
        open_left = d.x > TURN_AT + 0.5 and abs(math.remainder(d.th - math.pi / 2,
                                                                2 * math.pi)) < 0.1
        d.step(frame(ahead=6) if open_left or abs(d.th) < 0.1 else frame(ahead=0))
        if d.x >= 12.0 or d.f.taken:
            break
    assert d.f.taken == ["left"] and abs(d.x - (TURN_AT + 0.8)) < 0.05


class _OdometryModel:
    """A stand-in route model's odometry: the path length driven (m) from the poses given."""

    def __init__(self) -> None:
        self.odometry_m, self._last = 0.0, None

    def _advance(self, odom) -> float:
        if self._last is not None:
            self.odometry_m += math.hypot(odom[0] - self._last[0], odom[1] - self._last[1])
        self._last = odom
        return self.odometry_m


class SaysLeftEarly(_OdometryModel):
    """A stand-in route model: "left" (confidence 1) from 1.5 m before ``TURN_AT`` to
    1 m after it, and the taught turn's place at ``TURN_AT``."""

    def predict(self, img, odom):
        s = self._advance(odom)
        near = TURN_AT - 1.5 <= s <= TURN_AT + 1.0
        return ("left" if near else "forward"), 1.0

    def turn_place(self):
        return ("left", TURN_AT) if abs(self.odometry_m - TURN_AT) <= 1.5 else None

    def junction_action(self):
        return "left" if abs(self.odometry_m - TURN_AT) <= 1.0 else "forward"

    def at_end(self):
        return False


def test_no_cue_look_with_a_wall_close_ahead():
    """The taught turn's place has a wall close ahead (the teach run turned back at a
    dead end there, or at a T's stem): no look from there, the corridor's end decides
    (wards-1 seed 2, round 7: a look 0.6 m short of a dead end's wall, then the
    navigator's own wall stop and turning search, lost for good). With floor ahead the
    same cue looks (test above)."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=SaysLeftEarly())
    for _ in range(int(9.0 / (V * DT))):
        d.step(frame(ahead=6) if d.x < TURN_AT - 0.5 else frame(ahead=0))
    assert d.f.taken == [] and abs(d.th) < 1e-9 and d.x >= 8.9  # no turn, driven on
    assert not any("peek" in e for e in d.f.events)
    note = [e for e in d.f.events if e.get("note", "").startswith("model cue: a wall")]
    assert len(note) == 1 and abs(note[0]["s_m"] - TURN_AT) < 0.05


def test_an_early_model_turn_waits_for_the_taught_place():
    """The model says "left" 1.5 m before the taught turn: the follower drives on to the
    turn's place along the odometry and looks there, not where the model first said it."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=SaysLeftEarly())
    for _ in range(int(12.0 / (V * DT)) + 600):
        d.step(frame())
        if d.x >= 12.0 or d.f.taken:
            break
    assert d.f.taken == ["left"]
    assert abs(d.x - TURN_AT) < 0.05
    cue = next(e for e in d.f.events if e.get("note") == "model cue")
    assert cue["s_m"] < TURN_AT - 1.0 and abs(cue["at_s_m"] - TURN_AT) < 0.05


def test_no_cue_with_instructions():
    """With an instruction list the model does not decide: no cue, driven straight on."""
    model = _teach_left_turn()
    d = Drive(["forward"])
    d.f = RouteFollower(d.nav, ["forward"], FollowerConfig(side_percept="step"), model=model)
    d.drive(12.0, frame())
    assert d.f.taken == [] and abs(d.th) < 1e-9
    assert not any(e.get("note") == "model cue" for e in d.f.events)


class ForwardAtAFalseOpening(_OdometryModel):
    """A stand-in route model: "left" (confidence 1) within 1 m of ``TURN_AT``, the taught
    turn's place ``TURN_AT`` from 2.5 m before it, and "forward" when asked."""

    def predict(self, img, odom):
        return ("left" if abs(self._advance(odom) - TURN_AT) <= 1.0 else "forward"), 1.0

    def turn_place(self):
        return ("left", TURN_AT) if -2.5 <= self.odometry_m - TURN_AT <= 1.5 else None

    def junction_action(self):
        return "forward"

    def at_end(self):
        return False


def test_a_forward_at_a_false_opening_does_not_spend_the_taught_turn():
    """campus-4 seed 2 (main f43a0a0): an opening seen 2.4 m before the taught X (whose
    own openings were never seen) was asked, answered "forward", and that spent the X's
    taught turn: no cue there, the turn missed. Only an answered turn spends it now: the
    cue at the taught place looks and turns."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=ForwardAtAFalseOpening())
    d.drive(3.5, frame())
    d.drive(1.0, frame(left=4))  # an opening on the left only, well before TURN_AT
    for _ in range(int(8.0 / (V * DT))):
        d.step(frame())
        if len(d.f.taken) == 2 or d.x > 11.0:
            break
    asked = [e for e in d.f.events if e.get("junction") == "passed"]
    assert len(asked) == 1 and asked[0]["s_m"] < TURN_AT - 1.5  # the false opening
    assert d.f.taken == ["forward", "left"]
    assert any(e.get("note") == "model cue" for e in d.f.events)
    assert abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.05


class SaysTurnOnTheApproach:
    """A stand-in route model whose junction answer is "forward" everywhere (its match at
    the centre is past the teach run's turn) but which says ``turn`` (confidence 1)
    from ``from_m`` to ``to_m`` of path; no turn place (no cue)."""

    def __init__(self, turn: str, from_m: float, to_m: float) -> None:
        self.turn, self.span = turn, (from_m, to_m)
        self.odometry_m, self._last = 0.0, None

    def predict(self, img, odom):
        if self._last is not None:
            self.odometry_m += math.hypot(odom[0] - self._last[0], odom[1] - self._last[1])
        self._last = odom
        on = self.span[0] <= self.odometry_m <= self.span[1]
        return (self.turn if on else "forward"), 1.0

    def turn_place(self):
        return None

    def junction_action(self):
        return "forward"

    def at_end(self):
        return False


def _x_junction_by(model, approach_m: float = 6.0, settled: bool = False) -> Drive:
    """Drive a route model alone ``approach_m`` down a corridor into an X (both sides
    open for 1.2 m; its centre ~``approach_m`` + 2.6 m) until a branch is taken (with
    ``settled``: and the follower is back to following)."""
    d = Drive([])
    d.f = RouteFollower(d.nav, [], FollowerConfig(side_percept="step"), model=model)
    d.drive(approach_m, frame())
    d.drive(1.2, frame(left=4, right=4))
    for _ in range(900):
        d.step(frame())
        if d.f.taken and (not settled or d.f.state == "follow"):
            break
    return d


def test_at_a_junction_a_turn_the_model_was_sure_of_on_the_approach_wins_over_forward():
    """wards-1 (round 6): after a dead end and back the odometry's place was 1.2 m off;
    the model said "right" with confidence on the approach to the X, but "forward" at its
    centre (the teach run's frames after the turn). The turn is taken."""
    d = _x_junction_by(SaysTurnOnTheApproach("right", 6.8, 7.6))
    assert d.f.taken == ["right"]
    assert any(e.get("note", "").startswith("model: the turn") for e in d.f.events)
    # a turn said more than cue_memory_m (2.5 m) before the centre is not this junction's
    d = _x_junction_by(SaysTurnOnTheApproach("right", 4.0, 5.0))
    assert d.f.taken == ["forward"]
