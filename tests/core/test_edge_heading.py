"""Phase 7: the heading seen in the event frame's axis-parallel edges, and homing on it.

* :func:`lowres_nav.edge_heading.edge_heading` on integrated event frames built from
  hand-made event lists: events along the four ceiling-wall and floor-wall edges of a
  corridor, lines through the vanishing point of a robot turned ``phi`` off the axis,
  give ``phi``; one edge alone, or vertical edges only, give no heading.
* ``homing_vp_gain``: homing steers back to that axis. A heading error the commands never
  made (a wheel slipped: the commanded-heading hold believes the robot is on the axis)
  is corrected; with the rule off (the phase 6 code) it stays. One wrong sighting among
  good ones does not turn the robot the wrong way (the median of the window).
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.events.core import US, Events
from lowres_nav.events.frames import EventFramer, FrameSpec
from lowres_nav.edge_heading import edge_heading
from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import HOMING, Percepts
from lowres_nav.vanishing import camera_geometry
from tests.homing_slip import FPS, heading_after_slip, homing_decision

SENSOR = (320, 240)  # 10 x 10 sensor pixels per working cell
FRAME_US = US // FPS
F, CX, _, HORIZON = camera_geometry(32, 24, 64.0, 12.0)  # the simulator's event camera, 32x24
# where the corridor's four edges leave the view (working cells, col, row), seen from its axis
ENDS = ((-2.0, -3.0), (33.0, -3.0), (-12.0, 24.0), (43.0, 24.0))


def _edge_events(rng, phi: float, ends, t0: int, per_line: int = 400) -> Events:
    """One frame interval's events along lines from the vanishing point of a robot turned
    ``phi`` (rad, > 0 left) to ``ends``: each event at a random point of a random line,
    ON on one side of it and OFF on the other (an edge between a brighter and a darker
    surface, moving as the robot drives), plus a little uniform noise."""
    vc, vr = CX + F * math.tan(phi), HORIZON
    xs, ys, ons = [], [], []
    for ec, er in ends:
        s = rng.random(per_line)
        c, r = vc + s * (ec - vc), vr + s * (er - vr)
        nc, nr = -(er - vr), ec - vc  # the line's normal
        n = math.hypot(nc, nr)
        side = rng.random(per_line) < 0.5
        off = np.where(side, 0.5, -0.5)
        xs.append((c + off * nc / n) * 10 + 4.5)
        ys.append((r + off * nr / n) * 10 + 4.5)
        ons.append(side)
    noise = 40
    xs.append(rng.random(noise) * SENSOR[0])
    ys.append(rng.random(noise) * SENSOR[1])
    ons.append(rng.random(noise) < 0.5)
    x, y, on = np.concatenate(xs), np.concatenate(ys), np.concatenate(ons)
    ok = (x >= 0) & (x < SENSOR[0]) & (y >= 0) & (y < SENSOR[1])
    t = np.sort(t0 + rng.integers(0, FRAME_US, int(ok.sum()))).astype(np.int64)
    return Events(t, x[ok].astype(np.uint16), y[ok].astype(np.uint16), on[ok])


class _Scene:
    """Integrated event frames (32 x 24) of the corridor edges, frame by frame, for a
    heading that may change between frames; 45 frames of warm-up (1.5 s) first."""

    def __init__(self, phi: float, ends=ENDS, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.framer = EventFramer(FrameSpec(), SENSOR, kernel="numpy")
        self.ends, self.k = ends, 0
        for _ in range(45):
            self.frame(phi)

    def frame(self, phi: float) -> np.ndarray:
        t0 = self.k * FRAME_US
        self.k += 1
        self.framer.push(_edge_events(self.rng, phi, self.ends, t0))
        return self.framer.frame(t0 + FRAME_US)


def test_edge_heading_finds_the_vanishing_point_of_the_corridor_edges():
    for phi in (-0.25, -0.1, 0.0, 0.12, 0.2):
        scene = _Scene(phi, seed=int(100 * phi) + 70)
        seen = [edge_heading(scene.frame(phi)) for _ in range(10)]
        assert np.all(np.isfinite(seen)), (phi, seen)
        assert abs(float(np.median(seen)) - phi) < 0.03, (phi, seen)


def test_one_edge_or_vertical_edges_give_no_heading():
    # one straight edge: all its pixels cross the horizon in one column wherever it points
    one = _Scene(0.1, ends=ENDS[:1])
    assert all(math.isnan(edge_heading(one.frame(0.1))) for _ in range(5))
    # vertical edges (door frames) are not the corridor's axis lines
    vc = CX + F * math.tan(0.1)
    doors = ((vc - 8.0, -30.0), (vc + 8.0, -30.0))  # nearly vertical lines
    scene = _Scene(0.1, ends=doors)
    assert all(math.isnan(edge_heading(scene.frame(0.1))) for _ in range(5))


def _drive_after_slip(cfg, phi0: float = 0.2) -> float:
    return heading_after_slip(cfg, _Scene(phi0, seed=3), phi0)


def test_homing_returns_to_the_axis_seen_in_the_edges():
    cfg = event_navigator_config()
    assert cfg.homing_vp_gain > 0.0
    assert abs(_drive_after_slip(cfg)) < 0.05
    assert abs(_drive_after_slip(cfg, phi0=-0.15)) < 0.05
    # the phase 6 rules hold the commanded heading, which the slip never changed
    assert abs(_drive_after_slip(cfg.replace(homing_vp_gain=0.0)) - 0.2) < 0.01


def test_one_wrong_sighting_does_not_turn_the_robot_away():
    cfg = event_navigator_config().replace(kernel="numpy", homing_max_turn_rad=1.0)
    nav = Navigator(cfg)
    good, bad = _Scene(0.1, seed=5), _Scene(-0.3, seed=6)
    nav.mode = HOMING
    nav._corridor_s = 10.0
    nav.set_home(good.frame(0.1))
    omegas = []
    for k in range(20):
        img = bad.frame(-0.3) if k % 3 == 2 else good.frame(0.1)
        omegas.append(homing_decision(nav, img)[3])
        nav._last_omega = 0.0  # the robot holds still in heading (test the sightings alone)
    assert all(w < 0.0 for w in omegas[8:]), omegas  # turned left: always steer right


def _centring_omega(cfg, phi: float, light_col: float, frames: int = 12) -> float:
    """Centring on one light at ``light_col`` while the frames show the robot ``phi``
    off the axis: the last frame's yaw rate (rad/s)."""
    nav = Navigator(cfg.replace(kernel="numpy"))
    scene = _Scene(phi, seed=11)
    nav._corridor_s = 10.0
    omega = math.nan
    for _ in range(frames):
        p = Percepts(scene.frame(phi), 1.0 / FPS, 6.0, 6.0, 6, light_col, 0.1, math.inf, 15, 0,
                     0.2)
        mode, _, _, omega, _ = nav.decide(p)
        assert mode == "centering"
        nav._last_omega = 0.0  # hold the heading: the sightings stay where they are
    return omega


def test_centring_does_not_turn_further_off_the_seen_axis():
    # centring on the lights: without the wall centring (the event default since session
    # 9), which steers on this scene's floor-wall lines instead
    cfg = event_navigator_config(walls=False)
    # a light left of the centre pulls left (omega > 0); the robot already 0.18 rad left
    assert _centring_omega(cfg, 0.18, 12.0) == 0.0
    # ... the phase 6 rules follow it
    assert _centring_omega(cfg.replace(centre_vp_max_rad=0.0), 0.18, 12.0) > 0.0
    # within the limit, or pulling back toward the axis, centring steers as before
    assert _centring_omega(cfg, 0.05, 12.0) > 0.0
    assert _centring_omega(cfg, 0.18, 19.0) < 0.0


def _hold_after_stray(cfg, phi0: float = 0.1) -> float:
    """Centring 4 s on a light at the centre while the edges show the robot ``phi0`` off
    the axis (a stray on the ceiling's edge straight ahead after a slip), then 5 s of
    homing on frames without edges (only the heading hold steers): the final heading."""
    nav = Navigator(cfg.replace(kernel="numpy"))
    scene = _Scene(phi0, seed=13)
    nav._corridor_s = 10.0
    phi = phi0
    for _ in range(120):
        p = Percepts(scene.frame(phi), 1.0 / FPS, 6.0, 6.0, 6, 15.5, 0.1, math.inf, 15, 0, 0.2)
        omega = nav.decide(p)[3]
        phi += omega / FPS
    nav.mode = HOMING
    nav.set_home(scene.frame(phi))
    flat = np.full((24, 32), 128, np.uint8)
    for _ in range(150):
        mode, _, _, omega, _ = homing_decision(nav, flat)
        assert mode == HOMING
        phi += omega / FPS
    return phi


def test_the_heading_hold_learns_the_seen_axis():
    cfg = event_navigator_config()
    assert abs(_hold_after_stray(cfg)) < 0.03
    # the phase 6 hold learns the heading the "light" was followed on: 0.1 rad off (the
    # camera's centring on the floor-wall lines off: it would steer back to the axis itself)
    assert abs(_hold_after_stray(cfg.replace(homing_vp_gain=0.0, wall_centre_gain_px=0.0))
               - 0.1) < 0.02
