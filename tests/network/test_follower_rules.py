"""The follower's junction rules on constructed frames and a scripted navigator.

The navigator is replaced by a stand-in that reports a chosen mode and speed and
shows the follower constructed 24x32 frames; the odometry integrates the follower's
own commands. Nothing here depends on a world."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from lowres_nav.navigator import CENTERING, END_OF_CORRIDOR, FrameRecord
from lowres_nav.network.follower import FollowerConfig, RouteFollower
from lowres_nav.network.percepts import floor_ahead, floor_rows

DT = 1 / 30
V = 0.4
_TEMPLATE = FrameRecord(0, 0.0, CENTERING, "", None, 0, 5.0, 0.0, math.inf, math.inf, math.nan,
                        0.1, 0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 0.0, 0.0, False, 0.0,
                        V, 0.0, 1.0)


def frame(left: float = 2, right: float = 2, ahead: int = 6, wall: float = 150.0,
          floor: float = 60.0, light=None) -> np.ndarray:
    """Walls above, floor below; ``left`` / ``right`` rows of floor in the outer 5
    columns, ``ahead`` rows in the centre (0: a wall right ahead). ``light``: a factor
    per row (a pool of light on the floor and the foot of the walls)."""
    img = np.full((24, 32), wall, np.float32)
    img[24 - ahead:, 5:27] = floor
    img[24 - int(left):, :5] = floor
    img[24 - int(right):, 27:] = floor
    if light is not None:
        img *= np.asarray(light, np.float32)[:, None]
    return np.clip(img, 0, 255).astype(np.uint8)


class ScriptedNav:
    """Stands in for the Navigator: ``mode`` / ``v`` are set by the test."""

    def __init__(self) -> None:
        self.mode, self.v, self.img, self.resumed = CENTERING, V, frame(), 0
        self.lights = 0  # bright ceiling pixels reported (light_pixels)
        self.last_image = None
        #: True: end_of_corridor only on the first frame of an end (as the Navigator
        #: flags it); False: on every frame in END_OF_CORRIDOR
        self.end_once, self._was_end = False, False

    def step(self, img, t):
        self.last_image = img
        end = self.mode == END_OF_CORRIDOR
        flag = end and not (self.end_once and self._was_end)
        self._was_end = end
        return replace(_TEMPLATE, t=t, mode=self.mode, v=self.v, end_of_corridor=flag,
                       light_pixels=self.lights)

    def executed(self, omega) -> None:
        pass

    def resume(self, img) -> None:
        self.resumed += 1
        self.mode, self.v = CENTERING, V


class Drive:
    """A follower beside the scripted navigator. Its side-opening percept is the strongest
    log-grey drop (``side_percept = "step"``): the rig's images are drawn for it (a sharp
    floor-wall step at a chosen row on flat grey), not rendered corridors, which the learned
    boundary was trained on; these tests are of the rules that read the percept."""

    def __init__(self, instructions, config: FollowerConfig | None = None):
        self.nav = ScriptedNav()
        self.f = RouteFollower(self.nav, instructions,
                               replace(config or FollowerConfig(), side_percept="step"))
        self.x = self.y = self.th = 0.0
        self.t = 0.0
        self.recs = []

    def step(self, img):
        rec = self.f.step(img, self.t, (self.x, self.y, self.th))
        self.recs.append(rec)
        self.t += DT
        self.th += rec.omega * DT
        self.x += rec.v * DT * math.cos(self.th)
        self.y += rec.v * DT * math.sin(self.th)
        return rec

    def drive(self, metres, img):
        for _ in range(int(metres / (V * DT))):
            self.step(img)

    def stop_at_end(self, ahead_img, frames=400):
        """The navigator stops at a corridor's end; the follower turns: the frames
        show ``ahead_img(heading change)``; returns when the follower hands back."""
        self.nav.mode, self.nav.v = END_OF_CORRIDOR, 0.0
        th0 = self.th
        for _ in range(frames):
            self.step(ahead_img(math.remainder(self.th - th0, 2 * math.pi)))
            if self.nav.resumed:
                return math.remainder(self.th - th0, 2 * math.pi)
        raise AssertionError("the follower never handed back")


def _approach_with_left_opening(d: Drive) -> None:
    d.drive(6.0, frame())          # baseline
    d.drive(1.2, frame(left=4))    # the left side opens (the right one is missed)


def test_one_sided_stop_peeks_and_a_corridor_there_is_a_t_from_its_stem():
    d = Drive(["right", "forward"])
    _approach_with_left_opening(d)
    # after the peek (90 deg right) a corridor ahead, and (peek_t_both) on the seen
    # left side too; facing the end wall: no floor
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == ["right"]              # the instruction was used at this T
    assert abs(turned + math.pi / 2) < 0.05        # facing the instructed side
    assert [e.get("peek") for e in d.f.events if "peek" in e] == ["right", "left"]


def test_one_sided_stop_peeks_and_a_wall_there_is_a_corner():
    d = Drive(["right", "forward"])
    _approach_with_left_opening(d)
    # a wall to the right; the left (seen) side open
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1
                           else frame(ahead=0))
    assert d.f.taken == []                     # a corner uses no instruction
    assert abs(turned - math.pi / 2) < 0.05    # turned into the side that was seen
    assert any(e.get("junction") == "corner" for e in d.f.events)


def test_one_sided_stop_with_walls_both_ways_is_a_dead_end():
    """The opening seen was false: nothing either way, so back the way it came."""
    d = Drive(["right", "forward"])
    _approach_with_left_opening(d)
    turned = d.stop_at_end(lambda dth: frame(ahead=0), frames=900)
    assert d.f.taken == []
    assert abs(abs(turned) - math.pi) < 0.05
    assert any(e.get("junction") == "dead end" for e in d.f.events)


def test_one_sided_stop_with_the_instruction_on_the_seen_side_checks_the_other():
    d = Drive(["left", "forward"])
    _approach_with_left_opening(d)
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == ["left"]               # a T from its stem: the instruction used
    assert abs(turned - math.pi / 2) < 0.05


def test_without_a_turn_next_a_one_sided_stop_is_a_corner_without_peeking():
    d = Drive(["forward"])
    _approach_with_left_opening(d)
    turned = d.stop_at_end(lambda dth: frame(ahead=0))
    assert d.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert not any("peek" in e for e in d.f.events)


def test_axis_hold_is_bounded():
    """A junction that never resolves may not hold the heading for ever: after
    hold_max_m of holding, the navigator's centring command comes through again."""
    from lowres_nav.network.junctions import Junction as _Junction

    d = Drive(["left"])
    d.nav.step = (lambda img, t, _s=d.nav.step: replace(_s(img, t), omega=0.05))
    d.drive(6.0, frame())
    d.f._junction = _Junction(d.f._s, {"left": (d.f._s, None)})  # open, never closing
    held = [d.step(frame()).omega != 0.05 for _ in range(int(6.0 / (V * DT)))]
    per_m = int(1.0 / (V * DT))
    assert all(held[:3 * per_m])  # held for the first 3 m
    assert not any(held[5 * per_m:])  # not after 5 m (hold_max_m = 4)


def test_floor_rows_and_floor_ahead_ignore_a_pool_of_light():
    """A pool of light under a fixture brightens the floor and the foot of the walls
    alike: the boundary (a ratio) stays where it is."""
    pool = np.ones(24)
    pool[14:] = np.linspace(1.0, 1.9, 10)
    assert floor_rows(frame(2, 2, light=pool)) == (2.0, 2.0)
    assert floor_rows(frame(4, 2, light=pool)) == (4.0, 2.0)
    assert floor_ahead(frame(ahead=6, light=pool)) == 6.0
    # a threshold halfway between the floor and the wall grey levels would read the
    # lit floor (60 x 1.9 = 114 > 105) as wall
    assert 60 * 1.9 > (60 + 150) / 2


def test_navigator_counts_the_executed_turn_not_the_asked_one():
    """The follower overrides the yaw rate through junctions; the navigator's
    corridor_max_turn_rad limit must count what was driven, or it clamps its centring
    to zero long after (wards, both routes collided that way)."""
    from lowres_nav import Navigator, NavigatorConfig
    from lowres_nav.navigator import Percepts

    img = np.full((24, 32), 100, np.uint8)

    def percepts():  # lights steadily off to the right: the centring keeps turning right
        return Percepts(img, DT, 6.0, 6.0, 6, 20.0, 0.1, math.inf, 15, 0, 0.2)

    cfg = NavigatorConfig()
    free, held = Navigator(cfg), Navigator(cfg)
    n = int((cfg.min_corridor_s + 20.0) / DT)
    for _ in range(n):
        w_free = free.decide(percepts())[3]
        w_held = held.decide(percepts())[3]
        held.executed(0.0)  # another controller held the heading
    assert w_free == 0.0  # asked-for turns reached the limit
    assert w_held < 0.0  # the held one still steers toward the lights


def test_moving_across_the_corridor_is_not_an_opening():
    """Drifting toward the left wall lowers the left floor rows as much as it raises the
    right ones; an opening raises one side only."""
    drift = Drive(["forward"])
    drift.drive(6.0, frame())
    drift.drive(3.0, frame(left=1, right=3))
    assert not any(r.opening_right or r.opening_left for r in drift.recs)
    opening = Drive(["forward"])
    opening.drive(6.0, frame())
    opening.drive(1.2, frame(left=2, right=3))
    assert any(r.opening_right for r in opening.recs)


def test_a_short_rise_is_not_a_junction():
    """A side corridor keeps the floor rows raised for over a metre of travel; a rise
    for 0.3 m (a turn of the robot, a door's edge) uses no instruction."""
    short = Drive(["forward", "left"])
    short.drive(6.0, frame())
    short.drive(0.3, frame(left=2, right=4))
    short.drive(4.0, frame())
    assert any(r.opening_right for r in short.recs)
    assert short.f.taken == [] and short.f.state == "follow"
    long = Drive(["forward", "left"])
    long.drive(6.0, frame())
    long.drive(1.2, frame(left=2, right=4))
    long.drive(4.0, frame())
    assert long.f.taken == ["forward"]


def test_an_interrupted_rise_is_one_opening_and_drift_after_it_closes_it():
    """A left opening interrupted for a few frames counts once (not two short ones that
    are both dropped); the robot drifting right after it (left up, right down by as
    much) does not keep it open until it is cancelled as too long."""
    d = Drive(["left", "forward"])
    d.drive(6.0, frame())
    d.drive(0.45, frame(left=4))
    d.drive(0.2, frame())
    d.drive(0.4, frame(left=4))
    d.drive(3.0, frame(left=3, right=1))  # drifting toward the right wall
    assert d.f.taken == ["left"]
    # (one side seen: looked at before the instruction counts)
    assert [e["junction"] for e in d.f.events if "junction" in e] == ["peeked"]


def test_a_stop_with_no_opening_seen_and_a_turn_next_peeks_before_calling_it_a_dead_end():
    """Both openings of a T reached from its stem missed: the instructed side is looked
    at first; a corridor there uses the instruction instead of turning back."""
    d = Drive(["left", "forward"])
    d.drive(7.0, frame())
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    dead = Drive(["left", "forward"])
    dead.drive(7.0, frame())
    turned = dead.stop_at_end(lambda dth: frame(ahead=0), frames=900)
    assert dead.f.taken == [] and abs(abs(turned) - math.pi) < 0.05


def _junction_right_only(d: Drive) -> None:
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=2, right=4))  # only the right side of the junction seen


def _run_until_handback(d: Drive, look, frames: int = 900) -> float:
    th0 = d.th
    for _ in range(frames):
        d.step(look(math.remainder(d.th - th0, 2 * math.pi)))
        if d.nav.resumed:
            return math.remainder(d.th - th0, 2 * math.pi)
    raise AssertionError("never handed back")


def _looked_at(approach):
    """The same approach (a "left" instructed) twice, the look to the left finding floor
    (a corridor) in the first and a wall in the second: (drive, turn at hand-back) each."""
    d = Drive(["left", "forward"])
    approach(d)
    turned = _run_until_handback(d, lambda dth: frame(ahead=6))
    wall = Drive(["left", "forward"])
    approach(wall)
    turned_wall = _run_until_handback(wall, lambda dth: frame(ahead=6) if abs(dth) < 0.1
                                      else frame(ahead=0))
    return d, turned, wall, turned_wall


def test_a_turn_to_the_side_not_seen_is_looked_at_from_the_centre():
    """The far side of an X is often missed off-centre: with "left" next and only the
    right side seen, the follower drives to the centre, turns left and looks."""
    d, turned, wall, turned_wall = _looked_at(_junction_right_only)
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    assert wall.f.taken == [] and abs(turned_wall) < 0.05  # nothing there: on through
    wall.drive(1.5, frame())
    assert wall.f.taken == []  # ... and past it: not a junction, no instruction used
    wall.drive(6.0, frame())
    wall.drive(1.2, frame(left=4, right=4))  # the next (real) junction takes the "left"
    wall.nav.resumed = 0
    assert abs(_run_until_handback(wall, lambda dth: frame(ahead=6)) - math.pi / 2) < 0.05
    assert wall.f.taken == ["left"]
    # looked short of the square (a T reached from its stem): the corridor then ends,
    # and the end decides with the instruction still unused
    stem = Drive(["left", "forward"])
    _junction_right_only(stem)
    _run_until_handback(stem, lambda dth: frame(ahead=6) if abs(dth) < 0.1
                        else frame(ahead=0))
    stem.drive(0.3, frame())
    stem.nav.resumed = 0
    turned = stem.stop_at_end(lambda dth: frame(ahead=6) if abs(abs(dth) - math.pi / 2) < 0.1
                              else frame(ahead=0), frames=900)
    assert stem.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05


def test_an_end_with_floor_far_ahead_is_driven_through():
    d = Drive(["left"])
    d.drive(7.0, frame())
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=6))
    assert d.nav.resumed == 1 and d.f.taken == [] and d.f.state == "follow"


def pass_x_forward(on_m: float) -> Drive:
    """A route of one "forward" driven through an X (both sides seen) and ``on_m``
    further: the instruction used, the follower still following."""
    d = Drive(["forward"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    d.drive(on_m, frame())
    assert d.f.taken == ["forward"] and d.f.state == "follow"
    return d


def test_after_the_last_instruction_a_corridor_end_ends_the_route():
    d = pass_x_forward(3.0)
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=0))
    assert d.f.state == "done" and not d.nav.resumed


def test_floor_ahead_counts_a_column_of_wall_as_no_floor():
    """Half the central columns on the corner of an opening 1 m away (wall to the
    bottom row), half through it: not a corridor open ahead."""
    img = frame(ahead=6)
    img[12:, 15:20] = 150  # wall down to the bottom row in 5 of the 8 central columns (12-19)
    assert floor_ahead(img) == 6.0 * 3 / 8


def test_a_stop_with_forward_next_and_floor_ahead_drives_on():
    d = Drive(["forward", "left"])
    d.drive(7.0, frame())
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=5))  # an end wall several metres on: floor ahead
    assert d.f.taken == ["forward"] and d.nav.resumed == 1


def test_a_stop_with_forward_next_and_a_wall_two_metres_on_creeps_before_counting():
    """hotel-1 s2, annex-2 s1 (turn9, main 05defbe): the navigator stopped 2.2 m short of
    a corner's end wall, 3.0-3.1 rows of floor ahead; with "forward" next that was taken
    for a stop inside an X and the "forward" used at the corner. With less floor ahead
    than open_rows the follower creeps on first: the floor running out is a corridor end
    (decided as one), floor still there after the creep an X (the "forward")."""
    corner = Drive(["forward", "left"])
    corner.drive(7.0, frame())
    corner.nav.mode, corner.nav.v = END_OF_CORRIDOR, 0.0
    corner.step(frame(ahead=3))
    assert corner.f.taken == [] and corner.f.state == "creep"
    for _ in range(200):
        corner.step(frame(ahead=0))  # the wall reached
        if corner.f.state != "creep":
            break
    assert corner.f.taken == [] and corner.f.state in ("turn", "peek")
    x = Drive(["forward", "left"])
    x.drive(7.0, frame())
    x.nav.mode, x.nav.v = END_OF_CORRIDOR, 0.0
    for _ in range(1000):
        x.step(frame(ahead=3))  # the floor goes on: the crossing's far side
        if x.nav.resumed:
            break
    assert x.f.taken == ["forward"] and x.nav.resumed == 1


def test_an_opening_whose_rise_dips_for_half_a_metre_is_one_junction():
    """The centring swings the outer columns: a side corridor's rise can dip below the
    threshold for 0.5-0.8 m and resume. One opening, one instruction: deciding 0.3 m
    after the first piece closed had counted two junctions (the first a "forward", the
    second turned into with the instruction meant for the next junction)."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame())
    d.drive(0.5, frame(left=4))
    d.drive(0.6, frame())
    d.drive(0.5, frame(left=4))
    d.drive(4.0, frame())
    assert d.f.taken == ["forward"] and d.f.state == "follow"
    assert not any(e.get("junction") == "turned" for e in d.f.events)


def _stem_end(d: Drive, wall_after_m: float) -> float:
    """A T reached from its stem: both sides open, the navigator stops; the floor ahead
    shows 3 rows until the robot is ``wall_after_m`` further on, then none (the wall
    ~1.1 m ahead). Returns (distance moved before the turn, the turn)."""
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    x0, th0 = d.x, d.th
    d.stop_at_end(lambda dth: frame(ahead=0) if abs(dth) > 0.1 or d.x - x0 >= wall_after_m
                  else frame(ahead=3), frames=900)
    return math.hypot(d.x - x0, d.y), math.remainder(d.th - th0, 2 * math.pi)


def test_at_a_corridor_end_the_robot_creeps_to_the_wall_before_turning():
    """The navigator stops 0.3-1.8 m short of the end wall; turning there left the robot
    up to 0.8 m off the crossing corridor's centre-line. It creeps on until the floor
    ahead ends (at most creep_max_m), then decides."""
    d = Drive(["left", "forward"])
    moved, turned = _stem_end(d, 0.5)
    assert 0.45 <= moved <= 0.55 and abs(turned - math.pi / 2) < 0.05
    assert d.f.taken == ["left"]
    near = Drive(["left", "forward"])  # the wall already close: no creep
    moved, _ = _stem_end(near, 0.0)
    assert moved < 0.01 and near.f.taken == ["left"]
    far = Drive(["left", "forward"])   # floor ahead that never ends: creep_max_m at most
    moved, _ = _stem_end(far, 5.0)
    assert abs(moved - FollowerConfig().creep_max_m) < 0.02 and far.f.taken == ["left"]


def test_a_turn_into_the_one_side_seen_is_looked_at_before_it_counts():
    """One side seen, the corridor going on ahead, the turn instructed to that side: the
    follower turns and looks; a wall there (a door's edge seen off-centre) sends it back
    to the axis with the instruction unused."""
    d, turned, wall, turned_wall = _looked_at(_approach_with_left_opening)
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    assert wall.f.taken == [] and abs(turned_wall) < 0.05
    assert any("not a junction" in e.get("note", "") for e in wall.f.events)


def test_an_opening_seen_for_three_metres_still_counts():
    """Off a 2.4 m hall a 1.8 m side corridor kept the rows up for 2.5 m (the outer
    columns see the floor farther ahead); dropping rises longer than 2.5 m as drift
    missed it. Drift is told by the other side's fall, not by the length."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame())
    d.drive(3.0, frame(left=2, right=4))
    d.drive(4.0, frame())
    assert d.f.taken == ["forward"]


def test_a_stop_after_a_one_sided_opening_is_a_corner_however_the_end_was_seen():
    """A corner's opening closes, the navigator sees the end wall (its end_of_corridor
    frame) before the junction is decided and approaches it, then stops short of the
    centre: a corner (no instruction used, the turn into the seen side), not a junction
    turned into."""
    d = Drive(["left", "forward"])
    d.nav.end_once = True
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4))
    d.drive(0.3, frame())          # the opening closes
    d.nav.mode = END_OF_CORRIDOR   # the end seen (flagged once), approached at speed ...
    d.drive(0.8, frame())          # ... the junction decided meanwhile (approach) ...
    assert d.f.state == "approach"
    # ... and the navigator stops: to the right a wall, to the left (seen) a corridor
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert any(e.get("junction") == "corner" for e in d.f.events)


def test_a_junction_soon_after_the_start_is_seen():
    """The baselines learn from start_learn_m and openings count from start_quiet_m: an
    X whose rise begins 1.4 m after the start and is over by 2.7 m (library's first X,
    4.5 m on, was over by 3.1 m of travel) is counted; learning and counting only from
    2 m had missed it."""
    d = Drive(["forward", "left"])
    d.drive(1.4, frame())
    d.drive(1.3, frame(left=4, right=4))
    d.drive(4.0, frame())
    assert d.f.taken == ["forward"]


def test_at_a_far_end_wall_the_creep_reaches_the_crossing_corridor():
    """The navigator stopped 2.9 m short of library's corner far wall: a creep of 0.8 m
    left the robot short of the corner's centre. With the floor ahead ending 1.6 m on,
    the creep goes all the way there before the turn."""
    d = Drive(["left", "forward"])
    moved, turned = _stem_end(d, 1.6)
    assert 1.55 <= moved <= 1.65 and abs(turned - math.pi / 2) < 0.05
    assert d.f.taken == ["left"]


class _Lights:
    """A stand-in for the lights' heading reading: the robot's heading off the new
    corridor's true axis, which lies ``off`` rad beside the odometry's 90 degrees (the
    odometry's turn came out that much off); NaN (not seen) when ``seen`` is False;
    ``flicker``: a wrong reading (a crossing corridor's light) that jumps by this much
    on every other call."""

    def __init__(self, d: Drive, axis: float, seen: bool = True, flicker: float = 0.0) -> None:
        self.d, self.axis, self.seen, self.flicker, self.n = d, axis, seen, flicker, 0

    def __call__(self, img) -> float:
        if not self.seen:
            return math.nan
        self.n += 1
        return math.remainder(self.d.th - self.axis, 2 * math.pi) + self.flicker * (self.n % 2)


def _turn_at_stem(off: float, seen: bool = True, view: bool = True,
                  flicker: float = 0.0) -> Drive:
    d = Drive(["left", "forward"])
    if view:
        d.f.view_heading = _Lights(d, math.pi / 2 + off, seen, flicker)
    _stem_end(d, 0.0)
    return d


def _aligned(d: Drive) -> bool:
    return any(e.get("note") == "aligned on the lights" for e in d.f.events)


def test_a_turn_ends_on_the_axis_the_lights_show():
    """After the odometry's 90 degrees, the lights' heading read over align_frames
    standing frames is turned out: the new corridor's axis 0.12 rad beside the odometry's
    90 degrees (school's turns came out 0.14-0.29 rad off) is reached within 0.03 rad;
    without the reading the turn ends 0.12 rad off."""
    for off in (0.12, -0.12):
        d = _turn_at_stem(off)
        assert abs(math.remainder(d.th - (math.pi / 2 + off), 2 * math.pi)) < 0.03
        assert d.f.taken == ["left"] and _aligned(d)
    bare = _turn_at_stem(0.12, view=False)
    assert abs(math.remainder(bare.th - math.pi / 2, 2 * math.pi)) < 0.03


def test_a_turn_is_not_aligned_on_lights_not_seen_too_far_off_or_disagreeing():
    """Lights not seen (NaN), a reading beyond align_max_rad = 0.15 rad (0.25: school's
    wrong readings were 0.19-0.29 rad, round 4; a crossing corridor's lights at 0.6), or
    readings that jump between frames by more than align_spread_rad (a crossing
    corridor's light seen on every other frame) leave the odometry's turn as it is."""
    for d in (_turn_at_stem(0.12, seen=False), _turn_at_stem(0.25), _turn_at_stem(0.6),
              _turn_at_stem(0.05, flicker=0.08)):
        assert abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.03
        assert d.f.taken == ["left"]
        assert not _aligned(d)


def test_align_reading_needs_consecutive_agreeing_frames():
    """The trusted correction is the median of the longest run of consecutive seen
    frames: 5 of 6 seen in a row and within 0.04 rad gives their median; 5 of 6 seen but
    split by a NaN, or a run spread 0.06 rad, gives none."""
    from lowres_nav.network.follower import align_reading

    cfg = FollowerConfig()
    nan = math.nan
    assert abs(align_reading([nan, 0.10, 0.11, 0.09, 0.10, 0.12], cfg) - 0.10) < 1e-9
    assert math.isnan(align_reading([0.10, 0.11, nan, 0.09, 0.10, 0.12], cfg))
    assert math.isnan(align_reading([0.07, 0.13, 0.10, 0.10, 0.10, 0.10], cfg))
    assert math.isnan(align_reading([0.01, 0.02, 0.01, 0.02, 0.01, 0.02], cfg))


def test_a_forward_at_a_one_sided_opening_is_looked_at_before_it_counts():
    """A door's recess raises one side's rows as a side corridor does (wards-2 seed 2 had
    used the X's "forward" at a door, then turned one junction early). With "forward"
    next and one side seen, the follower looks into that side from the centre: floor
    there uses the "forward"; a wall uses nothing, and the next (real) junction takes
    it. Either way it hands back facing the corridor's axis."""
    real = Drive(["forward", "left"])
    _approach_with_left_opening(real)
    turned = _run_until_handback(real, lambda dth: frame(ahead=6))
    assert real.f.taken == ["forward"] and abs(turned) < 0.05
    assert any(e.get("junction") == "peeked" and e.get("peek") == "left"
               for e in real.f.events)
    door = Drive(["forward", "left"])
    _approach_with_left_opening(door)
    turned = _run_until_handback(door, lambda dth: frame(ahead=6) if abs(dth) < 0.1
                                 else frame(ahead=0))
    assert door.f.taken == [] and abs(turned) < 0.05
    assert any("not a junction" in e.get("note", "") for e in door.f.events)
    door.drive(6.0, frame())
    assert door.f.taken == []  # past it: still unused
    door.drive(1.2, frame(left=4, right=4))  # a real X: the "forward" goes there
    door.drive(4.0, frame())
    assert door.f.taken == ["forward"]


def test_a_forward_look_finding_a_wall_looks_at_the_other_side_too():
    """The rise can be read on the wrong side: in the lead's tenth-session runs 5 of the
    9 real T junctions a forward look turned down had their branch on the side not
    looked at (annex J3 and J4, museum J2). With a wall on the seen side the follower
    looks at the other side from the same axis: floor there uses the "forward"; a wall
    there too uses nothing. Either way it hands back facing the corridor's axis; with
    ``peek_forward_other`` off the first wall ends the look, as before."""
    def branch_right(dth):  # the corridor on the right only
        return frame(ahead=6) if abs(dth) < 0.1 or abs(dth + math.pi / 2) < 0.1 \
            else frame(ahead=0)

    d = Drive(["forward", "left"])
    _approach_with_left_opening(d)
    turned = _run_until_handback(d, branch_right, frames=1500)
    assert d.f.taken == ["forward"] and abs(turned) < 0.05
    notes = [e.get("note", "") for e in d.f.events]
    assert "nothing on the seen side: looking at the other" in notes
    assert any(e.get("junction") == "peeked" and e.get("peek") == "right"
               for e in d.f.events)
    old = Drive(["forward", "left"], FollowerConfig(peek_forward_other=False))
    _approach_with_left_opening(old)
    turned = _run_until_handback(old, branch_right)
    assert old.f.taken == [] and abs(turned) < 0.05
    walls = Drive(["forward", "left"])
    _approach_with_left_opening(walls)
    turned = _run_until_handback(walls, lambda dth: frame(ahead=6) if abs(dth) < 0.1
                                 else frame(ahead=0), frames=1500)
    assert walls.f.taken == [] and abs(turned) < 0.05
    assert "nothing on either side: not a junction" in [e.get("note") for e in walls.f.events]


def test_a_forward_look_is_not_made_at_a_two_sided_junction():
    """Both sides seen: "forward" is taken passing through, without a look."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    d.drive(4.0, frame())
    assert d.f.taken == ["forward"] and not any("peek" in e for e in d.f.events)


def test_after_a_forward_look_the_baselines_start_again():
    """The robot re-centres after the look's stop: on wards-2 the baselines kept from
    before the junction (the robot 0.4 m off-centre there) had counted the re-centring
    as the start of the next opening, which then stayed open too long and was dropped
    (the annex T missed; a door beside the other side hid its fall). After a look, a
    right side two rows higher than before the junction (the other side as before) is
    the new level, not an opening."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame(left=3, right=2))
    d.drive(1.2, frame(left=5, right=2))  # the left side opens (a door's recess)
    _run_until_handback(d, lambda dth: frame(left=3, right=2, ahead=6) if abs(dth) < 0.1
                        else frame(ahead=0))
    assert d.f.taken == []
    recs = [d.step(frame(left=3, right=4)) for _ in range(int(3.0 / (V * DT)))]
    assert not any(r.opening_right or r.opening_left for r in recs)


def test_a_forward_at_a_corner_is_not_looked_at_and_uses_nothing():
    """A corner's one opening with "forward" next and the wall ahead at the centre
    (clinic-2 seed 1): no look (it would find the corner's branch and use the
    "forward"); the navigator's stop at the wall decides: a corner, turned into, the
    "forward" still unused."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4))                 # the corner's opening (left)
    d.drive(2.5, frame(ahead=0))                # on to the centre: the wall ahead
    assert d.f.taken == [] and not any("peek" in e for e in d.f.events)
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert any(e.get("junction") == "corner" for e in d.f.events)


def test_lights_ahead_at_a_one_sided_centre_are_no_corner():
    """school-2 seed 4: at the T at x = 14 (its branch on the left, the hall going on)
    the robot, turned toward the side wall, read 2.5 rows of floor ahead at the centre,
    taken for a corner's wall: the "left" was never used. With ceiling lights in view
    the corridor goes on: the follower looks into the instructed side and uses the
    instruction. Without lights the same reading is still a corner (its two looks)."""
    def look(dth):  # along the hall: floor read short; the branch left; a wall right
        return frame(ahead=2) if abs(dth) < 0.1 else \
            frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)

    runs = {}
    for lights in (12, 0):
        d = Drive(["left", "forward"])
        d.nav.lights = lights
        _approach_with_left_opening(d)
        runs[lights] = (d, _run_until_handback(d, look))
    d, turned = runs[12]
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    assert [e["peek"] for e in d.f.events if "peek" in e] == ["left"]
    d, turned = runs[0]
    assert d.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert [e["peek"] for e in d.f.events if "peek" in e] == ["right", "left"]
    assert any(e.get("junction") == "corner" for e in d.f.events)


def test_the_hold_through_a_junction_steers_to_the_walls_axis_not_a_swing():
    """wards-2 s0: the centring's return to the centre line turned the robot 0.13 rad
    off the corridor just before an opening; the odometry's axis (the median heading)
    took that swing in, and the hold through the junction kept it for 4 m toward a
    wall. The floor-wall lines' vanishing column showed the axis all along: the hold
    steers to it."""
    from lowres_nav import NavigatorConfig
    from lowres_nav.metrics import CENTER_COL, WIDTH
    from lowres_nav.network.junctions import Junction as _Junction

    f = WIDTH / 2.0 / math.tan(math.radians(NavigatorConfig().camera_hfov_deg) / 2.0)
    ends = {}
    for on in (True, False):
        d = Drive(["left"])
        d.f.cfg = replace(d.f.cfg, wall_axis_min=20 if on else 0,
                          hold_axis_frames=240 if on else 60)
        d.nav.config = NavigatorConfig()
        cmd = {"omega": 0.0}

        def step(img, t, _s=d.nav.step, d=d, cmd=cmd):
            # the walls' vanishing column where the true heading (axis 0) puts it
            vp = CENTER_COL + f * math.tan(d.th)
            return replace(_s(img, t), omega=cmd["omega"], wall_vp_col=vp)

        d.nav.step = step
        d.drive(6.0, frame())
        cmd["omega"] = -0.3
        d.drive(0.2, frame())  # 0.5 s: a swing to -0.15 rad (the return to the centre line)
        cmd["omega"] = 0.0
        d.drive(1.0, frame())  # on the swung heading: the odometry's axis follows it
        swung = d.th
        assert -0.17 < swung < -0.13
        d.f._junction = _Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
        d.drive(2.0, frame())
        ends[on] = d.th
    assert abs(ends[True]) < 0.03  # back on the walls' axis
    assert abs(ends[False] - swung) < 0.03  # the old hold: kept the swing


def _stand_and_turn(d: Drive) -> None:
    """Drive 1.2 m on between side walls, then stand at a wall ahead (a T's stem) until the
    follower's turn there ends and the navigator resumes (at most 900 frames)."""
    d.drive(1.2, frame(left=4, right=4))
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    for _ in range(900):
        d.step(frame(ahead=0))
        if d.nav.resumed:
            break


def _walls_drive(instructions, **cfg) -> tuple[Drive, dict]:
    """A Drive whose navigator reports the floor-wall lines' vanishing column where the
    true heading puts it (the corridor's axis at heading 0) and commands ``cmd["omega"]``
    while centring; 6 m on the axis, then a 0.15 rad swing held for 1 m (the odometry's
    axis, the median of the last 60 driving headings, takes the swing in)."""
    from lowres_nav import NavigatorConfig
    from lowres_nav.metrics import CENTER_COL, WIDTH

    f = WIDTH / 2.0 / math.tan(math.radians(NavigatorConfig().camera_hfov_deg) / 2.0)
    d = Drive(instructions, replace(FollowerConfig(), **cfg))
    d.nav.config = NavigatorConfig()
    cmd = {"omega": 0.0}

    def step(img, t, _s=d.nav.step, d=d, cmd=cmd):
        rec = _s(img, t)
        return replace(rec, omega=cmd["omega"] if rec.mode == CENTERING else rec.omega,
                       wall_vp_col=CENTER_COL + f * math.tan(d.th))

    d.nav.step = step
    d.drive(6.0, frame())
    cmd["omega"] = -0.3
    d.drive(0.2, frame())
    cmd["omega"] = 0.0
    d.drive(1.0, frame())
    assert -0.17 < d.th < -0.13
    return d, cmd


def test_a_turn_is_measured_from_the_walls_axis_not_a_swing():
    """annex-1 s0 (follow8): a turn back from a look ended 0.15 rad off the corridor, the
    odometry's axis (the last 0.8 m of headings) having taken in a swing the walls' axis
    did not (0.004 rad from the true axis); homing held that heading 0.6 m off-centre into
    a corner, then read as a dead end. A turn now starts from the walls' axis: a dead end's
    turn back ends facing pi (within 0.03 rad), not pi - 0.15."""
    for walls in (True, False):
        d, _ = _walls_drive(["forward", "left"])
        if not walls:  # (and the odometry's axis of the last 0.8 m: the old rule)
            d.f.cfg = replace(d.f.cfg, wall_axis_min=0, hold_axis_frames=60)
        d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
        for _ in range(600):
            d.step(frame(ahead=0))
            if d.nav.resumed:
                break
        assert any(e.get("junction") == "dead end" for e in d.f.events)
        err = math.remainder(d.th - math.pi, 2 * math.pi)
        if walls:
            assert abs(err) < 0.03
        else:  # the odometry's axis: the swing kept
            assert abs(err + 0.15) < 0.03


def test_a_turn_on_the_walls_axis_trusts_the_lights_only_close_to_it():
    """clinic-2 s1 (main c748bba): after its last turn the lights read 0.148 rad of the
    wrong sign (inside the trusted 0.03-0.15 rad), the alignment turned the robot to
    0.25 rad off the corridor and it hit the wall. A turn measured from the walls' axis
    is off by the odometry's turn error only: a reading beyond align_walls_max_rad = 0.08
    is not turned out there (a 0.12 rad one is, without the walls); 0.05 still is."""
    for off, walls, aligned in ((0.12, True, False), (0.05, True, True),
                                (0.12, False, True)):
        d, _ = _walls_drive(["left", "forward"])
        if not walls:  # the turn from the odometry's axis of the last 0.8 m (the swing)
            d.f.cfg = replace(d.f.cfg, wall_axis_min=0, hold_axis_frames=60)
        d.f.view_heading = _Lights(d, math.pi / 2 + off + (0.0 if walls else d.th))
        _stand_and_turn(d)
        assert d.f.taken == ["left"]
        assert _aligned(d) is aligned, (off, walls)
        if walls and not aligned:
            assert abs(math.remainder(d.th - math.pi / 2, 2 * math.pi)) < 0.03
            assert any("not trusted" in e.get("note", "") for e in d.f.events)


def test_the_route_ends_soon_after_its_last_junction():
    """A user expects the robot to stop at the route's end, clear of its last junction:
    end_m = 2.5 m on after the last instruction (it was 4 m: clinic-2 s1 hit a wall 1.7 m
    past the last junction square, its route already done)."""
    d = Drive(["forward"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    start = None
    for _ in range(2000):
        d.step(frame())
        if start is None and d.f.taken:
            start = (d.x, d.y)
        if d.f.finished:
            break
    assert d.f.taken == ["forward"] and d.f.finished
    assert 2.4 <= math.hypot(d.x - start[0], d.y - start[1]) <= 2.6


def test_a_stop_with_no_opening_seen_and_forward_next_looks_both_ways_for_a_corner():
    """annex-1 s0 (follow8): a corner's branch never seen (the outer columns met the end
    wall, the robot 0.55 m off-centre) and "forward" next: it was a dead end, turned back
    from. Both sides are looked at first: a corridor to the right is the corner, turned
    into, no instruction used; walls both ways still a dead end."""
    for side in (-1.0, 1.0):
        d = Drive(["forward", "left"])
        d.drive(7.0, frame())
        turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(dth - side * math.pi / 2)
                               < 0.1 else frame(ahead=0), frames=900)
        assert d.f.taken == [] and abs(turned - side * math.pi / 2) < 0.05
        assert any(e.get("junction") == "corner" for e in d.f.events)
    dead = Drive(["forward", "left"])
    dead.drive(7.0, frame())
    turned = dead.stop_at_end(lambda dth: frame(ahead=0), frames=900)
    assert dead.f.taken == [] and abs(abs(turned) - math.pi) < 0.05
    assert any(e.get("junction") == "dead end" for e in dead.f.events)


def test_a_stop_just_after_a_pass_is_that_junction_not_a_second_one():
    """Held-out runs (main c748bba) counted one junction twice: a "forward" taken as
    passed (a corner's branch and a door across it read as a junction, its centre
    placed short), then the navigator's stop 0.25 m on at the corridor's end counted the
    same sides as a T's stem and used the next instruction. The pass is given back and
    the stop is looked at both ways: the corner is turned into, no instruction used."""
    d = Drive(["forward", "left", "forward"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    for _ in range(2000):  # on until the pass is counted
        d.step(frame())
        if d.f.taken:
            break
    assert d.f.taken == ["forward"]
    d.drive(0.25, frame())
    turned = d.stop_at_end(lambda dth: frame(ahead=6) if abs(dth - math.pi / 2) < 0.1
                           else frame(ahead=0), frames=900)
    assert d.f.taken == [] and abs(turned - math.pi / 2) < 0.05
    assert any("given back" in e.get("note", "") for e in d.f.events)
    assert any(e.get("junction") == "corner" for e in d.f.events)


def test_a_stop_with_floor_ahead_just_after_a_pass_drives_on_without_a_count():
    """The navigator stopping inside the junction just passed ("forward" next, floor
    ahead) is not a second junction: it drives on, no instruction used (it was taken as
    a "forward" at an "end")."""
    d = Drive(["forward", "forward", "left"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    for _ in range(2000):
        d.step(frame())
        if d.f.taken:
            break
    d.drive(0.25, frame())
    d.nav.mode, d.nav.v = END_OF_CORRIDOR, 0.0
    d.step(frame(ahead=3))
    assert d.nav.resumed == 1 and d.f.taken == ["forward"]


def test_a_side_open_where_the_corridor_begins_is_counted_when_it_falls():
    """annex-1 s1 (follow8): 3.5 m after a corner the T's right branch was in the outer
    columns' view from the turn on (5.0-5.5 rows, then 2.4-3 past it): the new baseline
    learnt the open rows, no rise was seen and the instructed "right" was driven past.
    A corridor whose side starts high (>= reopen_rows over its first early_m) and falls
    by rise_min or more has a junction there: the "right" is taken."""
    d = Drive(["right", "forward"])
    d.drive(1.0, frame(left=2, right=5))   # the right branch in view from the start
    d.drive(1.2, frame(left=2, right=5))
    d.drive(3.0, frame(left=2, right=2))   # past it: the side wall
    for _ in range(600):
        d.step(frame(left=2, right=2, ahead=6))
        if d.f.taken:
            break
    assert d.f.taken == ["right"]


def _short_left(d: Drive) -> None:
    d.drive(6.0, frame())
    d.drive(0.3, frame(left=4))    # a weak branch: open for less than min_open_m
    d.drive(0.3, frame())


def test_a_short_opening_on_the_side_of_the_next_turn_is_looked_into():
    """hotel-2 s1-s2 (turn9, main 05defbe): the T's right off the 2.4 m east corridor
    rose by about a row for 0.5 m and was open 0.16-0.24 m, under min_open_m: dropped,
    the instructed right was driven past to a dead end. A short opening alone on the
    side of the next turn is looked into from its centre: a corridor there is the turn,
    a wall uses nothing (a door); with "forward" next it is dropped as before."""
    d, turned, wall, turned_wall = _looked_at(_short_left)
    assert d.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05
    assert any("short opening" in e.get("note", "") for e in d.f.events)
    assert wall.f.taken == [] and abs(turned_wall) < 0.05
    fwd = Drive(["forward", "left"])
    _short_left(fwd)
    fwd.drive(4.0, frame())
    assert fwd.f.taken == [] and fwd.f.state == "follow"
    off = Drive(["left", "forward"])
    off.f.cfg = replace(off.f.cfg, short_look=False)
    off.f._openings.cfg = off.f.cfg
    _short_left(off)
    off.drive(4.0, frame())
    assert off.f.taken == [] and off.f.state == "follow"


def _ahead_rows(mean_of_eight: list[int]) -> np.ndarray:
    """A frame whose central 8 columns show these rows of floor each."""
    img = frame(ahead=0)
    c0 = (img.shape[1] - 8) // 2
    for k, rows in enumerate(mean_of_eight):
        img[24 - rows:, c0 + k] = 60
    return img


def test_a_forward_look_needs_more_floor_than_a_turn_look():
    """hotel-1 s0 (turn9, main 05defbe): looks from one-sided junctions' centres with
    "forward" next read 4.12 rows ahead at a door's recess and at a corner's branch seen
    short of its centre; each used a "forward" and the route ended two junctions early
    (the 62 real branches looked at in the eighth session's benches: 4.9-5.8). A forward
    look counts above peek_forward_rows = 4.5; a turn's look still above 4."""
    weak = _ahead_rows([4, 4, 4, 4, 4, 4, 5, 5])
    assert abs(floor_ahead(weak, far_rows=6.0) - 4.25) < 1e-6
    door = Drive(["forward", "left"])
    _approach_with_left_opening(door)
    turned = _run_until_handback(door, lambda dth: weak if abs(dth) > 0.1 else frame(ahead=6))
    assert door.f.taken == [] and abs(turned) < 0.05
    assert any("not a junction" in e.get("note", "") for e in door.f.events)
    turn = Drive(["left", "forward"])
    _approach_with_left_opening(turn)
    turned = _run_until_handback(turn, lambda dth: weak)
    assert turn.f.taken == ["left"] and abs(turned - math.pi / 2) < 0.05


def test_a_forward_counted_at_the_centre_ends_the_route_as_far_past_it_as_a_pass():
    """A "forward" counted by a look from a one-sided junction's centre is used at the
    centre, a pass 1 m beyond it (pass_m): with end_m from the use alone, a route whose
    last junction was counted at its centre stopped 0.55 m past the square, short of the
    1 m the scorer needs. Such a "forward" ends pass_m + end_m on; a turn end_m."""
    d = Drive(["forward"])
    _approach_with_left_opening(d)
    _run_until_handback(d, lambda dth: frame(ahead=6))
    assert d.f.taken == ["forward"] and d.f.events[-1]["junction"] == "peeked"
    start = (d.x, d.y)
    for _ in range(2000):
        d.step(frame())
        if d.f.finished:
            break
    assert d.f.finished
    cfg = FollowerConfig()
    assert abs(math.hypot(d.x - start[0], d.y - start[1]) - (cfg.end_m + cfg.pass_m)) < 0.1


def test_a_short_opening_with_a_wall_ahead_at_its_centre_is_not_looked_into():
    """hotel-2 s4 (turn9, c92c010): a corner's branch read as a short opening on the side
    of the next turn, its centre placed 1.6 m short of the end wall; the look found the
    branch and used the "right" at the corner. A short opening's look needs the corridor
    plainly going on at its centre (floor ahead above open_rows); else the corridor's end
    decides (a corner: no instruction used)."""
    d = Drive(["right", "forward"])
    d.drive(6.0, frame())
    d.drive(0.3, frame(right=4))
    for _ in range(400):
        d.step(frame(ahead=3))     # the end wall ~2 m on
        if d.f.state != "follow" and d.f.state != "approach":
            break
    assert d.f.taken == [] and d.f.state == "follow"
    assert any("not looked at" in e.get("note", "") for e in d.f.events)
    assert not any(r.route_state in ("turn", "peek") for r in d.recs)  # no look


def _short_strong_left(d: Drive) -> None:
    d.drive(6.0, frame())
    d.drive(0.25, frame(left=5))   # a branch's far wall seen for a moment: 5 rows, short
    d.drive(0.3, frame())


def test_a_short_opening_reading_a_far_wall_with_forward_next_is_looked_into():
    """museum-2 s0, s2, s3 (the lead's ninth-session runs): the 1.8 m stub T off the
    2.6 m gallery rose to 5.0-5.2 rows for 0.12-0.21 m of travel, under min_open_m: it
    was dropped, the T passed uncounted, and the route's last turn came one junction
    late. Alone and reading short_forward_rows or more, such an opening is looked into
    from its centre with "forward" next: a corridor there uses the "forward", a wall
    uses nothing; a short rise to fewer rows (4: the older test above) is still
    dropped."""
    d = Drive(["forward", "left"])
    _short_strong_left(d)
    start_s = d.f._s
    turned = _run_until_handback(d, lambda dth: frame(ahead=6))
    looked_s = d.f._s
    assert d.f.taken == ["forward"] and abs(turned) < 0.05  # looked, then back on the axis
    assert any("short opening with forward next" in e.get("note", "") for e in d.f.events)
    # the look is made short_shift_m past the usual centre (middle + lookahead_m): a
    # short opening is the near part of its branch (0.3-0.6 m short in those runs)
    cfg = d.f.cfg
    assert looked_s - start_s > cfg.lookahead_m + cfg.short_shift_m - 0.6
    wall = Drive(["forward", "left"])
    _short_strong_left(wall)
    _run_until_handback(wall, lambda dth: frame(ahead=6) if abs(dth) < 0.1
                        else frame(ahead=0))
    assert wall.f.taken == []
    # a corner's branch seen short (a wall close ahead): not looked at, nothing used
    corner = Drive(["forward", "left"])
    corner.drive(6.0, frame())
    corner.drive(0.25, frame(left=5, ahead=2))
    corner.drive(3.0, frame(ahead=2))
    assert corner.f.taken == [] and corner.f.state == "follow"
    assert not any(e.get("peek") for e in corner.f.events)


def test_a_route_ending_with_a_turn_drives_further_past_the_junction():
    """The new corridor leaves the junction square half the crossing corridor's width
    on (1.3 m off museum's gallery): routes ending with a turn stopped 0.95-1.35 m past
    their last square in the lead's ninth-session runs, and the scorer needs 1 m. After
    a turn the route ends end_m + end_turn_m on; after a "forward" passed, end_m."""
    d = Drive(["left"])
    d.drive(6.0, frame())
    d.drive(1.2, frame(left=4, right=4))
    start = None
    for _ in range(3000):
        rec = d.step(frame())
        if start is None and d.f.taken and rec.route_state == "follow":
            start = (d.x, d.y)  # the turn done
        if d.f.finished:
            break
    assert d.f.taken == ["left"] and d.f.finished
    assert 2.9 <= math.hypot(d.x - start[0], d.y - start[1]) <= 3.1
