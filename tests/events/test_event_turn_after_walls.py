"""Round 12: a turn search begun with the floor-wall lines seen accepts no corridor
before ``wall_event_turn_min_rad``.

With the walls on (the event default since session 9) the robot stops at a corridor's end facing
its axis within ``wall_event_max_rad``, so the next corridor of a right-angle plan lies
near a quarter turn (or behind). ``crossings`` seed 0 stopped at a dead end and took the
lights centred 0.93 rad into the turn (the end wall's corner) for a corridor, and drove
into the corner. Tables of percepts: a search from an end, the lights centred (and a rich
view) only while the turn (rad, the commands integrated) is within a window.
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.events.tuning import EVENT_WALL_OVERRIDES, event_navigator_config
from lowres_nav.navigator import CENTERING, END_OF_CORRIDOR, HOMING, TURNING, Percepts

DT = 1.0 / 30.0


def _search(cfg, windows, walls_seen=True, frames=600):
    """Run a turn search from a corridor's end; lights centred while |turn| is in one of
    ``windows`` ((lo, hi) rad). The |turn| (rad) at which a corridor was found, or None."""
    nav = Navigator(cfg.replace(kernel="numpy"))
    nav._started = True
    nav._corridor_s = 20.0
    nav._wall_lost_s = 0.0 if walls_seen else math.inf
    nav.mode = END_OF_CORRIDOR
    nav._enter_stop(END_OF_CORRIDOR, 1.0)
    img = np.full((24, 32), 128, np.uint8)
    turn = 0.0
    for _ in range(frames):
        lit = any(lo <= abs(turn) <= hi for lo, hi in windows)
        p = Percepts(img, DT, 5.5 if lit else 3.0, 5.0, 6 if lit else 0,
                     15.5 if lit else None, 0.3, math.inf, 15, 0, 0.2)
        mode, event, _, omega, _ = nav.decide(p)
        if event == "corridor_found":
            assert mode == CENTERING
            return abs(turn)
        if mode != TURNING and event != "turn_start" and nav.mode != END_OF_CORRIDOR:
            return None
        turn += omega * DT
    return None


WALLS = event_navigator_config().replace(**EVENT_WALL_OVERRIDES)
DEAD_END = [(0.88, 1.15)]  # the end wall's lights, short of a quarter turn


def test_a_corridor_short_of_a_quarter_turn_is_refused_after_the_walls():
    assert WALLS.wall_event_turn_min_rad >= 1.2
    # the old rule (turn_min_rad alone) accepts the dead end's lights
    old = _search(WALLS.replace(wall_event_turn_min_rad=0.0), DEAD_END)
    assert old is not None and old < 1.15
    # the new one does not; the search goes on
    assert _search(WALLS, DEAD_END) is None


def test_a_quarter_turn_corridor_is_still_found():
    found = _search(WALLS, DEAD_END + [(1.45, 1.75)])
    assert found is not None and 1.45 <= found <= 1.75


def test_without_the_walls_seen_the_old_minimum_holds():
    # stopped with no floor-wall sighting (e.g. facing a wall at the start): turn_min_rad
    found = _search(WALLS, DEAD_END, walls_seen=False)
    assert found is not None and found < 1.15
    # the event config without the walls as before
    found = _search(event_navigator_config(walls=False), DEAD_END)
    assert found is not None and found < 1.15


# --- an end from the TTC with lights in view is checked whatever the texture -----------

def _dip(cfg, n_light, texture=0.06, dip_frames=12, frames=300):
    """Events of a homing drive (the corridor's TTC 300 frames for 5 s) through a TTC dip
    to 45 frames (ratio 0.15, the obstacle test) lasting ``dip_frames``, the view's texture
    ``texture`` (1/px; blank walls: below ``end_check_texture``) with ``n_light`` light
    pixels centred in view; stops at the first turn. (The lights' own events left out.)"""
    nav = Navigator(cfg.replace(kernel="numpy"))
    img = np.full((24, 32), 128, np.uint8)
    nav.mode = HOMING
    nav._started = True
    nav._corridor_s = 10.0
    nav.set_home(img)
    events = []
    for i in range(150 + frames):
        k = i - 150
        tau = 45.0 if 0 <= k < dip_frames else 300.0
        p = Percepts(img, DT, 6.0, 6.0, n_light, 15.5 if n_light else None, 0.3, tau, 15, 0,
                     texture)
        mode, event, _, _, _ = nav.decide(p)
        if event and event not in ("lights_found", "lights_lost"):
            events.append(event)
        if mode == TURNING:
            break
    return events


def test_an_end_with_lights_in_view_is_checked_at_blank_walls():
    assert WALLS.wall_event_light_check
    # blank walls (texture 0.06 < end_check_texture): the old rule stops at once
    old = _dip(WALLS.replace(wall_event_light_check=False), n_light=6)
    assert old[:1] == ["end_close_wall"] and "end_cancelled" not in old and "turn_start" in old
    new = _dip(WALLS, n_light=6)
    assert new[:2] == ["end_close_wall", "end_cancelled"] and "turn_start" not in new


def test_an_end_with_no_light_in_view_stops_as_before():
    # no light in view: a near wall's texture stops at once, walls on or not
    assert _dip(WALLS, n_light=0)[:1] == ["end_close_wall"]
    assert "turn_start" in _dip(WALLS, n_light=0)
    # a TTC that stays low with lights in view is still an end after the check
    ev = _dip(WALLS, n_light=6, dip_frames=300)
    assert "end_cancelled" not in ev and "end_reached" in ev and "turn_start" in ev
    # the event config without the walls as before
    assert "end_cancelled" not in _dip(event_navigator_config(walls=False), n_light=6)
