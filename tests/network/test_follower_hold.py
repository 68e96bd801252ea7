"""The follower's heading rules (the axes it holds and turns on, hall9): constructed
frames and a scripted navigator that reports floor-wall sightings, as in
test_follower_rules."""

from __future__ import annotations

import math
from dataclasses import replace

from lowres_nav import NavigatorConfig
from lowres_nav.corridor_offset import NOT_SEEN
from lowres_nav.metrics import CENTER_COL, WIDTH
from lowres_nav.navigator import CENTERING
from lowres_nav.network.junctions import Junction

from .test_follower_rules import Drive, frame

#: the ninth session's opt-in heading rules (off by default: docs/networks.md)
HALL9 = {"wall_row_tol_px": 0.6, "wall_axis_min": 12, "hold_axis_frames": 240}
HORIZON = 16.9  # px: the row where the scripted walls' lines meet (the default camera's)


def _sighting_drive(cfg_changes: dict | None = None) -> tuple[Drive, dict]:
    """A Drive whose navigator reports a floor-wall sighting every frame:
    ``sight["bias"]`` (rad) added to the true heading in its vanishing column and
    ``sight["row"]`` (px) the row its lines meet at (``wall_lines``)."""
    d = Drive(["forward", "left"])
    d.f.cfg = replace(d.f.cfg, **{**HALL9, **(cfg_changes or {})})
    d.nav.config = NavigatorConfig()
    f = WIDTH / 2.0 / math.tan(math.radians(d.nav.config.camera_hfov_deg) / 2.0)
    sight = {"bias": 0.0, "row": HORIZON, "on": True}

    def step(img, t, _s=d.nav.step, d=d):
        rec = _s(img, t)
        vp = CENTER_COL + f * math.tan(d.th + sight["bias"])
        d.nav.wall_lines = replace(NOT_SEEN, offset=0.0, vp_col=vp, vp_row=sight["row"])
        return replace(rec, omega=0.0 if rec.mode == CENTERING else rec.omega,
                       wall_vp_col=vp if sight["on"] else None)

    d.nav.step = step
    return d, sight


def _hold_after_bad_lines(cfg_changes: dict | None = None) -> float:
    """6 m on the axis with lines meeting on the horizon, 1.5 m of lines meeting 2 rows
    below it whose vanishing column reads 0.25 rad off (archive-1 s1 past its X), then
    an opening: the heading (rad, the axis at 0) after 2 m of the hold."""
    d, sight = _sighting_drive(cfg_changes)
    d.drive(6.0, frame())
    sight.update(bias=0.25, row=HORIZON + 2.0)
    d.drive(1.5, frame())
    assert abs(d.th) < 1e-9  # the robot itself stayed on the axis
    d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
    d.drive(2.0, frame())
    return d.th


def test_lines_meeting_off_the_horizon_do_not_move_the_walls_axis():
    """archive-1 s1 (main 05defbe): past the X, 1.5 m of floor-wall lines met 0.7-2 rows
    below the horizon with their vanishing column 0.13-0.34 rad off; they filled the
    walls' axis (the last 60 sightings), 0.21 rad off, and the hold through the next
    opening steered the robot along it toward the side wall. Lines that do not meet on
    the camera's horizon are left out: the hold keeps the axis."""
    assert abs(_hold_after_bad_lines()) < 0.02
    # without the check and the walls' consensus (the eighth session's rule: the
    # median of the last 60 sightings) the hold turns the robot onto the wrong axis
    assert abs(_hold_after_bad_lines({"wall_row_tol_px": 0.0, "wall_cluster_rad": 0.0})
               + 0.25) < 0.03


def test_the_horizon_is_the_cameras_and_an_unknown_row_counts():
    """The default horizon is a pinhole's with the navigator's lens tilted up 12 degrees
    (16.9 px down with 64 degrees); a sighting up to ``wall_row_tol_px`` below it or
    ``wall_row_above_px`` above it counts, one 2 rows off either way does not, one whose
    row is not known (a navigator without ``wall_lines``) does; ``horizon_row`` sets it."""
    d, _ = _sighting_drive()
    h, tol, above = d.f._horizon_row(), d.f.cfg.wall_row_tol_px, d.f.cfg.wall_row_above_px
    assert 16.8 < h < 17.1
    assert d.f._on_horizon(h + 0.8 * tol) and d.f._on_horizon(h - 0.8 * above)
    assert not d.f._on_horizon(h + 1.2 * tol) and not d.f._on_horizon(h - 1.2 * above)
    assert not d.f._on_horizon(h + 2.0) and not d.f._on_horizon(h - 2.0)
    assert d.f._on_horizon(math.nan)
    d.f.cfg = replace(d.f.cfg, horizon_row=12.0)
    assert d.f._on_horizon(12.3) and not d.f._on_horizon(h)


def test_without_the_walls_the_hold_keeps_the_axis_of_the_last_metres_not_a_swing():
    """archive-1 s4 (after the horizon check): no walls' axis past the X (its lines
    met off the horizon), and the centring had swung the robot 0.05-0.07 rad off for
    the last metre; the hold kept the odometry's axis of the last 60 frames, 0.07-0.09
    rad off, for 4 m. Without the walls the hold steers to the median heading of the
    last ``hold_axis_frames`` (3.2 m): a 1.2 m swing is out-voted."""
    from .test_follower_rules import _walls_drive

    ends = {}
    for frames in (240, 60):
        # 6 m on the axis, then a swing to -0.15 for 1 m
        d, _ = _walls_drive(["left"], wall_axis_min=0, hold_axis_frames=frames)
        d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
        d.drive(2.0, frame())
        ends[frames] = d.th
    assert abs(ends[240]) < 0.03  # back on the axis of the last 3 m
    assert abs(ends[60] + 0.15) < 0.03  # the old fallback: the swing kept


def test_a_few_sightings_on_the_horizon_make_the_walls_axis():
    """archive-1 s0 (4863942): the navigator drove 0.08-0.09 rad off the axis for the
    first 3.5 m; of the 26 floor-wall sightings, 8 (the start's) met 2 rows off the
    horizon, and the 18 left were fewer than the 20 the walls' axis needed: the hold
    through the first X kept the drifted heading (the odometry's) and the X was missed.
    12 sightings now make the walls' axis."""
    ends = {}
    for need in (12, 20):
        # the ninth session's median of all sightings (the consensus's own minimum
        # is wall_cluster_min: test_heading)
        d, sight = _sighting_drive({"wall_axis_min": need, "wall_cluster_rad": 0.0})
        d.th = -0.09  # the navigator's drift: the odometry's axes are all -0.09
        sight.update(bias=0.3, row=HORIZON + 2.0)
        d.drive(8 * 0.4 / 30, frame())  # 8 frames: lines off the horizon
        sight.update(bias=0.0, row=HORIZON)
        d.drive(18 * 0.4 / 30, frame())  # 18 on it
        sight["on"] = False
        d.drive(3.0, frame())
        assert abs(d.th + 0.09) < 1e-9
        d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
        d.drive(2.0, frame())
        ends[need] = d.th
    assert abs(ends[12]) < 0.02  # the walls' axis
    assert abs(ends[20] + 0.09) < 0.01  # 20 needed: the drift kept
