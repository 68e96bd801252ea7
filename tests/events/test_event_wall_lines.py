"""The floor-wall lines on event frames (``corridor_offset_events``, the navigator's
``wall_event_activity_s``): the offset from the running activity of constructed event
frames and of the simulator's, and centring steering on it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.corridor_offset import (corridor_offset, corridor_offset_events,
                                        corridor_offset_events_through, event_activity,
                                        floor_wall_points_events)
from lowres_nav.events.tuning import EVENT_WALL_OVERRIDES, event_navigator_config
from lowres_nav.navigator import CENTERING, HOMING, Percepts

DT = 1 / 30


def _event_frame(rng, vp_col=15.5, slope_left=0.4, slope_right=0.4, vp_row=17.0):
    """One 24x32 event frame (silent 128) of a robot driving along a corridor: the walls
    above the two floor-wall lines through (vp_row, vp_col) nearly silent (noise of a few
    grey levels), the floor below them firing ON and OFF cells of its texture."""
    rows, cols = np.mgrid[0:24, 0:32] + 0.5
    left = vp_row + slope_left * (vp_col - cols)
    right = vp_row + slope_right * (cols - vp_col)
    floor = rows > np.where(cols < vp_col, left, right)
    img = 128.0 + rng.normal(0.0, 3.0, (24, 32))
    fired = floor & (rng.random((24, 32)) < 0.5)
    img[fired] += rng.choice([-1.0, 1.0], int(fired.sum())) * rng.uniform(20, 60, int(fired.sum()))
    return np.clip(img, 0, 255).astype(np.uint8)


def _activity(frames, weight=DT / 1.0):
    act = None
    for f in frames:
        act = event_activity(act, f, weight)
    return act


def test_activity_is_the_running_mean_of_the_distance_from_silent():
    a = event_activity(None, np.full((24, 32), 138, np.uint8), 0.5)
    assert np.all(a == 10.0)
    a = event_activity(a, np.full((24, 32), 98, np.uint8), 0.5)
    assert np.all(a == 20.0)  # |98 - 128| = 30, halfway from 10


def test_the_offset_from_constructed_event_frames():
    rng = np.random.default_rng(0)
    centre = _activity([_event_frame(rng) for _ in range(30)])
    o = corridor_offset_events(centre)
    assert o.seen and o.offset == pytest.approx(0.0, abs=0.1)
    assert o.vp_col == pytest.approx(15.5, abs=1.0)
    left = _activity([_event_frame(rng, slope_left=0.6, slope_right=0.2) for _ in range(30)])
    o = corridor_offset_events(left)
    assert o.offset == pytest.approx(0.5, abs=0.15)  # d_l / d_r = 1 / 3
    right = _activity([_event_frame(rng, slope_left=0.2, slope_right=0.6) for _ in range(30)])
    assert corridor_offset_events(right).offset == pytest.approx(-0.5, abs=0.15)
    # the boundary: the rise to the active floor, between the rows
    rows, ok = floor_wall_points_events(centre)
    assert ok[0] and rows[0] == pytest.approx(17.0 + 0.4 * 15.0, abs=1.0)
    # the camera's rule (a drop of grey level to a darker floor) reads no such line
    # in a single event frame: the floor's ON and OFF cells are no darker on average
    assert not corridor_offset(_event_frame(rng, slope_left=0.6, slope_right=0.2)).seen
    # a silent frame (a robot at rest) or one active all over: no lines
    assert not corridor_offset_events(np.zeros((24, 32), np.float32)).seen
    assert not corridor_offset_events(np.full((24, 32), 30.0, np.float32)).seen
    with pytest.raises(ValueError):
        floor_wall_points_events(np.zeros(5))


def P(img, light_col=15.5, n_light=6):
    return Percepts(img, DT, 6.0, 6.0, n_light, light_col, 0.1, math.inf, 15, 0, 0.2)


def _drive(nav, frames, light_col=15.5):
    return [nav.decide(P(f, light_col)) for f in frames]


def _nav(cfg, corridor_s=10.0):
    nav = Navigator(cfg.replace(kernel="numpy"))
    nav._started = True
    nav._corridor_s = corridor_s
    return nav


def _drive_turning(nav, offset_slopes, frames, light_col=15.5, f=25.6, warm=0):
    """Centre ``frames`` event frames of a robot at a fixed offset (slopes) whose heading
    follows the commanded turns (the lines meet at ``cx + f tan(heading)``), the first
    ``warm`` of them with the lights centred: the commands and the heading (rad, > 0
    left) after each."""
    rng = np.random.default_rng(7)
    heading, out = 0.0, []
    for i in range(frames):
        img = _event_frame(rng, vp_col=15.5 + f * math.tan(heading), slope_left=offset_slopes[0],
                           slope_right=offset_slopes[1])
        o = nav.decide(P(img, 15.5 if i < warm else light_col))
        heading += o[3] * DT
        out.append((o, heading))
    return out


def test_event_centring_steers_on_the_floor_wall_lines_not_the_lights():
    cfg = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
    assert cfg.wall_event_activity_s > 0.0 and cfg.wall_event_max_rad > 0.0
    # the robot left of the centre line (left wall near), its lights centred in the view:
    # it turns right toward the centre line, but no further than the sightings' limit
    out = _drive_turning(_nav(cfg), (0.6, 0.2), 90)
    assert all(o[0] == CENTERING for o, _ in out)
    assert min(o[3] for o, _ in out) < -0.1
    # past 0.08 rad the sightings stop (the smoothed offset holds 10 frames, then the
    # centred lights take over): it stops turning there
    assert -0.2 < out[-1][1] < -0.03
    # the old event rules (no wall centring on event frames): the centred lights, no turn
    old = _drive_turning(_nav(cfg.replace(wall_event_activity_s=0.0)), (0.6, 0.2), 90)
    assert all(abs(o[3]) < 1e-9 for o, _ in old)
    # on the centre line, the walls seen, then the lights 6 px left (a row beside the
    # left wall): the walls hold the robot where it is, the lights alone turned it left
    # (from the corridor's start: its first 2 s give the activity and the axis)
    out = _drive_turning(_nav(cfg, 0.0), (0.4, 0.4), 150, light_col=9.5, warm=90)
    assert all(abs(o[3]) < 0.05 for o, _ in out[90:])
    assert all(abs(h) < 0.02 for _, h in out)
    old = _drive_turning(_nav(cfg.replace(wall_event_activity_s=0.0), 0.0), (0.4, 0.4), 150,
                         light_col=9.5, warm=90)
    assert old[-1][1] > 0.1  # turned left toward the lights until the turn budget blocked


def test_the_walls_heading_is_the_commanded_turns_not_the_activity_s_column():
    """Centred on the walls facing the axis, the robot is turned 0.06 rad left (a swing
    the controller drove: ``executed``) while the activity of the last second still shows
    the lines of the straight view (the event frames' window lags). Round 11 reads the
    heading from the commanded turn and steers back right; round 10 took the activity's
    vanishing column, which still said "straight", and held the new heading."""
    rng = np.random.default_rng(4)

    def omega_after_swing(cfg):
        nav = _nav(cfg)
        for _ in range(60):  # settled on the centre line, facing the axis
            nav.decide(P(_event_frame(rng)))
        for _ in range(6):  # 0.3 rad/s for 0.2 s: 0.06 rad left
            nav.decide(P(_event_frame(rng)))
            nav.executed(0.3)
        return nav.decide(P(_event_frame(rng)))[3]

    cfg = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
    assert omega_after_swing(cfg) < -0.04  # 0.05 x (15.5 + 25.6 tan 0.06 - 15.5) = 0.077
    old = cfg.replace(wall_event_max_rad=0.0)  # round 10's rule
    assert abs(omega_after_swing(old)) < 0.03


def test_no_wall_sightings_just_after_a_turn():
    """A corridor begun after a turn: the activity still holds the last corridor's view
    (the robot was left of its centre line), the new view is centred. Round 10 steered
    on the stale lines within a fifth of a second; round 11 takes none in the corridor's
    first min_corridor_s (its heading is counted from there) nor while the turn is in
    the activity's window."""
    rng = np.random.default_rng(5)

    def omegas(cfg):
        nav = _nav(cfg, corridor_s=0.0)
        nav._wall_activity = _activity([_event_frame(rng, slope_left=0.6, slope_right=0.2)
                                        for _ in range(30)])
        nav._wall_swing = 1.2  # a 90 deg turn just ended
        return [nav.decide(P(_event_frame(rng)))[3] for _ in range(45)]

    cfg = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
    assert all(abs(w) < 1e-9 for w in omegas(cfg))
    assert min(omegas(cfg.replace(wall_event_max_rad=0.0))) < -0.1


def test_event_homing_steers_on_the_floor_wall_lines_while_seen():
    """Homing (no lights) with the walls seen: the robot left of the centre line steers
    right; without the rule homing holds its heading (offset-row seed 1 homed 24 s under a
    row hung off the walls' centre and drifted 1.1 m)."""
    rng = np.random.default_rng(2)
    frames = [_event_frame(rng, slope_left=0.6, slope_right=0.2) for _ in range(60)]

    def omegas(cfg):
        nav = Navigator(cfg.replace(kernel="numpy"))
        nav._started = True
        nav.mode = HOMING
        nav._corridor_s = 10.0
        nav.set_home(frames[0])
        return [nav.decide(P(f, None, 0))[:4] for f in frames]

    cfg = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
    out = omegas(cfg)
    assert all(o[0] == HOMING for o in out)
    # once the activity shows the lines (under a second: 5 sightings), until the
    # corridor's turn budget (0.15 rad) stops the swing
    assert all(o[3] < -0.1 for o in out[30:45])
    old = omegas(cfg.replace(wall_event_activity_s=0.0))
    assert all(abs(o[3]) < 1e-9 for o in old[:36])  # the heading hold: straight on


def test_the_turn_budget_does_not_block_the_walls():
    """Settled, with the corridor's turn budget spent to the left (0.2 rad > 0.15): the
    lights pulling further left are blocked as before, the floor-wall lines are not (dim
    seed 2: back from a wrong swing, the budget blocked every turn toward the centre line
    for 19 s)."""
    rng = np.random.default_rng(3)
    right_of_centre = [_event_frame(rng, slope_left=0.2, slope_right=0.6) for _ in range(40)]
    plain = [_event_frame(rng, slope_left=0.0, slope_right=0.0) for _ in range(40)]

    def last_omega(cfg, frames, light_col):
        nav = Navigator(cfg.replace(kernel="numpy"))
        nav._started = True
        out = None
        for f in frames:
            nav._corridor_s, nav._settled, nav._corridor_turn = 10.0, True, 0.2
            out = nav.decide(P(f, light_col))
        return out[3]

    cfg = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
    assert cfg.corridor_max_turn_rad < 0.2
    assert last_omega(cfg, right_of_centre, 15.5) > 0.1  # the walls: left, to the centre line
    assert last_omega(cfg, plain, 9.5) == 0.0  # no walls, the lights: blocked


def test_the_defaults_are_unchanged():
    # the camera's are off; the event frames' are on since session 9 (docs/events.md), off
    # in event_navigator_config(walls=False) (configs/events-nowalls.toml)
    assert event_navigator_config().wall_event_activity_s == 1.0
    assert event_navigator_config().wall_event_max_rad == 0.08
    assert event_navigator_config(walls=False).wall_event_activity_s == 0.0
    assert event_navigator_config(walls=False).wall_event_max_rad == 0.0
    assert NavigatorConfig().wall_event_activity_s == 0.0
    assert NavigatorConfig().wall_event_max_rad == 0.0
    assert NavigatorConfig().wall_event_lean == 0.0 and NavigatorConfig().wall_event_jump == 0.0


def _corridor(width: float):
    from lowres_nav.sim.world import parse_world

    seg = {"name": "A", "start": [0.0, 0.0], "end": [30.0, 0.0], "width": width,
           "lights": [{"first_m": 1.5, "spacing_m": 2.5}],
           "doors": [{"side": "left", "at_m": 4.0}, {"side": "right", "at_m": 5.5}]}
    return parse_world({"segments": [seg], "goal": {"distance_m": 5.0}}, "test.toml")


def test_simulated_event_frames_give_the_offset():
    """The DAVIS346 model (daylight) at the navigator's 30 frames/s, driving 6 m at 0.4
    m/s along a 2.2 m corridor at lateral offsets -0.4, 0 and +0.4 m, facing along the
    axis, the activity over 1 s (the event configuration's): after the first second the
    lines are seen in at least 70 % of the frames and the median offset is within 0.12 m
    of the truth (measured: seen in 0.81, 0.99, 0.98 of the frames, medians -0.38, -0.03,
    +0.31 m; the estimate reads short of the truth, not past it)."""
    from lowres_nav import metrics
    from lowres_nav.sim.robot import Pose
    from lowres_nav.sim.sensors import make_sensor

    world, half, fps = _corridor(2.2), 1.1, 30.0
    medians = []
    for y in (-0.4, 0.0, 0.4):
        sensor = make_sensor("events", world, 1)
        act, got, n = None, [], 0
        for i in range(int(6.0 / 0.4 * fps)):
            frame = sensor.capture(i / fps, Pose(1.0 + 0.4 * i / fps, y, 0.0))
            act = event_activity(act, metrics.downsample(frame), 1.0 / fps)
            if i >= fps:
                n += 1
                o = corridor_offset_events(act)
                if o.seen:
                    got.append(o.offset * half)
        assert len(got) >= 0.7 * n, (y, len(got), n)
        assert np.median(got) == pytest.approx(y, abs=0.12), (y, np.median(got))
        medians.append(np.median(got))
    assert medians[0] < medians[1] < medians[2]


def test_the_lines_through_a_known_vanishing_point():
    """corridor_offset_events_through: the two slopes through a given point (a heading
    known from the commanded turns), offsets 0 and +-0.5 as the free fit reads them; lines
    that do not lean down toward their side, or too few points, are not seen."""
    rng = np.random.default_rng(8)
    vp = 15.5 + 25.6 * math.tan(0.1)  # facing 0.1 rad left of the axis
    for slopes, want in (((0.4, 0.4), 0.0), ((0.6, 0.2), 0.5), ((0.2, 0.6), -0.5)):
        act = _activity([_event_frame(rng, vp_col=vp, slope_left=slopes[0],
                                      slope_right=slopes[1]) for _ in range(30)])
        o = corridor_offset_events_through(act, vp, 17.0)
        assert o.seen and o.offset == pytest.approx(want, abs=0.12), (slopes, o)
        assert o.vp_col == vp and o.points_left >= 4 and o.points_right >= 4
    assert not corridor_offset_events_through(np.zeros((24, 32), np.float32), vp, 17.0).seen
    flat = _activity([_event_frame(rng, slope_left=0.0, slope_right=0.0) for _ in range(30)])
    assert not corridor_offset_events_through(flat, 15.5, 17.0).seen


def test_simulated_event_frames_facing_off_the_axis():
    """The DAVIS346 model (daylight), on the centre line of a 2.2 m corridor driving 8 s
    at 0.4 m/s along a heading 0.1 rad left or right of the axis (open loop, the activity
    over 1 s, frames from 2 s on; measured: the numbers in brackets, +0.1 / -0.1 rad).
    Round 10 steered on the activity's own vanishing column and offset: the column's
    heading scatters (90 % error 0.17 / 0.20 rad) and the offset leans (median error
    +0.01 / +0.31 of the half width, 90 % 0.24 / 0.61). The lines fitted through the true
    heading's vanishing point, lean-corrected (2.0 per rad, the event settings), read
    the offset with median error -0.03 / +0.12, 90 % 0.11 / 0.20."""
    from lowres_nav import metrics
    from lowres_nav.sim.robot import Pose
    from lowres_nav.sim.sensors import make_sensor
    from lowres_nav.vanishing import camera_geometry

    f, cx, _, horizon = camera_geometry(32, 24, 64.0, 12.0)
    lean = EVENT_WALL_OVERRIDES["wall_event_lean"]
    world, half, fps = _corridor(2.2), 1.1, 30.0
    for phi in (0.1, -0.1):
        sensor = make_sensor("events", world, 1)
        act, vp_err, free, thr = None, [], [], []
        for i in range(int(8.0 * fps)):
            t = i / fps
            pose = Pose(1.0 + 0.4 * t * math.cos(phi), 0.4 * t * math.sin(phi), phi)
            act = event_activity(act, metrics.downsample(sensor.capture(t, pose)), 1.0 / fps)
            if i < 2 * fps:
                continue
            truth = 0.4 * (t - 0.5) * math.sin(phi) / half  # the window's middle
            o = corridor_offset_events(act)
            if o.seen:
                vp_err.append(math.atan((o.vp_col - cx) / f) - phi)
                free.append(o.offset - truth)
            o = corridor_offset_events_through(act, cx + f * math.tan(phi), horizon)
            if o.seen:
                thr.append(o.offset + lean * phi - truth)
        assert len(free) >= 60 and len(thr) >= 90, (phi, len(free), len(thr))
        assert np.quantile(np.abs(vp_err), 0.9) > 0.15, phi
        assert abs(np.median(thr)) <= 0.15, (phi, np.median(thr))
        assert np.quantile(np.abs(thr), 0.9) < np.quantile(np.abs(free), 0.9), phi
