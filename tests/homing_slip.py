"""Test helpers shared by the edge-heading tests (tests/core/test_edge_heading.py and
tests/events/test_event_faint_edges_and_ends.py): one homing decision on a frame, and
the heading a homing robot ends on after a slip turned it off the corridor's axis."""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.navigator import HOMING, Percepts

FPS = 30  # frames per second of the synthetic event frames


def homing_decision(nav: Navigator, img: np.ndarray, dt: float = 1.0 / FPS):
    """One homing frame's decision on ``img`` (nothing else in view: no lights, no
    homing shift, no time to contact)."""
    return nav.decide(Percepts(img, dt, 6.0, 6.0, 0, None, 0.1, math.inf, 15, 0, 0.2))


def heading_after_slip(cfg, scene, phi0: float = 0.2, seconds: float = 5.0) -> float:
    """Homing in a corridor after a slip turned the robot ``phi0`` (rad) off the axis
    without a command: the robot turns by what it commands, ``scene.frame(phi)`` shows
    the true heading ``phi``. The final heading (rad)."""
    nav = Navigator(cfg.replace(kernel="numpy"))
    phi = phi0
    nav.mode = HOMING
    nav._corridor_s = 10.0  # settled in the corridor, the heading hold on
    nav.set_home(scene.frame(phi))
    for _ in range(int(seconds * FPS)):
        mode, _, _, omega, _ = homing_decision(nav, scene.frame(phi))
        assert mode == HOMING
        phi += omega / FPS
    return phi
