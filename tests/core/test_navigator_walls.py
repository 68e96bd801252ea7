"""Centring on the corridor's floor-wall lines, not on the lights (``wall_centre_*``):
decided on constructed frames whose lines put the robot off the centre line while its
lights stand in the middle of the view."""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.navigator import CENTERING, HOMING, Percepts

DT = 1 / 30


def _frame(vp_col=15.5, slope_left=0.4, slope_right=0.4, vp_row=17.0):
    """24x32: bright walls above two floor-wall lines through (vp_row, vp_col), a dark
    floor below (see tests/core/test_corridor_offset.py)."""
    rows, cols = np.mgrid[0:24, 0:32] + 0.5
    left = vp_row + slope_left * (vp_col - cols)
    right = vp_row + slope_right * (cols - vp_col)
    floor = rows > np.where(cols < vp_col, left, right)
    return np.where(floor, 60, 130).astype(np.uint8)


LEFT_OF_CENTRE = _frame(slope_left=0.6, slope_right=0.2)  # the left wall near: offset +0.5


def P(img, light_col=15.5, n_light=6):
    if light_col is None:
        n_light = 0
    return Percepts(img, DT, 6.0, 6.0, n_light, light_col, 0.1, math.inf, 15, 0, 0.2)


def _drive(nav, img, frames, light_col=15.5):
    return [nav.decide(P(img, light_col)) for _ in range(frames)]


def test_lights_centred_but_the_robot_left_of_the_centre_line_steers_right():
    cfg = NavigatorConfig()
    out = _drive(Navigator(cfg), LEFT_OF_CENTRE, 30)
    assert all(o[0] == CENTERING for o in out)
    # after wall_min_frames sightings: offset +0.5 -> target column right of the centre
    assert all(o[3] == 0.0 for o in out[:cfg.wall_min_frames - 1])
    assert out[-1][3] < -0.1
    # the old rule (gain 0): the lights are centred, nothing to do
    old = _drive(Navigator(cfg.replace(wall_centre_gain_px=0.0)), LEFT_OF_CENTRE, 30)
    assert all(o[3] == 0.0 for o in old)


def test_on_the_centre_line_the_walls_vanishing_column_is_followed_not_the_lights():
    # lights 6 px left (an off-centre row), walls say: on the centre line, facing the axis
    nav = Navigator()
    out = _drive(nav, _frame(), 30, light_col=9.5)
    assert abs(out[-1][3]) < 0.05  # the lights alone: 0.3 rad/s
    # facing 0.1 rad left of the axis (vanishing column 2.6 px right): turn right
    out = _drive(Navigator(), _frame(vp_col=18.1), 30, light_col=15.5)
    assert out[-1][3] < -0.05
    # no walls seen (a plain image): the lights as before
    out = _drive(Navigator(), np.full((24, 32), 100, np.uint8), 30, light_col=9.5)
    assert out[-1][3] > 0.2


def test_the_lights_take_over_once_the_walls_are_lost():
    cfg = NavigatorConfig(light_smoothing=1.0)
    nav = Navigator(cfg)
    _drive(nav, LEFT_OF_CENTRE, 30, light_col=15.5)
    blank = np.full((24, 32), 100, np.uint8)
    out = _drive(nav, blank, cfg.wall_hold_frames + 1, light_col=15.5)
    assert out[0][3] < -0.1  # held for wall_hold_frames (an opening, a door)
    assert out[-1][3] == 0.0  # then the centred lights


def test_homing_is_unchanged_and_event_frames_do_not_use_it():
    # homing keeps its shift rule; on event frames (homing_vp_gain > 0) no wall target
    nav = Navigator(NavigatorConfig(homing_vp_gain=0.5))
    out = _drive(nav, LEFT_OF_CENTRE, 30)
    assert abs(out[-1][3]) < 1e-9
    nav = Navigator()
    _drive(nav, LEFT_OF_CENTRE, 10)
    out = _drive(nav, LEFT_OF_CENTRE, 10, light_col=None)
    assert nav.mode == HOMING and out[-1][3] == 0.0


def test_lights_far_off_after_the_walls_are_lost_are_not_followed_at_once():
    # the walls steered, then an opening ahead: the next corridor's lights 12 px left
    cfg = NavigatorConfig(light_smoothing=1.0)
    nav = Navigator(cfg)
    _drive(nav, _frame(), 30, light_col=20.0)
    blank = np.full((24, 32), 100, np.uint8)
    hold = int(cfg.wall_lost_hold_s / DT)
    out = _drive(nav, blank, hold - 2 * cfg.wall_hold_frames, light_col=3.5)
    assert all(abs(o[3]) < 0.05 for o in out)  # held (or the last wall target): no swing
    assert all(o[3] == 0.0 for o in out[cfg.wall_hold_frames:])
    out = _drive(nav, blank, 3 * cfg.wall_hold_frames, light_col=3.5)
    assert out[-1][3] > 0.3  # then the lights steer again
    # without the hold the swing starts once the walls are lost
    nav = Navigator(cfg.replace(wall_lost_hold_s=0.0))
    _drive(nav, _frame(), 30, light_col=20.0)
    out = _drive(nav, blank, 2 * cfg.wall_hold_frames, light_col=3.5)
    assert out[-1][3] > 0.3
