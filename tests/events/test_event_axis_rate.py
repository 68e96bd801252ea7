"""Session 9, walls on: the heading hold's axis is carried on at most at
``wall_event_rate_max`` (rad/s).

The hold's axis (``homing_axis_memory_s`` > 0) is the forgetting mean of the heading on
which lights ahead were followed, carried forward at the forgetting mean of the turn rate
centring commanded on those frames (a wheel bias's steady correction). With the walls on
that rate is learned only on the few frames where neither the walls nor the edges steer,
and there centring's own corrections dominate it: in ``museum`` (seeds 0 and 1) it read
-0.019 rad/s while the true ramp was +0.004..0.01, so over 10 s of homing the axis (and
the robot) turned 0.2 rad right, into the gallery's side wall. A wheel bias's correction
is a few mrad/s (0.4 % radius difference at 0.4 m/s on a 0.4 m track: 0.004 rad/s).
Tables of percepts: centring on lights a little off centre (a steady command), then
homing with no lights.
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.events.tuning import EVENT_WALL_OVERRIDES, event_navigator_config
from lowres_nav.navigator import CENTERING, HOMING, Percepts

IMG = np.full((24, 32), 100, np.uint8)  # flat: no floor-wall lines, no edges
DT = 1 / 30
WALLS = event_navigator_config(walls=False).replace(**EVENT_WALL_OVERRIDES).replace(kernel="numpy")


def P(light_col):
    n_light = 0 if light_col is None else 6
    return Percepts(IMG, DT, 6.0, 6.0, n_light, light_col, 0.1, math.inf, 15, 0, 0.2)


def _homing_turn(cfg, light_col=16.0, centre_s=12.0, home_s=10.0):
    """Centre ``centre_s`` on lights at ``light_col`` (a steady command: the axis ramps),
    then home ``home_s`` with none. Returns (the rate the hold learned, rad/s; the turn
    commanded while homing, rad)."""
    nav = Navigator(cfg)
    for _ in range(int(centre_s / DT)):
        nav.decide(P(light_col))
    assert nav.mode == CENTERING
    rate = nav._axis_rate
    turned = 0.0
    for _ in range(int(home_s / DT)):
        turned += nav.decide(P(None))[3] * DT
    assert nav.mode == HOMING
    return rate, turned


def test_the_axis_is_carried_on_at_a_wheel_bias_rate_at_most():
    assert WALLS.wall_event_rate_max == 0.005
    # the old rule: the centring command (-0.025 rad/s here) is taken for a wheel bias
    # and homing keeps turning at that rate
    rate, turned = _homing_turn(WALLS.replace(wall_event_rate_max=0.0))
    assert rate < -0.02 and turned < -0.15
    # bounded: homing turns at most the bound's worth (the hold catches up on the lag)
    rate, turned = _homing_turn(WALLS)
    assert rate == -0.005
    assert abs(turned) < 0.06


def test_a_slow_ramp_is_carried_on_as_before():
    # a command within the bound (a true wheel bias's) is learned and carried as it was
    old = _homing_turn(WALLS.replace(wall_event_rate_max=0.0), light_col=15.55)
    new = _homing_turn(WALLS, light_col=15.55)
    assert abs(old[0]) < 0.005 and new == old


def test_the_bound_is_walls_on_only():
    cfg = event_navigator_config(walls=False).replace(kernel="numpy")  # no walls
    assert cfg.wall_event_rate_max == 0.0 and cfg.wall_event_max_rad == 0.0
    # even given, the bound needs the walls' heading rule (wall_event_max_rad > 0)
    rate, turned = _homing_turn(cfg.replace(wall_event_rate_max=0.005))
    assert rate < -0.02 and turned < -0.15
