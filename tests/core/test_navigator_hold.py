"""Narrow corridors: a weak light that jumps is not followed, centring's swing is bounded by
the held corridor axis, and homing steers back to it (``light_jump_*``, ``axis_hold_*``).
Both rules are off by default (they cost ``office`` seed 2 through the webcam a collision:
docs/navigator.md); the tests switch them on with the values tried."""

import math

import numpy as np
import pytest

from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.navigator import CENTERING, HOMING, Percepts

ON = {"light_jump_px": 3.0, "axis_hold_rad": 0.1}  # the rules on, as tried
IMG = np.full((24, 32), 100, np.uint8)
DT = 1 / 30


def P(light_col=15.5, n_light=6, shift=0):
    if light_col is None:
        n_light = 0
    return Percepts(IMG, DT, 6.0, 6.0, n_light, light_col, 0.1, math.inf, 15, shift, 0.2)


def _taught(cfg):
    """A navigator that has driven min_corridor_s and then 2 s on well-centred lights."""
    nav = Navigator(cfg)
    for _ in range(int((cfg.min_corridor_s + 2.0) / DT)):
        nav.decide(P())
    return nav


def test_a_weak_light_that_jumps_is_not_followed():
    cfg = NavigatorConfig(light_smoothing=1.0, **ON)
    nav = Navigator(cfg)
    nav.decide(P())  # lights ahead
    # the light leaves the top of the view: its last 2 pixels 4 px left of the centre
    assert nav.decide(P(light_col=11.5, n_light=2))[3] == pytest.approx(0.0)
    # a strong light there is followed (turn left), and so is a weak one close by
    assert nav.decide(P(light_col=11.5, n_light=6))[3] > 0.0
    assert nav.decide(P(light_col=13.0, n_light=2))[3] > 0.0
    # weak samples that stay there are followed after light_jump_frames frames in a row
    nav = Navigator(cfg)
    nav.decide(P())
    held = [nav.decide(P(light_col=11.5, n_light=2))[3] for _ in range(cfg.light_jump_frames)]
    assert all(o == pytest.approx(0.0) for o in held[:-1]) and held[-1] > 0.1
    # just after lights were found, a weak light far from the centre is not followed
    nav = Navigator(cfg)
    assert nav.decide(P(light_col=19.5, n_light=1))[3] == 0.0
    assert nav.decide(P(light_col=19.5, n_light=4))[3] < 0.0
    # the old rule (off) follows the weak jump
    old = Navigator(cfg.replace(light_jump_px=0.0))
    old.decide(P())
    assert old.decide(P(light_col=11.5, n_light=2))[3] > 0.1


def _swing(nav, n_light, seconds=5.0):
    """Weak lights 10 px left (light_jump_frames in a row: followed) for ``seconds``:
    the commanded turn and the last command."""
    turned, omega = 0.0, 0.0
    for _ in range(int(seconds / DT)):
        omega = nav.decide(P(light_col=5.5, n_light=n_light))[3]
        turned += omega * DT
    return turned, omega


def test_centring_swing_on_weak_lights_is_bounded_by_the_held_axis():
    cfg = NavigatorConfig(light_smoothing=1.0, **ON)
    turned, omega = _swing(_taught(cfg), 2)
    assert turned <= cfg.axis_hold_rad + cfg.omega_max * DT + 1e-9
    assert omega < 0.0  # beyond the bound: back toward the axis, not held there
    # without the held axis only the corridor budget (0.35 rad) stops the swing
    turned, _ = _swing(_taught(cfg.replace(axis_hold_rad=0.0)), 2)
    assert turned > 2 * cfg.axis_hold_rad
    # strong lights are followed past the bound (a wheel bias moves the commanded
    # heading off the true one); the corridor budget still stops them
    turned, _ = _swing(_taught(cfg), cfg.axis_hold_min_pixels)
    assert turned > 2 * cfg.axis_hold_rad
    # weak lights pulling back toward the axis are followed
    nav = _taught(cfg)
    _swing(nav, 2)
    assert nav.decide(P(light_col=8.5, n_light=2))[3] < 0.0  # still left of centre: back
    assert nav.decide(P(light_col=19.0, n_light=4))[3] < -0.1  # strong, right: followed


def test_homing_steers_back_to_the_held_axis():
    cfg = NavigatorConfig(light_smoothing=1.0, **ON)
    nav = _taught(cfg)
    heading = 0.0
    for _ in range(6):  # a swing left on strong lights
        heading += nav.decide(P(light_col=5.5))[3] * DT
    for _ in range(cfg.lights_lost_frames):  # then the lights are lost
        heading += nav.decide(P(light_col=None))[3] * DT
    assert nav.mode == HOMING and heading > 0.05
    omegas = []
    for _ in range(int(4.0 / DT)):  # homing with no shift: only the hold steers
        omega = nav.decide(P(light_col=None))[3]
        omegas.append(omega)
        heading += omega * DT
    assert omegas[0] < 0.0 and abs(heading) < 0.02
    # without it homing holds the swing's heading (the shift is zero)
    off = _taught(cfg.replace(axis_hold_rad=0.0))
    for _ in range(6):
        off.decide(P(light_col=5.5))
    for _ in range(cfg.lights_lost_frames):
        off.decide(P(light_col=None))
    assert all(off.decide(P(light_col=None))[3] == 0.0 for _ in range(30))


def test_the_held_axis_is_taught_only_by_well_centred_lights():
    cfg = NavigatorConfig(light_smoothing=1.0, **ON)
    nav = Navigator(cfg)
    for _ in range(int((cfg.min_corridor_s + 2.0) / DT)):  # weak or off-centre lights only
        nav.decide(P(light_col=15.5, n_light=2))
        nav.decide(P(light_col=15.5 + 2 * cfg.axis_hold_col_px))
    assert math.isnan(nav._held_off())
    taught = _taught(cfg)
    assert taught.mode == CENTERING and taught._held_off() == pytest.approx(0.0, abs=1e-9)
    # a new corridor (after a turn or an outside controller's) forgets it
    taught.resume(IMG)
    assert math.isnan(taught._held_off())


def test_a_wheel_bias_correction_is_not_blocked_by_the_held_axis():
    # a biased wheel makes centring command 10 mrad/s for a minute while the heading holds
    # (the light 0.2 px left of centre): the forgetting mean lags the ramp by 0.01 x memory
    cfg = NavigatorConfig(light_smoothing=1.0, **ON)
    assert 0.01 * cfg.axis_hold_memory_s < cfg.axis_hold_rad
    nav = _taught(cfg)
    bias_col = 15.5 - 0.01 / cfg.k_center
    omegas = [nav.decide(P(light_col=bias_col))[3] for _ in range(int(60.0 / DT))]
    assert min(omegas) == pytest.approx(0.01)
