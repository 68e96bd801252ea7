"""The navigator rules the event-frame settings switch on, driven from tables of percepts.

* ``corridor_ttc_skip_s``: the corridor's own TTC is not sampled in the first seconds of
  a corridor (a robot leaving its start or a turn reads TTCs 2-3 times the corridor's on
  event frames), so those readings cannot make every later one look like a wall;
* ``corridor_ttc_min_samples``: the corridor TTC exists only once that many samples are
  in, so a few high early readings are not its median;
* ``homing_heading_gain``: homing steers back to the heading the lights were followed on
  (the commanded turns integrated), not only by the homing shift.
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
                                          "corridor_ttc_min_samples"}
