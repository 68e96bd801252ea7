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


# twelfth session (look12): a look's best half, a T's check of the seen side, one more
# look at a later opening

# a 2 m corridor along x with a 2.2 m branch south at x = 9 to a dead end 6 m on (as
# hotel's X's south arm)
BRANCH_SOUTH = {
    "name": "look-half", "seconds": 60, "goal": {"distance_m": 14.0},
    "robot": {"start": [1.0, 0.0, 0.0]},
    "segments": [
        {"name": "main", "start": [0, 0], "end": [16, 0], "width": 2.0,
         "lights": [{"first_m": 1.5, "spacing_m": 2.5}]},
        {"name": "south", "start": [9, 0], "end": [9, -6], "width": 2.2,
         "lights": [{"first_m": 2.0, "spacing_m": 2.5}]},
    ],
}


@pytest.fixture(scope="module")
def half_views():
    """Working images facing the branch (-y): from its centre line, from 0.05-0.15 m
    inside its west wall (x = 7.9) and its east wall (x = 10.1), and facing the side
    wall 1 m away (x = 5)."""
    r = Renderer(parse_world(BRANCH_SOUTH, "look-half.toml"), camera="webcam", seed=0)

    def view(x: float) -> np.ndarray:
        for _ in range(6):
            f = r.render(x, 0.0, -math.pi / 2)
        return metrics.downsample(f)

    return {"centre": view(9.0), "off": [view(7.95), view(8.0), view(8.05), view(10.0)],
            "wall": view(5.0)}


def test_a_look_off_a_branch_centre_line_counts_its_best_half(half_views):
    """hotel-2 s1 (eleventh session): the turn's look at the last X's south arm stood
    0.2 m inside the arm's west wall; five of its eight columns saw 5 rows of floor, the
    wall cut the other three: a mean of 4.0, not above 4, and the instructed `left` was
    driven past. The best half reads the arm; a wall facing the look fills both halves."""
    cfg = FollowerConfig()
    look = {"far_rows": cfg.peek_far_rows, "face_step": cfg.peek_face_step,
            "face_range": cfg.peek_face_range}
    thr = cfg.peek_open_rows
    assert floor_ahead(half_views["centre"], **look) > thr
    for img in half_views["off"]:
        assert not floor_ahead(img, **look) > thr  # the mean misses the arm ...
        assert floor_ahead(img, half=True, **look) > thr  # ... its best half does not
    wall = floor_ahead(half_views["wall"], half=True, **look)
    assert not wall > cfg.blocked_rows


def _half_look() -> np.ndarray:
    """The central columns: five with 5 rows of floor, three cut by a wall (mean 3.5)."""
    from .test_follower_rules import _ahead_rows
    return _ahead_rows([5, 5, 5, 5, 5, 1, 1, 1])


def test_a_turns_look_at_a_centre_counts_a_branch_in_half_its_view():
    """The follower's side of it: a `left` looked at from a one-sided centre, half the
    view floor: the turn is taken with peek_half, driven past without it."""
    from .test_follower_rules import _junction_right_only, _run_until_handback

    img = _half_look()
    assert not floor_ahead(img) > FollowerConfig().peek_open_rows
    for on, taken in ((True, ["left"]), (False, [])):
        d = Drive(["left", "forward"], FollowerConfig(peek_half=on))
        _junction_right_only(d)
        turned = _run_until_handback(d, lambda dth: img if abs(dth) > 0.1 else frame(ahead=6))
        assert d.f.taken == taken
        assert abs(turned - (math.pi / 2 if on else 0.0)) < 0.05


def test_a_forward_look_does_not_count_half_its_view():
    """A `forward` look (a false one costs a junction) keeps the mean over all columns."""
    from .test_follower_rules import _approach_with_left_opening, _run_until_handback

    img = _half_look()
    d = Drive(["forward", "left"], FollowerConfig(peek_forward_other=False))
    _approach_with_left_opening(d)
    _run_until_handback(d, lambda dth: img if abs(dth) > 0.1 else frame(ahead=6))
    assert d.f.taken == []


def test_a_stop_with_floor_only_on_the_side_not_seen_is_a_corner_that_way():
    """hotel-2 s0 (eleventh session): a false opening on the left before the upper
    corridor's east corner, `right` next: the look at the side not seen (the corner's
    branch) read 6.6 rows and the stop was taken for a T from its stem, the `right`
    spent there. With peek_t_both the seen side is looked at too: a wall there is a
    corner to the right, no instruction used; floor both ways is still the T."""
    from .test_follower_rules import Drive as Drv, _approach_with_left_opening

    right_only = lambda dth: frame(ahead=6) if abs(dth + math.pi / 2) < 0.1 else frame(ahead=0)
    both = lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1 else frame(ahead=0)
    for on, look, taken in ((True, right_only, []), (False, right_only, ["right"]),
                            (True, both, ["right"])):
        d = Drv(["right", "forward"], FollowerConfig(peek_t_both=on))
        _approach_with_left_opening(d)
        turned = d.stop_at_end(look, frames=900)
        assert d.f.taken == taken, (on, taken)
        assert abs(turned + math.pi / 2) < 0.05  # facing right either way
        corner = any(e.get("junction") == "corner" for e in d.f.events)
        assert corner == (taken == [])


def test_a_blind_stop_with_floor_on_the_instructed_side_alone_is_a_corner():
    """No opening seen, `left` next: floor on the left alone is a corner (its branch
    missed), not a T whose both openings were missed."""
    from .test_follower_rules import Drive as Drv

    left_only = lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)
    for on, taken in ((True, []), (False, ["left"])):
        d = Drv(["left", "forward"], FollowerConfig(peek_t_both=on))
        d.drive(7.0, frame())
        turned = d.stop_at_end(left_only, frames=900)
        assert d.f.taken == taken and abs(turned - math.pi / 2) < 0.05


def test_a_turns_look_finding_nothing_with_a_later_opening_looks_again_there():
    """archive-1 s3 (eleventh session): a door's recess on the right decided as a
    one-sided junction 2 m short of an X, `left` next; on the way to its centre the X's
    right arm began to rise; the look left found the wall and the new baselines after
    it learnt the X's rows: the X went uncounted. With peek_later the follower looks
    again at the later opening's centre (its onset + lookahead_m + short_shift_m).
    rise12's supersede_look (off here) would take that opening instead before the first
    look when it starts far enough after the junction closed; peek_later is for the rest."""
    from .test_follower_rules import Drive as Drv

    for on, taken in ((True, ["left"]), (False, [])):
        d = Drv(["left", "forward"], FollowerConfig(peek_later=on, supersede_look=False))
        d.drive(6.0, frame())
        d.drive(1.2, frame(right=4))   # the recess: the right side only
        d.drive(1.0, frame())          # closed; the junction is decided 1 m on
        assert d.f.state == "approach"
        looks_x = []
        for _ in range(3000):          # the X's right arm rises from here on
            st = d.f.state
            if st in ("turn", "peek", "align"):
                facing_left = abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.1
                if st == "peek" and (not looks_x or abs(looks_x[-1] - d.x) > 0.2):
                    looks_x.append(d.x)
                # the X's left arm: x = 9.9-11.5 (the recess's look stands at ~8.6)
                img = frame(ahead=6) if facing_left and 9.9 < d.x < 11.5 else \
                    frame(ahead=0 if facing_left else 6)
            else:  # the X's right arm: a rise of a row, short of a far wall's 4
                img = frame(right=3) if d.x < 11.5 else frame()
            d.step(img)
            if d.f.taken or d.x > 14.0:
                break
        assert d.f.taken == taken, on
        assert len(looks_x) == (2 if on else 1)



def test_a_creep_ending_with_floor_far_ahead_and_a_turn_next_looks_at_that_side():
    """hotel-2 s0 (look12's first runs): the navigator stopped 2.5 m short of the last X
    with 3-4 rows ahead; the follower crept its 2 m (no openings counted while creeping)
    into the X's centre, found floor far ahead and drove on through, the `left` unused.
    With creep_look it looks at the instructed side first: the X's arm is turned into;
    a wall there sends it on along the axis with nothing used."""
    from .test_follower_rules import Drive as Drv

    def run(on: bool, arm: bool) -> tuple[list, float]:
        d = Drv(["left", "forward"], FollowerConfig(creep_look=on))
        d.drive(6.0, frame())
        d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
        x0, th0 = d.x, d.th
        d.step(frame(ahead=4))          # the stop: floor short of open_rows, creep on
        for _ in range(1500):
            dth = math.remainder(d.th - th0, 2 * math.pi)
            left = abs(dth - math.pi / 2) < 0.1
            d.step(frame(ahead=6) if abs(dth) < 0.1 or (left and arm) else frame(ahead=0))
            if d.nav.resumed:
                break
        assert d.nav.resumed and d.x - x0 > 1.9  # crept the whole creep_max_m
        return d.f.taken, math.remainder(d.th - th0, 2 * math.pi)

    taken, turned = run(True, True)
    assert taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    taken, turned = run(True, False)
    assert taken == [] and abs(turned) < 0.05
    taken, turned = run(False, True)
    assert taken == [] and abs(turned) < 0.05   # driven on through the X


def test_a_stops_first_look_counts_its_best_half_when_the_seen_side_is_checked():
    """archive-2 s4 (eleventh session): at the corner J1, reached from the south 0.5 m
    off its centre line, the first look (the side not seen: the corner's branch) read
    3.88 rows, five columns of floor; a wall the other way and the corner was turned
    back from as a dead end (the run collided later). Its best half read 4.5: with the
    seen side checked after it (peek_t_both), a corner to the right."""
    from .test_follower_rules import Drive as Drv, _approach_with_left_opening

    img = _half_look()
    right_half = lambda dth: img if abs(dth + math.pi / 2) < 0.1 else frame(ahead=0)
    for half, turn in ((True, -math.pi / 2), (False, math.pi)):
        d = Drv(["right", "forward"], FollowerConfig(peek_half=half))
        _approach_with_left_opening(d)
        turned = d.stop_at_end(right_half, frames=900)
        assert d.f.taken == [] and abs(abs(turned) - abs(turn)) < 0.05, half


def test_walls_both_ways_by_the_means_with_a_branch_in_the_first_half_is_a_corner():
    """archive-2 s4 (eleventh session): `forward` next, a stop at the corner J1 looked
    both ways; the first side (the corner's branch, off its centre line) read 3.88 rows,
    the other a wall: turned back as from a dead end, and the run collided later. The
    first look's best half above peek_open_rows makes it a corner that way; walls in
    both halves are still a dead end."""
    from .test_follower_rules import Drive as Drv

    img = _half_look()
    for half, look, turn in ((True, img, -math.pi / 2), (False, img, math.pi),
                             (True, frame(ahead=0), math.pi)):
        d = Drv(["forward", "left"], FollowerConfig(peek_half=half))
        d.drive(7.0, frame(left=2, right=3))  # no opening; more floor in view right
        turned = d.stop_at_end(lambda dth: look if abs(dth + math.pi / 2) < 0.1
                               else frame(ahead=0), frames=900)
        assert d.f.taken == [] and abs(abs(turned) - abs(turn)) < 0.05, (half, turn)
