"""The navigator rules the event-frame settings switch on, driven from tables of percepts.

* ``corridor_ttc_skip_s``: the corridor's own TTC is not sampled in the first seconds of
  a corridor (a robot leaving its start or a turn reads TTCs 2-3 times the corridor's on
  event frames), so those readings cannot make every later one look like a wall;
* ``corridor_ttc_min_samples``: the corridor TTC exists only once that many samples are
  in, so a few high early readings are not its median;
* ``homing_heading_gain``: homing steers back to the heading the lights were followed on
  (the commanded turns integrated, without the turn budget's leak), not only by the
  homing shift;
* ``turn_accept_frames`` (phase 5): a turn into a new corridor is accepted only once its
  lights have stayed centred for 8 frames, not at the edge of the acceptance window;
* ``corridor_max_turn_rad`` with ``corridor_turn_memory_s`` (phase 5): a tight, leaky turn
  budget blocks a swing toward the next corridor's lights but not the slow correction of
  a wheel bias.
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.events.tuning import EVENT_FRAME_OVERRIDES, event_navigator_config
from lowres_nav.navigator import CENTERING, HOMING, WALL_STOP, Percepts

IMG = np.full((24, 32), 100, np.uint8)
DT = 1 / 30


def P(light_col=15.5, ttc=math.inf, shift=0):
    n_light = 0 if light_col is None else 6
    return Percepts(IMG, DT, 6.0, 6.0, n_light, light_col, 0.1, ttc, 15, shift, 0.2)


def test_early_corridor_ttc_is_not_the_corridor_s_own():
    # the first 2 s read a TTC three times the corridor's (leaving the start), then it is
    # the corridor's 250 frames: with the skip the corridor TTC is 250 and driving goes on;
    # without it the early samples set the reference and the ordinary TTC reads as a wall
    rows = [P(ttc=750.0)] * 60 + [P(ttc=250.0)] * 240
    skip = Navigator(NavigatorConfig(corridor_ttc_skip_s=2.5, collision_ttc_ratio=0.4))
    modes = [skip.decide(p)[0] for p in rows]
    assert set(modes) == {CENTERING}
    assert skip._corridor_ttc == 250.0
    plain = Navigator(NavigatorConfig(collision_ttc_ratio=0.4))
    modes = [plain.decide(p)[0] for p in rows]
    assert WALL_STOP in modes  # 250 / 750 = 0.33 <= 0.4: "a wall"


def test_corridor_ttc_skip_restarts_after_each_turn():
    nav = Navigator(NavigatorConfig(corridor_ttc_skip_s=1.0))
    for _ in range(20):  # 0.67 s: nothing sampled yet
        nav.decide(P(ttc=300.0))
    assert math.isnan(nav._corridor_ttc)
    for _ in range(40):
        nav.decide(P(ttc=300.0))
    assert nav._corridor_ttc == 300.0


def test_corridor_ttc_waits_for_its_minimum_samples():
    # samples every 3 frames at first: three high ones, then the corridor's own
    rows = [P(ttc=900.0)] * 9 + [P(ttc=250.0)] * 30
    three = Navigator(NavigatorConfig())
    for p in rows[:10]:
        three.decide(p)
    assert three._corridor_ttc == 900.0  # the median of the first three
    ten = Navigator(NavigatorConfig(corridor_ttc_min_samples=10))
    for p in rows[:10]:
        ten.decide(p)
    assert math.isnan(ten._corridor_ttc)
    for p in rows[10:]:
        ten.decide(p)
    assert ten._corridor_ttc == 250.0  # 3 high, 7 of the corridor's: the median is its own


def _homing_after_a_swing(cfg: NavigatorConfig) -> tuple[Navigator, float]:
    """Centre on lights ahead for 4 s, swing right (lights far off to the right: not the
    corridor's axis), then lose the lights; returns the navigator in homing and the
    commanded turn."""
    nav = Navigator(cfg)
    turned = 0.0
    for p in [P()] * 120 + [P(light_col=25.0)] * 20:
        omega = nav.decide(p)[3]
        turned += omega * DT
    for _ in range(cfg.lights_lost_frames):
        turned += nav.decide(P(light_col=None))[3] * DT
    assert nav.mode == HOMING
    return nav, turned


def test_homing_returns_to_the_corridor_heading_by_the_commanded_turns():
    base = dict(light_smoothing=1.0, homing_max_turn_rad=1.0)
    nav, turned = _homing_after_a_swing(NavigatorConfig(homing_heading_gain=0.5, **base))
    assert turned < -0.15  # the swing
    for _ in range(300):  # the homing shift says nothing (0): the heading hold steers back
        turned += nav.decide(P(light_col=None))[3] * DT
    assert abs(turned) < 0.03
    off, turned_off = _homing_after_a_swing(NavigatorConfig(**base))
    for _ in range(300):
        turned_off += off.decide(P(light_col=None))[3] * DT
    assert turned_off < -0.15  # the plain homing holds the swung heading


def test_event_settings_switch_the_rules_on():
    cfg = event_navigator_config()
    assert cfg.homing_heading_gain > 0 and cfg.corridor_ttc_skip_s > 0
    assert cfg.corridor_ttc_min_samples > 3
    camera = NavigatorConfig()  # the camera's defaults: the rules are off
    assert (camera.homing_heading_gain, camera.corridor_ttc_skip_s,
            camera.corridor_ttc_min_samples) == (0.0, 0.0, 3)
    assert set(EVENT_FRAME_OVERRIDES) >= {"homing_heading_gain", "corridor_ttc_skip_s",
                                          "corridor_ttc_min_samples", "turn_accept_frames",
                                          "corridor_max_turn_rad", "corridor_turn_memory_s"}
    # ends on event frames come late (0.5-1.2 m out): a shorter approach
    assert cfg.end_approach_m < camera.end_approach_m


# --- phase 5: the turn into a new corridor, and the corridor's turn budget -------------

def _turning(cfg: NavigatorConfig) -> Navigator:
    """A navigator that has driven, met a blank wall and started its search turn."""
    nav = Navigator(cfg)
    for _ in range(10):
        nav.decide(P())
    nav.decide(Percepts(IMG, DT, 0.5, 6.0, 0, None, 0.1, math.inf, 15, 0, 0.2))  # wall stop
    for _ in range(cfg.stop_frames):
        mode = nav.decide(P(light_col=None))[0]
    assert mode == "turning"
    return nav


def _accept_column(cfg: NavigatorConfig) -> float:
    """Turn in place past turn_min_rad with no lights, then let a light sweep in from the
    left edge at the speed the turn moves the view (turn_omega / 2 deg per px); the light
    column on the frame the turn is accepted."""
    nav = _turning(cfg)
    past = int(cfg.turn_min_rad / (cfg.turn_omega * DT)) + 2
    for _ in range(past):
        assert nav.decide(P(light_col=None))[0] == "turning"
    px_per_frame = math.degrees(cfg.turn_omega * DT) / 2.0  # 64 deg lens, 32 px
    col = 0.0
    while col < 31.0:
        mode, event = nav.decide(P(light_col=col))[:2]
        if event == "corridor_found":
            return col
        col += px_per_frame
    raise AssertionError("the turn never accepted the corridor")


def test_turn_is_accepted_only_once_the_new_corridor_is_centred():
    # the camera's two frames accept lights at the edge of the +-5 px window (the new
    # corridor still 8-10 deg off, which from 2 m before a corner is its wall); the event
    # settings' frames accept them within a pixel and a half of the centre
    camera = _accept_column(NavigatorConfig())
    events = _accept_column(event_navigator_config())
    assert camera < 15.5 - 4.0
    assert abs(events - 15.5) <= 1.5
    assert event_navigator_config().turn_accept_frames > NavigatorConfig().turn_accept_frames


def _budget_run(cfg: NavigatorConfig, light_cols) -> list[float]:
    nav = Navigator(cfg)
    return [nav.decide(P(light_col=c))[3] for c in light_cols]


def test_event_turn_budget_blocks_a_swing_but_not_a_slow_bias_correction():
    cfg = event_navigator_config().replace(light_smoothing=1.0)
    settle = [15.5] * int(cfg.min_corridor_s / DT + 5)
    # a swing: lights 6 px left for 3 s (the next corridor's, through the opening ahead)
    swing = _budget_run(cfg, settle + [9.5] * 90)
    turned = sum(w * DT for w in swing[len(settle):])
    # blocked at the limit, then freed only at limit / memory (0.03 rad/s)
    assert turned <= cfg.corridor_max_turn_rad + 3.0 * cfg.corridor_max_turn_rad / \
        cfg.corridor_turn_memory_s + 0.02
    # the camera's budget lets the same swing turn further than that
    cam = _budget_run(NavigatorConfig(light_smoothing=1.0), settle + [9.5] * 90)
    assert sum(w * DT for w in cam[len(settle):]) > NavigatorConfig().corridor_max_turn_rad
    # a wheel bias: centring asks a steady 0.025 rad/s (lights 0.5 px left) for a minute;
    # the leaky budget (corridor_turn_memory_s) never clamps it
    bias = _budget_run(cfg, settle + [15.0] * 1800)
    assert min(bias[len(settle):]) > 0.02
