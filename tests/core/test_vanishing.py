"""The percept: the robot's heading relative to the corridor seen in one frame, from the
vanishing point of the ceiling lights' rows (constructed pixel sets and rendered frames)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav.vanishing import camera_geometry, light_line_heading, line_heading

F, CX, CY, HORIZON = camera_geometry(32, 24, 64.0, 12.0)


def _project(y_robot, phi, lateral=0.0, height=2.3, along=np.arange(3.0, 30.0, 0.25)):
    """Image (rows, cols) of ceiling points ``lateral`` m left of the axis, ``along`` m ahead,
    seen by the simulator's pinhole (principal point shifted by the tilt) from a robot
    ``y_robot`` m left of the axis turned ``phi`` rad left of it; only the visible ones."""
    dx, dy = np.asarray(along, float), lateral - y_robot
    fwd = dx * math.cos(phi) + dy * math.sin(phi)
    left = -dx * math.sin(phi) + dy * math.cos(phi)
    cols = CX - F * left / fwd
    rows = HORIZON - F * height / fwd
    ok = (rows >= -0.5) & (rows <= 23.5) & (cols >= -0.5) & (cols <= 31.5)
    return rows[ok], cols[ok]


@pytest.mark.parametrize("phi_deg", [-5.0, 0.0, 1.5, 4.0])
def test_the_lights_line_gives_the_heading_whatever_the_lateral_offset(phi_deg):
    phi = math.radians(phi_deg)
    means = []
    for y in (-0.6, -0.15, 0.0, 0.3):
        rows, cols = _project(y, phi)
        got = line_heading(rows, cols, np.ones_like(rows), f=F, cx=CX, horizon_row=HORIZON)
        assert math.degrees(got) == pytest.approx(phi_deg, abs=0.01)
        means.append(cols.mean())
    # the mean light column (what the navigator centres on) moves with the offset
    assert np.ptp(means) > 1.0


def test_two_rows_of_lights_and_a_row_beside_the_centre_give_it_too():
    phi = math.radians(-2.0)
    r1, c1 = _project(0.2, phi, lateral=0.6)
    r2, c2 = _project(0.2, phi, lateral=-0.6)
    rows, cols = np.concatenate([r1, r2]), np.concatenate([c1, c2])
    got = line_heading(rows, cols, np.ones_like(rows), f=F, cx=CX, horizon_row=HORIZON)
    assert math.degrees(got) == pytest.approx(-2.0, abs=0.05)
    got = line_heading(r1, c1, np.ones_like(r1), f=F, cx=CX, horizon_row=HORIZON)
    assert math.degrees(got) == pytest.approx(-2.0, abs=0.01)


def test_a_crossing_corridors_lights_are_left_out():
    phi = math.radians(2.0)
    rows, cols = _project(-0.1, phi, along=np.arange(3.5, 30.0, 2.5))  # lights 2.5 m apart
    assert rows.size >= 5
    # a crossing corridor's row of lights 8 m ahead, seen across the right half of the view
    rows = np.concatenate([rows, np.full(6, HORIZON - F * 2.3 / 8.0)])
    cols = np.concatenate([cols, np.linspace(18.0, 30.0, 6)])
    got = line_heading(rows, cols, np.ones_like(rows), f=F, cx=CX, horizon_row=HORIZON)
    assert math.degrees(got) == pytest.approx(2.0, abs=0.05)
    slope, icpt = np.polyfit(rows - HORIZON, cols, 1)  # what a line fit through all would say
    assert abs(math.degrees(math.atan((icpt - CX) / F)) - 2.0) > 2.0


def test_a_wide_light_counts_once_per_row():
    # a troffer four pixels wide in two rows near the top, a small far light: its rows'
    # centres, not its pixel pairs, make the line
    rows = np.array([1, 1, 1, 1, 2, 2, 2, 2, 9])
    cols = np.array([14, 15, 16, 17, 14, 15, 16, 17, 15.5])
    got = line_heading(rows, cols, np.ones(9), f=F, cx=CX, horizon_row=HORIZON)
    assert math.degrees(got) == pytest.approx(0.0, abs=0.01)


def test_no_line_no_heading():
    kw = dict(f=F, cx=CX, horizon_row=HORIZON)
    assert math.isnan(line_heading([3, 3, 3], [10, 11, 12], [1, 1, 1], **kw))  # one row only
    assert math.isnan(line_heading([3, 5], [10, 11], [1, 1], **kw))  # too few pixels
    assert math.isnan(line_heading([2, 3, 4], [0, 10, 20], [1, 1, 1], **kw))  # leaning away
    assert math.isnan(light_line_heading(np.zeros((24, 32), np.uint8), tilt_deg=12.0))


def test_rendered_corridor_frames():
    # the simulator's straight corridor through its webcam: the seen heading follows the
    # true one within a degree while the robot stands 0.5 m either side of the centre
    from lowres_nav.sim.render import Renderer
    from lowres_nav.sim.world import load_world

    w = load_world("straight")
    r = Renderer(w, seed=3)
    for phi_deg in (-4.0, 0.0, 3.0):
        seen = [light_line_heading(r.render(4.0, y, math.radians(phi_deg)), tilt_deg=12.0)
                for y in (-0.5, 0.0, 0.5)]
        assert np.allclose(np.degrees(seen), phi_deg, atol=1.0), (phi_deg, np.degrees(seen))


# ---------------------------------------------------------------------------
# a fisheye (the simulator's wide profile: 116 degrees, k1 = -0.02, pitched up 6 degrees)
# ---------------------------------------------------------------------------
def _fisheye_project(y_robot, phi, lateral=0.0, height=2.3, along=np.arange(2.0, 30.0, 0.25),
                     hfov=116.0, tilt=6.0, k1=-0.02, k2=0.0, w=32, h=24):
    """Image (rows, cols) of ceiling points through a Kannala-Brandt fisheye pitched up by
    ``tilt`` deg (written out here, independently of the module's inverse)."""
    from lowres_nav.vanishing import fisheye_geometry

    f, cx, cy = fisheye_geometry(w, h, hfov, k1, k2)
    dx, dy = np.asarray(along, float), lateral - y_robot
    fwd = dx * math.cos(phi) + dy * math.sin(phi)
    left = -dx * math.sin(phi) + dy * math.cos(phi)
    up = np.full_like(fwd, height)
    c, s = math.cos(math.radians(tilt)), math.sin(math.radians(tilt))
    cam_x, cam_z = c * fwd + s * up, -s * fwd + c * up  # into the pitched camera's frame
    lat = np.hypot(left, cam_z)
    th = np.arctan2(lat, cam_x)
    r = f * th * (1 + k1 * th ** 2 + k2 * th ** 4)
    cols, rows = cx - r * left / lat, cy - r * cam_z / lat
    ok = (rows >= -0.5) & (rows <= h - 0.5) & (cols >= -0.5) & (cols <= w - 0.5)
    return rows[ok], cols[ok]


def test_fisheye_points_are_mapped_to_a_level_pinhole():
    from lowres_nav.vanishing import fisheye_to_level

    # one row of lights, bent in the fisheye image, is straight in the level pinhole
    rows, cols = _fisheye_project(0.3, math.radians(4.0))
    assert rows.size >= 8
    bent = np.polyfit(rows, cols, 2)[0]
    r, c, f = fisheye_to_level(rows, cols, width=32, height=24, hfov_deg=116.0, tilt_deg=6.0,
                               k1=-0.02, k2=0.0)
    assert abs(np.polyfit(r, c, 2)[0]) < 1e-3 < abs(bent)
    # and it meets the horizon row (0) at f tan(phi)
    slope, icpt = np.polyfit(r, c, 1)
    assert math.degrees(math.atan(icpt / f)) == pytest.approx(4.0, abs=0.01)


@pytest.mark.parametrize("phi_deg", [-6.0, 0.0, 3.0])
def test_fisheye_lights_give_the_heading(phi_deg):
    from lowres_nav.vanishing import fisheye_geometry, fisheye_to_level

    f, _, _ = fisheye_geometry(32, 24, 116.0, -0.02, 0.0)

    def level(r, c):
        return fisheye_to_level(r, c, width=32, height=24, hfov_deg=116.0, tilt_deg=6.0,
                                k1=-0.02, k2=0.0)[:2]

    for y in (-0.5, 0.0, 0.4):
        rows, cols = _fisheye_project(y, math.radians(phi_deg))
        got = line_heading(rows, cols, np.ones_like(rows), f=f, cx=0.0, horizon_row=0.0,
                           rectify=level)
        assert math.degrees(got) == pytest.approx(phi_deg, abs=0.05)
        if y != 0.0:  # read as a pinhole, the bent row off the centre puts it elsewhere
            fp, cxp, _, hor = camera_geometry(32, 24, 116.0, 6.0)
            wrong = line_heading(rows, cols, np.ones_like(rows), f=fp, cx=cxp, horizon_row=hor)
            assert not abs(math.degrees(wrong) - phi_deg) < 0.5


def test_a_lens_it_does_not_know_is_an_error():
    with pytest.raises(ValueError, match="lens"):
        light_line_heading(np.zeros((24, 32), np.uint8), lens="cylinder")
