"""Phase 6 rules for event frames, on constructed event frames and tables of percepts.

* ``lights_found_col_px`` 3 and ``lights_found_frames`` 10: homing ends only on lights
  that stay within 3 px of the centre for 10 frames. Event frames show short-lived
  single-cell "lights" 3.6-6 px off centre on the ceiling's edges and the end wall's top
  corners once the last ceiling light has passed (and in ``no-lights`` all along); with the
  camera's 8 px and 3 frames the navigator centred on them and turned into a side wall.
  Tested on integrated event frames built from hand-made event lists.
* ``homing_heading_gain`` with the homing limit: the limit that stops homing steering
  far from its home view no longer blocks the heading hold turning back to the corridor's
  heading (``straight`` seed 1: homing held a stray light's -0.2 rad into the side wall).
* ``homing_axis_memory_s`` 3 s: the heading hold returns to the heading the lights were last
  followed on, carried on at the rate of the commands that kept it (a wheel bias), not to
  the mean heading of the whole corridor.
* ``obstacle_confirm_frames`` 6: the relative obstacle test (filtered TTC at most
  ``collision_ttc_ratio`` of the corridor's) must hold for 6 frames in a row, not one;
  the safety TTC still stops at once.
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator, NavigatorConfig, metrics
from lowres_nav.events.core import US, Events
from lowres_nav.events.frames import EventFramer, FrameSpec
from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import CENTERING, HOMING, WALL_STOP, Percepts

SENSOR = (320, 240)  # 10 x 10 sensor pixels per working cell
FPS = 30
FRAME_US = US // FPS


def _frames(stray: tuple[int, int] | None, first: int, count: int, n: int = 60, seed: int = 0,
            warm_up: int = 45):
    """``n`` integrated event frames (32 x 24) of a textured scene: every frame each cell
    gets a few events of a fixed random polarity pattern (a corridor's edges, static in
    this scripted view), and frames ``first`` .. ``first + count - 1`` also get a burst
    of ON events in the one cell ``stray`` (row, col): a single-cell "light". The
    ``warm_up`` frames before them (1.5 s, as the simulator's pre-roll) are not returned."""
    rng = np.random.default_rng(seed)
    framer = EventFramer(FrameSpec(), SENSOR, kernel="numpy")
    pattern = rng.random((24, 32)) < 0.5  # the sign of each cell's edges
    rows, cols = np.mgrid[0:24, 0:32]
    out = []
    for k in range(-warm_up, n):
        t0 = (k + warm_up) * FRAME_US
        # two events per cell per frame, at random pixels of the cell, random times
        cy = np.repeat(rows.ravel(), 2)
        cx = np.repeat(cols.ravel(), 2)
        on = np.repeat(pattern.ravel(), 2) ^ (rng.random(cy.size) < 0.2)
        xs = [cx * 10 + rng.integers(0, 10, cx.size)]
        ys = [cy * 10 + rng.integers(0, 10, cy.size)]
        ons = [on]
        if stray is not None and first <= k < first + count:
            r, c = stray
            m = 60  # a bright burst: 60 ON events in the cell
            xs.append(c * 10 + rng.integers(0, 10, m))
            ys.append(r * 10 + rng.integers(0, 10, m))
            ons.append(np.ones(m, bool))
        x = np.concatenate(xs).astype(np.uint16)
        y = np.concatenate(ys).astype(np.uint16)
        p = np.concatenate(ons)
        t = np.sort(t0 + rng.integers(0, FRAME_US, x.size)).astype(np.int64)
        framer.push(Events(t, x, y, p))
        frame = framer.frame(t0 + FRAME_US)
        if k >= 0:
            out.append(frame)
    return out


def _modes(cfg: NavigatorConfig, frames) -> list[str]:
    nav = Navigator(cfg.replace(kernel="numpy"))
    return [nav.step(f, k / FPS).mode for k, f in enumerate(frames)]


def test_constructed_stray_is_a_light_to_the_detector():
    # the construction is what the suite's runs showed: the peak detector takes the
    # burst cell for a ceiling light (so the rule below is what keeps it out)
    frames = _frames((2, 11), first=20, count=8)
    params = event_navigator_config().peak_light_params()
    n, col = metrics.peak_light_stats(metrics.downsample(frames[24]), **params)
    assert n >= 1 and abs(col - 11) < 0.5
    n0, _ = metrics.peak_light_stats(metrics.downsample(frames[10]), **params)
    assert n0 == 0  # the textured scene alone has no light


def test_stray_light_off_centre_does_not_end_homing_on_event_settings():
    # a single-cell "light" 4.5 px left of the centre for 8 frames (0.27 s)
    frames = _frames((2, 11), first=20, count=8)
    camera = _modes(NavigatorConfig(), frames)
    events = _modes(event_navigator_config(), frames)
    assert camera[10] == HOMING and events[10] == HOMING  # no lights: homing
    assert CENTERING in camera[20:30]  # the camera's settings centre on it
    assert CENTERING not in events[10:]


def test_short_stray_near_the_centre_does_not_end_homing_either():
    # 2.5 px off centre (inside the 3 px), a burst of two frames that the leaky integral
    # shows for 9 frames: not the 10 needed
    frames = _frames((3, 13), first=20, count=2)
    assert CENTERING in _modes(NavigatorConfig(), frames)[20:30]
    assert CENTERING not in _modes(event_navigator_config(), frames)[10:]


def test_a_light_that_stays_ahead_still_ends_homing():
    # a light 1.5 px off centre for 20 frames: found after 10
    frames = _frames((2, 14), first=20, count=20)
    modes = _modes(event_navigator_config(), frames)
    assert modes[25] == HOMING
    assert CENTERING in modes[30:40]


# --- tables of percepts --------------------------------------------------------------

IMG = np.full((24, 32), 100, np.uint8)
DT = 1 / 30


def P(light_col=15.5, ttc=math.inf, shift=0):
    n_light = 0 if light_col is None else 6
    return Percepts(IMG, DT, 6.0, 6.0, n_light, light_col, 0.1, ttc, 15, shift, 0.2)


def _homing_held_off_axis(cfg: NavigatorConfig) -> float:
    """Centre on lights ahead for 4 s, swing right after lights 6 px off (a stray), lose
    them, then home for 10 s on a homing shift that says nothing (0); returns the
    commanded heading at the end."""
    nav = Navigator(cfg)
    turned = 0.0
    for p in [P()] * 120 + [P(light_col=21.5)] * 20:
        turned += nav.decide(p)[3] * DT
    assert turned < -0.1  # the swing
    for _ in range(300):
        turned += nav.decide(P(light_col=None))[3] * DT
    assert nav.mode == HOMING
    return turned


def test_homing_limit_does_not_block_the_heading_hold():
    # a homing limit (0.05 rad) smaller than the swing: the heading hold must turn back
    # through it
    cfg = event_navigator_config().replace(light_smoothing=1.0, homing_max_turn_rad=0.05)
    assert abs(_homing_held_off_axis(cfg)) < 0.03
    # the old rule: the limit blocked the way back once 0.05 rad were turned
    old = Navigator._toward_axis
    try:
        Navigator._toward_axis = lambda self, omega: False
        held = _homing_held_off_axis(cfg)
    finally:
        Navigator._toward_axis = old
    assert held < -0.05
    # without the heading hold (the camera) the rule never applies
    assert not Navigator(NavigatorConfig())._toward_axis(0.1)


def _stops_on_a_dip(cfg: NavigatorConfig, dip_frames: int) -> bool:
    """Drive 12 s at a corridor TTC of 300 frames, then a dip to 50 frames (ratio 0.17)
    for ``dip_frames`` frames, then 300 again: True if the navigator stopped."""
    nav = Navigator(cfg)
    rows = [P(ttc=300.0)] * 360 + [P(ttc=50.0)] * dip_frames + [P(ttc=300.0)] * 30
    return any(nav.decide(p)[0] in (WALL_STOP, "end_of_corridor") for p in rows)


def test_obstacle_ratio_must_hold_for_its_confirm_frames():
    cfg = event_navigator_config().replace(end_ttc_ratio=0.1)  # isolate the obstacle test
    assert not _stops_on_a_dip(cfg, 4)  # a 4-frame dip: no longer a wall
    assert _stops_on_a_dip(cfg, 8)  # a held one is
    assert _stops_on_a_dip(cfg.replace(obstacle_confirm_frames=1), 1)  # the old rule
    assert NavigatorConfig().obstacle_confirm_frames == 1  # the camera's is unchanged


def _bias_then_homing(cfg: NavigatorConfig) -> float:
    """Centre for 40 s on lights 0.5 px left of the centre (the steady +0.025 rad/s that
    corrects a wheel bias: the robot drives straight while the commanded heading ramps up
    by 1 rad), then lose the lights and home 5 s on a shift that says nothing; returns the
    turn commanded while homing (rad)."""
    nav = Navigator(cfg)
    for _ in range(1200):
        nav.decide(P(light_col=15.0))
    turned = 0.0
    for _ in range(150):
        turned += nav.decide(P(light_col=None))[3] * DT
    assert nav.mode == HOMING
    return turned


def test_heading_hold_carries_on_a_wheel_bias_correction():
    # without the walls: with them the carried rate is bounded to a wheel bias's 0.005
    # rad/s (wall_event_rate_max, tests/events/test_event_axis_rate.py), below this ramp
    cfg = event_navigator_config(walls=False).replace(light_smoothing=1.0)
    kept = _bias_then_homing(cfg)
    assert 0.0 < kept < 0.2  # about 0.025 rad/s x 5 s, the bias correction carried on
    # the plain mean (the old axis) sends the robot back to the ramp's middle: hard right
    old = _bias_then_homing(cfg.replace(homing_axis_memory_s=0.0))
    assert old < -0.15
