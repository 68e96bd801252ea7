"""Looks and stops (look11): a look into a lit face on rendered frames, and the drive on
through a square after a stop's "forward" with a scripted navigator."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lowres_nav import metrics
from lowres_nav.navigator import END_OF_CORRIDOR, TURNING
from lowres_nav.network.follower import FollowerConfig
from lowres_nav.network.percepts import floor_ahead
from lowres_nav.sim.render import Renderer
from lowres_nav.sim.world import parse_world

from .test_follower_rules import Drive, ScriptedNav, frame, pass_x_forward

# a 2 m corridor with a lit vending machine on its right wall at x = 6 and a side
# corridor to the right at x = 12 (the box's face, 1 m from the corridor's centre line,
# is what a look from there turns to)
LIT = {
    "name": "look-litbox", "seconds": 60, "goal": {"distance_m": 30.0},
    "robot": {"start": [1.0, 0.0, 0.0]},
    "segments": [
        {"name": "main", "start": [0, 0], "end": [18, 0], "width": 2.0,
         "lights": [{"first_m": 1.5, "spacing_m": 2.5}],
         "distractors": [{"kind": "lit-box", "side": "right", "at_m": 6.0, "width_m": 0.9,
                          "height_m": 1.8, "brightness": 500.0}]},
        {"name": "side", "start": [12, 0], "end": [12, -8], "width": 2.0,
         "lights": [{"first_m": 2.0, "spacing_m": 2.5}]},
    ],
}


@pytest.fixture(scope="module")
def looks():
    """Working images (24x32) standing facing right (-y): the box from 0.7-1.3 m, and
    the side corridor from its junction's centre and 0.3 m either side of it."""
    r = Renderer(parse_world(LIT, "look-litbox.toml"), camera="webcam", seed=0)

    def view(x: float, y: float) -> np.ndarray:
        for _ in range(6):  # a look stands 6 frames: the exposure settles
            f = r.render(x, y, -math.pi / 2)
        return metrics.downsample(f)

    box = [view(x, y) for x in (5.8, 6.0, 6.2) for y in (0.3, 0.0, -0.3)]
    branch = [view(x, 0.0) for x in (11.7, 12.0, 12.3)]
    return box, branch


def _look(img: np.ndarray, cfg: FollowerConfig, face: bool = True) -> float:
    """floor_ahead as a peek reads it (the old look: the far-floor rule alone)."""
    if not face:
        return floor_ahead(img, far_rows=cfg.peek_far_rows)
    return floor_ahead(img, far_rows=cfg.peek_far_rows, face_step=cfg.peek_face_step,
                       face_range=cfg.peek_face_range)


def test_a_look_at_a_lit_face_finds_no_floor_and_a_far_corridor_still_does(looks):
    """terminal-2 s1-s3 (tenth session, traced on this world): a lit box on a side wall
    rose like a side opening and the look into it read 5.0 rows, above the 4 a turn's look
    needs: the `right` was spent turning into the wall. The 5 rows are not the far-floor
    rule: the panel's dark dispenser bay under its bright face is a bright-above,
    dark-below step 5 rows up, as a floor-wall boundary 3 m away is. A floor-wall step is
    two surfaces under one light (at most 0.71 in 261 rendered looks into real branches);
    the face gives its own (1.0-1.5) and fills the upper half as one surface."""
    cfg = FollowerConfig()
    box, branch = looks
    old = [_look(img, cfg, face=False) for img in box]
    assert max(old) > cfg.peek_open_rows  # the old look counted the box as a corridor
    assert all(not _look(img, cfg) > cfg.peek_open_rows for img in box)
    for img in branch:  # the side corridor: a corridor still, for a turn and a forward
        assert _look(img, cfg) > cfg.peek_forward_rows
        assert _look(img, cfg) == _look(img, cfg, face=False)


def test_a_strong_step_under_a_varied_upper_half_is_still_floor():
    """A dark floor under pale walls steps further than most (a far corridor's foot),
    but its upper half is the far wall, the ceiling and its lights, not one surface: the
    face rule leaves it alone; one surface over the same step is a face, no floor."""
    img = np.full((24, 32), 200, np.uint8)
    img[:4] = 70     # the ceiling above the far wall
    img[19:] = 25    # floor from 5 rows up: ln(200/25) = 2.1
    assert floor_ahead(img, far_rows=6.0, face_step=0.9) == 5.0
    face = img.copy()
    face[:4] = 200   # the face fills the upper half: its lower edge is no floor
    assert floor_ahead(face, far_rows=6.0) == 5.0
    assert floor_ahead(face, far_rows=6.0, face_step=0.9) == 0.0


class TurningNav(ScriptedNav):
    """The scripted navigator, turning by itself (``omega``) in TURNING mode."""

    omega = 0.6

    def step(self, img, t):
        rec = super().step(img, t)
        return replace(rec, omega=self.omega) if self.mode == TURNING else rec


def _stop_forward_in_x(instructions) -> Drive:
    d = Drive(instructions)
    d.nav = TurningNav()
    d.f.nav = d.nav
    d.drive(7.0, frame())
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=5))  # stopped inside an X: floor far ahead, "forward" used
    assert d.f.taken == ["forward"] and d.nav.resumed == 1
    return d


@pytest.mark.parametrize("instructions", [["forward"], ["forward", "left"]])
def test_after_a_forward_used_at_a_stop_the_robot_drives_on_along_the_axis(instructions):
    """terminal-1 s3/s4 (tenth session): at the last X the navigator stopped, the
    `forward` was used at the stop, and then the navigator's own turn (or its next stop,
    which ended the route) kept the robot in the square. Within stop_forward_m of that
    forward, with floor ahead, the follower resumes the navigator and drives on, holding
    the axis; a wall close ahead still stops it."""
    d = _stop_forward_in_x(instructions)
    th0, x0 = d.th, d.x
    d.nav.mode, d.nav.v = TURNING, 0.0  # the navigator's own turning search
    for _ in range(20):
        d.step(frame(ahead=5))
        if d.nav.mode != TURNING:
            d.nav.mode, d.nav.v = TURNING, 0.0
    assert abs(d.th - th0) < 0.02 and d.x > x0 + 0.02
    assert d.f.state == "follow" and d.nav.resumed > 1
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0  # a stop in the square: driven through
    d.step(frame(ahead=5))
    assert d.f.state == "follow" and d.f.taken == ["forward"]
    assert any(e.get("note") == "driving on through the square" for e in d.f.events)
    d.nav.mode, d.nav.v = TURNING, 0.0  # a wall close ahead: the navigator's turn stands
    rec = d.step(frame(ahead=0))
    if len(instructions) > 1:
        assert rec.omega == TurningNav.omega
    else:  # ... unless the route is finished: then it ends the route
        assert d.f.state == "done" and rec.omega == 0.0


def test_far_past_a_stop_forward_the_navigator_turns_as_before():
    d = _stop_forward_in_x(["forward", "left"])
    d.drive(FollowerConfig().stop_forward_m + 0.2, frame())
    d.nav.mode, d.nav.v = TURNING, 0.0
    rec = d.step(frame(ahead=5))
    assert rec.omega == TurningNav.omega


def test_a_one_sided_centre_without_lights_ahead_and_short_floor_is_decided_as_a_stop():
    """hotel-2 s2-s4 (tenth session): at an L reached along its corridor the centre came
    before the navigator's stop, 2.75-3.0 rows of floor ahead (its end wall 1.8 m on) and
    the navigator homing (no lights ahead): the look into the seen side found the
    corner's branch and used the `right` meant for the T after it. Homing with the floor
    short of open_rows, the centre is not looked at: the corridor's end decides (its stop
    looks at the side not seen first, then the seen one: a corner, no instruction used).
    Centring on lights with the same floor ahead (the T's of the lead's runs) the seen
    side is looked into as before."""
    from lowres_nav.navigator import CENTERING, HOMING

    from .test_follower_rules import _approach_with_left_opening, _run_until_handback

    def look(dth):  # floor short ahead; the branch left; a wall right
        return frame(ahead=3) if abs(dth) < 0.1 else \
            frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)

    homing = Drive(["left", "forward"])
    _approach_with_left_opening(homing)
    homing.nav.mode = HOMING
    seen = False
    for _ in range(400):  # to the centre and past it: not looked at
        homing.step(look(0.0))
        seen |= homing.f.state == "approach"
        if seen and homing.f.state != "approach":
            break
    assert seen and homing.f.state == "follow" and homing.f._peek is None
    assert homing.f.taken == [] and homing.nav.resumed == 0
    homing.drive(0.5, look(0.0))
    turned = homing.stop_at_end(look, frames=900)  # its end: the stop decides, a corner
    assert homing.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert [e["peek"] for e in homing.f.events if "peek" in e] == ["right", "left"]
    assert any(e.get("junction") == "corner" for e in homing.f.events)
    runs = {}
    for mode in (CENTERING,):
        d = Drive(["left", "forward"])
        _approach_with_left_opening(d)
        d.nav.mode = mode
        runs[mode] = (d, _run_until_handback(d, look))
    d, turned = runs[CENTERING]
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    assert [e["peek"] for e in d.f.events if "peek" in e] == ["left"]


def test_after_the_last_instruction_a_stop_with_floor_far_ahead_drives_on():
    """clinic-1 s1 (tenth session): the last `forward` passed at an X, the navigator
    stopped 0.5 m on at the crossing's lights, the wing's end wall 4.4 m away, and the
    route ended there 0.90 m past the square (the scorer needs 1 m). A stop with more
    than open_rows of floor ahead is no wall: the robot drives on to the route's end; a
    wall ahead still ends it, and so does the navigator's own turning search."""
    d = pass_x_forward(2.5)
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=6))
    assert d.f.state == "follow" and d.nav.resumed == 1
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=2))  # a wall close ahead: the route's end
    assert d.f.state == "done" and d.nav.resumed == 1
    turning = Drive(["forward"])
    turning.nav = TurningNav()
    turning.f.nav = turning.nav
    turning.drive(6.0, frame())
    turning.drive(1.2, frame(left=4, right=4))
    turning.drive(2.5, frame())
    turning.nav.mode, turning.nav.v = TURNING, 0.0
    rec = turning.step(frame(ahead=6))
    assert turning.f.state == "done" and rec.omega == 0.0


def test_a_forward_at_a_one_sided_centre_without_lights_and_short_floor_is_not_looked_at():
    """The same reading with `forward` next: a corner's branch looked into from its
    square would use the `forward` (a corner uses none). Homing, the corridor's end
    decides; centring on lights, the seen side is looked into as before."""
    from lowres_nav.navigator import CENTERING, HOMING

    from .test_follower_rules import _approach_with_left_opening

    for mode in (HOMING, CENTERING):
        d = Drive(["forward", "left"])
        _approach_with_left_opening(d)
        d.nav.mode = mode
        th0, seen = d.th, False
        for _ in range(400):
            d.step(frame(ahead=3) if abs(d.th - th0) < 0.1 else frame(ahead=6))
            seen |= d.f.state == "approach"
            if seen and d.f.state != "approach":
                break
        assert seen
        if mode == HOMING:
            assert d.f.state == "follow" and d.f.taken == [] and d.f._peek is None
        else:
            assert d.f.state in ("turn", "peek") and d.f._peek is not None
