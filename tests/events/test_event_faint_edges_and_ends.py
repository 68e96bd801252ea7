"""Phase 8: faint corridor edges, sightings far off the axis, the start.

Integrated event frames built from hand-made event lists: a corridor's four axis-parallel
edges through the vanishing point of a robot turned ``phi`` off the axis, drawn with few
events (a corridor without ceiling lights, `no-lights`: its edges are faint), beside two
door frames drawn with many (strong vertical edges, which set the frame's adaptive scale).

* ``homing_vp_min_grad`` (15 grey levels per px on event frames; 40 before): the faint
  edges are seen, and homing returns to the axis after a slip; with 40 they are not seen
  and the slip stays (no-lights seed 2 met the side wall so).
* ``homing_vp_max_rad`` (0.25 rad on event frames; 0.35 before): edges that put the axis
  0.3 rad off (a side opening's, an end wall's: nine in ten such sightings were wrong) do
  not turn the robot; with 0.35 homing followed them.
* ``start_entropy_bits``: a first view of 4.3 bits without lights is a corridor on event
  frames (office's downlit start), one of 3.9 bits is a wall (facing-wall).
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.edge_heading import edge_heading
from lowres_nav.events.core import US, Events
from lowres_nav.events.frames import EventFramer, FrameSpec
from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import CENTERING, HOMING, WALL_STOP, Percepts
from lowres_nav.vanishing import camera_geometry
from tests.homing_slip import FPS, heading_after_slip, homing_decision

SENSOR = (320, 240)  # 10 x 10 sensor pixels per working cell
FRAME_US = US // FPS
F, CX, _, HORIZON = camera_geometry(32, 24, 64.0, 12.0)
# where the corridor's four edges leave the view (working cells, col, row), from its axis
ENDS = ((-2.0, -3.0), (33.0, -3.0), (-12.0, 24.0), (43.0, 24.0))


def _line_events(rng, p0, p1, n: int):
    """``n`` events along the segment p0-p1 (working cells), ON on one side, OFF on the
    other (an edge between a brighter and a darker surface)."""
    s = rng.random(n)
    c, r = p0[0] + s * (p1[0] - p0[0]), p0[1] + s * (p1[1] - p0[1])
    nc, nr = -(p1[1] - p0[1]), p1[0] - p0[0]
    norm = math.hypot(nc, nr)
    side = rng.random(n) < 0.5
    off = np.where(side, 0.5, -0.5)
    return (c + off * nc / norm) * 10 + 4.5, (r + off * nr / norm) * 10 + 4.5, side


def _events(rng, phi: float, t0: int, edge_events: int, door_events: int) -> Events:
    """One frame interval: the four corridor edges (``edge_events`` each), two door
    frames (vertical, ``door_events`` each) and a little uniform noise."""
    vp = (CX + F * math.tan(phi), HORIZON)
    parts = [_line_events(rng, vp, end, edge_events) for end in ENDS]
    for col in (7.0, 24.0):
        parts.append(_line_events(rng, (col, -1.0), (col, 10.0), door_events))
    noise = 40
    parts.append((rng.random(noise) * SENSOR[0], rng.random(noise) * SENSOR[1],
                  rng.random(noise) < 0.5))
    x = np.concatenate([p[0] for p in parts])
    y = np.concatenate([p[1] for p in parts])
    on = np.concatenate([p[2] for p in parts])
    ok = (x >= 0) & (x < SENSOR[0]) & (y >= 0) & (y < SENSOR[1])
    t = np.sort(t0 + rng.integers(0, FRAME_US, int(ok.sum()))).astype(np.int64)
    return Events(t, x[ok].astype(np.uint16), y[ok].astype(np.uint16), on[ok])


class _Scene:
    """Integrated event frames (32 x 24), 45 frames of warm-up first. ``edge_events`` 0:
    no corridor edges (an end wall's view: the door frames only)."""

    def __init__(self, phi: float, edge_events: int = 200, door_events: int = 350,
                 seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.framer = EventFramer(FrameSpec(), SENSOR, kernel="numpy")
        self.edge_events, self.door_events, self.k = edge_events, door_events, 0
        for _ in range(45):
            self.frame(phi)

    def frame(self, phi: float) -> np.ndarray:
        t0 = self.k * FRAME_US
        self.k += 1
        self.framer.push(_events(self.rng, phi, t0, self.edge_events, self.door_events))
        return self.framer.frame(t0 + FRAME_US)


def test_faint_corridor_edges_are_seen_beside_strong_door_frames():
    cfg = event_navigator_config()
    assert cfg.homing_vp_min_grad < 40.0
    for phi in (-0.15, 0.0, 0.12):
        scene = _Scene(phi, seed=int(100 * phi) + 20)
        frames = [scene.frame(phi) for _ in range(10)]
        seen = [edge_heading(f, min_grad=cfg.homing_vp_min_grad) for f in frames]
        assert sum(math.isfinite(s) for s in seen) >= 7, (phi, seen)
        assert abs(float(np.nanmedian(seen)) - phi) < 0.04, (phi, seen)
        # the phase 7 floor (40 grey levels per px) takes only the door frames
        assert all(math.isnan(edge_heading(f, min_grad=40.0)) for f in frames), phi


def _heading_after_slip(cfg, phi0: float = 0.2) -> float:
    """Homing on faint-edged frames after a slip (tests/homing_slip.py)."""
    return heading_after_slip(cfg, _Scene(phi0, seed=3), phi0)


def test_homing_returns_to_the_axis_of_faint_edges():
    cfg = event_navigator_config()
    assert abs(_heading_after_slip(cfg)) < 0.05
    # with the phase 7 floor nothing is seen: the commanded-heading hold keeps the slip
    assert abs(_heading_after_slip(cfg.replace(homing_vp_min_grad=40.0)) - 0.2) < 0.01


def test_sightings_far_off_the_axis_do_not_turn_the_robot():
    def omega(cfg) -> float:
        nav = Navigator(cfg.replace(kernel="numpy"))
        scene = _Scene(0.3, seed=9)
        nav.mode = HOMING
        nav._corridor_s = 10.0
        nav.set_home(scene.frame(0.3))
        for _ in range(45):
            w = homing_decision(nav, scene.frame(0.3))[3]
            nav._last_omega = 0.0  # the robot holds still in heading
        return w
    cfg = event_navigator_config()
    assert cfg.homing_vp_max_rad <= 0.25
    assert omega(cfg) == 0.0
    # with the phase 7 limit (0.35 rad) homing turns 0.24 rad/s toward the false axis
    assert omega(cfg.replace(homing_vp_max_rad=0.35)) < -0.15


def _first_view(cfg, entropy: float) -> str:
    nav = Navigator(cfg.replace(kernel="numpy"))
    img = np.full((24, 32), 128, np.uint8)
    return nav.decide(Percepts(img, 1.0 / FPS, entropy, math.nan, 0, None, 0.0, math.inf, 0,
                               0, 0.16))[0]


def test_a_downlit_first_view_is_a_corridor_on_event_frames():
    cfg = event_navigator_config()
    assert _first_view(cfg, 4.31) == CENTERING  # office seed 1's first event frame
    assert _first_view(cfg, 3.9) == WALL_STOP  # facing-wall's (3.86-3.97 bits)
    # with the camera's 4.5 bits office seed 1 turned away from its corridor at the start
    assert _first_view(cfg.replace(start_entropy_bits=0.0), 4.31) == WALL_STOP
