"""The navigator at a dead end: turn back into the corridor it came from (turn_fallback)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav import Navigator, NavigatorConfig
from lowres_nav.navigator import END_OF_CORRIDOR, HOMING, TURNING, WALL_STOP, Percepts

IMG = np.full((24, 32), 100, np.uint8)
DT = 1 / 30


def P(entropy=6.0, light_col=15.5, n_light=6, jeffrey=0.1, ttc=math.inf, ttc_frames=15):
    if light_col is None:
        n_light = 0
    return Percepts(IMG, DT, entropy, 6.0, n_light, light_col, jeffrey, ttc, ttc_frames, 0, 0.2)


def _search(nav, rich_at: float) -> float:
    """Turn through the search; the view is rich (no lights) only near ``rich_at`` rad."""
    angle = 0.0
    for _ in range(3000):
        rich = abs(angle - rich_at) < 0.1
        mode, _, _, omega, _ = nav.decide(P(light_col=None, entropy=7.5 if rich else 3.0))
        if mode != TURNING:
            return angle
        angle += omega * DT
    raise AssertionError("the search never ended")


@pytest.mark.parametrize("fallback", ["back", "richest"])
def test_dead_end_turns_back_not_into_the_richest_view(fallback):
    cfg = NavigatorConfig(end_rule="absolute", stop_frames=1, turn_fallback=fallback)
    nav = Navigator(cfg)
    for _ in range(int(cfg.min_corridor_s / DT) + 2):
        nav.decide(P())
    assert nav.decide(P(ttc=1.0, jeffrey=5.0))[0] == END_OF_CORRIDOR
    nav.decide(P())
    angle = _search(nav, rich_at=1.1)  # a rich corner 63 deg to the left
    assert nav.mode == HOMING
    if fallback == "back":
        assert abs(angle) == pytest.approx(math.pi, abs=0.1)
    else:  # the 2008 method's rule, kept as an option
        assert angle == pytest.approx(1.1, abs=0.15)


def test_a_wall_at_the_start_still_turns_to_the_richest_view():
    """Not after a driven corridor (e.g. facing a wall at the start) there is no corridor
    behind to go back to: the richest view stays the fallback."""
    cfg = NavigatorConfig(stop_frames=1)
    nav = Navigator(cfg)
    assert nav.decide(P(light_col=None, entropy=2.0))[0] == WALL_STOP
    nav.decide(P(light_col=None, entropy=2.0))
    angle = _search(nav, rich_at=-1.2)
    assert angle == pytest.approx(-1.2, abs=0.15)


def test_turn_fallback_is_checked():
    from lowres_nav.errors import InputError

    with pytest.raises((InputError, ValueError)):
        NavigatorConfig(turn_fallback="sideways")
