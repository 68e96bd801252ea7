"""The axis a turn turned to bounds the new corridor's walls' axis (network/heading.py,
``turn_prior_*``). Scripted navigator and sightings of test_follower_hold: the corridor's
axis is 0, the robot turns back (pi) on the walls' axis, then sees lines on something else."""

from __future__ import annotations

import math

from lowres_nav.navigator import CENTERING, TURNING
from lowres_nav.network.junctions import Junction

from .test_follower_rules import V, _Lights, _stand_and_turn, _walls_drive, frame
from .test_heading import DEFAULTS, _sighting_drive

OFF = {"turn_prior_m": 0.0}  # main bfd1b83: the new corridor's axis learnt from scratch


def _after_turn_back(bias: float, changes=None):
    """4 m of sightings on the axis, a turn back measured from the walls, 0.8 m of
    sightings whose walls' axis reads ``pi - bias``: the Drive."""
    d, sight = _sighting_drive({**DEFAULTS, **(changes or {})})
    d.drive(4.0, frame())
    assert abs(d.f._walls_axis()) < 1e-6
    d.f._start_turn("back", d.th)
    for _ in range(600):
        d.step(frame())
        if d.f.state == "follow":
            break
    assert d.f.state == "follow" and abs(math.remainder(d.th - math.pi, 2 * math.pi)) < 0.03
    sight["bias"] = bias
    d.drive(0.8, frame())
    return d


def _held(bias: float, changes=None) -> float:
    """The heading (rad off the true axis, pi) after 2 m of the hold through an opening."""
    d = _after_turn_back(bias, changes)
    d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
    d.drive(2.0, frame())
    return math.remainder(d.th - math.pi, 2 * math.pi)


def test_a_walls_axis_far_from_the_turns_is_not_the_walls():
    """archive-2 s4 (main bfd1b83): turned back at a dead end on the walls' axis, it learnt
    a new walls' axis 0.17 rad off the heading it had turned to within 0.3 m (lines on
    something else; the odometry's axis then allowed 0.2), and the hold through the next
    opening steered along it into the wall. Within turn_prior_rad of the turn's axis
    only: the hold keeps the axis turned to."""
    assert abs(_held(-0.17)) < 0.03
    assert _held(-0.17, OFF) > 0.14  # the old rule: held along the wrong lines


def test_sightings_near_the_turns_axis_are_the_walls():
    """Lines 0.06 rad off the heading turned to (the odometry's error over the turn, the
    drift) are the walls: the walls' axis is theirs, as before."""
    for changes in (None, OFF):
        d = _after_turn_back(-0.06, changes)
        assert abs(math.remainder(d.f._walls_axis() - (math.pi + 0.06), 2 * math.pi)) < 0.01


def test_the_prior_lapses_after_turn_prior_m():
    d = _after_turn_back(0.0)
    assert abs(math.remainder(d.f._turn_prior()[0] - math.pi, 2 * math.pi)) < 0.03
    d.drive(d.f.cfg.turn_prior_m, frame())
    assert math.isnan(d.f._turn_prior()[0])


def _held_after_own_turn(changes=None) -> float:
    """A turn back on the walls' axis (the prior: pi), 0.8 m on, then the navigator's own
    turn (its turning search at a wall) a quarter turn left, 0.8 m of sightings on the new
    corridor's axis (3 pi / 2), an opening and 2 m of the hold: the heading's error (rad)
    from the new axis."""
    d = _after_turn_back(0.0, changes)
    d.nav.mode, d.nav.v = TURNING, 0.0
    target = d.th + math.pi / 2
    while d.th < target:
        d.step(frame())
        d.th = min(target, d.th + 0.03)  # the navigator's turn (the scripted one reports 0)
    d.nav.mode, d.nav.v = CENTERING, V
    d.drive(0.8, frame())
    d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
    d.drive(2.0, frame())
    return math.remainder(d.th - 1.5 * math.pi, 2 * math.pi)


def test_the_navigators_own_turn_ends_the_prior():
    """annex-2 s1-s4 (main 30d5662): a look at a corner ended back on the axis (the
    prior), the navigator's own turn then took the corner, and 2 m on the hold through
    the T's opening steered to the prior, a quarter turn off, at hold_omega until the
    wall guard stopped it. With prior_own_turn the new corridor's own axis is held."""
    assert abs(_held_after_own_turn()) < 0.03
    assert _held_after_own_turn({"prior_own_turn": False}) < -1.0  # steered toward pi


def _prior_after_refused_lights(**cfg) -> float:
    """A stop at a T's stem, "left" turned on the walls' axis, the lights reading 0.12 rad
    off it (refused: beyond align_walls_max_rad): the prior (rad, NaN: none)."""
    d, _ = _walls_drive(["left", "forward"], **cfg)
    d.f.view_heading = _Lights(d, math.pi / 2 + 0.12)
    _stand_and_turn(d)
    assert d.f.taken == ["left"]
    assert any("not trusted" in e.get("note", "") for e in d.f.events)
    return d.f._turn_prior()[0]


def test_a_turn_whose_lights_were_refused_sets_no_prior():
    """wards-1 s3 (main 30d5662): a turn back on a walls' axis 0.18 rad off, the lights'
    0.13 refused; the prior then kept the true walls out and the hold steered along it.
    With turn_prior_doubt (the default) such a turn sets no prior; without, the axis it
    turned to."""
    assert math.isnan(_prior_after_refused_lights())
    prior = _prior_after_refused_lights(turn_prior_doubt=False)
    assert abs(math.remainder(prior - math.pi / 2, 2 * math.pi)) < 0.03
