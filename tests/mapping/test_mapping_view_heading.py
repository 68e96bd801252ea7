"""The heading relative to the corridor seen in the frames, and the first axis taken from it."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from lowres_nav.mapping.odometry import Path2D, correct_heading_axes
from lowres_nav.mapping.view_heading import (FrameHeadings, camera_geometry, light_line_heading,
                                             line_heading)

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
# the first axis
# ---------------------------------------------------------------------------
def _swing_drive(y0=0.4, phi0=math.radians(-3.0), length=20.0, step=0.02, drift_per_m=0.003,
                 gain=0.25):
    """One corridor along x: the robot starts ``y0`` m off the centre line turned ``phi0``,
    and its centring turns it toward the line (heading -gain * y after the first metre's
    swing, so it keeps off-axis for metres); the odometry's heading drifts by
    ``drift_per_m``."""
    n = int(length / step)
    x = np.zeros(n)
    y = np.zeros(n)
    th = np.zeros(n)
    y[0], th[0] = y0, phi0
    for i in range(n - 1):
        target = -gain * y[i]
        th[i + 1] = th[i] + (target - th[i]) * min(1.0, step / 0.3)
        x[i + 1] = x[i] + step * math.cos(th[i])
        y[i + 1] = y[i] + step * math.sin(th[i])
    odo_th = th + drift_per_m * np.arange(n) * step
    ox = np.concatenate(([0.0], np.cumsum(step * np.cos(odo_th[:-1])))) + x[0]
    oy = np.concatenate(([0.0], np.cumsum(step * np.sin(odo_th[:-1])))) + y[0]
    t = np.arange(n) / 30.0
    mode = np.array(["centering"] * n, dtype=object)
    return t, mode, Path2D(x, y, th), Path2D(ox, oy, odo_th)


def _mean_error(p, truth):
    return float(np.mean(np.hypot(p.x - truth.x, p.y - truth.y)))


def test_the_seen_misalignment_fixes_the_first_axis():
    t, mode, truth, raw = _swing_drive()
    odo_only = correct_heading_axes(t, mode, raw)
    rng = np.random.default_rng(0)
    seen = truth.theta + rng.normal(0.0, math.radians(1.5), len(t))  # the axis is 0
    seen[::3] = np.nan  # not every frame shows a line of lights
    corr = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert abs(odo_only.theta[-1]) > math.radians(1.0)  # the swing biased the odometry's axis
    assert abs(corr.theta[-1]) < math.radians(0.4)
    assert corr.final_error(truth) < 0.3 * odo_only.final_error(truth)
    assert _mean_error(corr, truth) < 0.5 * _mean_error(odo_only, truth)
    # a callable gets the window's frame indices only
    asked = []

    def view(idx):
        asked.append(np.asarray(idx))
        return seen[idx]

    again = correct_heading_axes(t, mode, raw, view_heading=view)
    assert np.allclose(again.theta, corr.theta)
    # first the axis window (the first 3 m), then the first corridor for the swing
    assert len(asked) == 2 and asked[0][0] == 0 and len(asked[0]) < 200
    assert len(asked[1]) > 900


def test_the_path_follows_the_seen_swing_onto_the_centre_line():
    # with the seen misalignment on top of the axis the corrected path moves across the
    # corridor as the robot did; the axis alone would keep it 0.4 m off the centre line
    t, mode, truth, raw = _swing_drive(drift_per_m=0.0)
    flat = correct_heading_axes(t, mode, raw, view_heading=truth.theta, follow_view_m=0.0)
    follow = correct_heading_axes(t, mode, raw, view_heading=truth.theta)
    assert abs(truth.y[-1]) < 0.05
    assert abs(flat.y[-1] - truth.y[-1]) > 0.2
    assert follow.final_error(truth) < 0.05 and _mean_error(follow, truth) < 0.03


def test_too_few_seen_frames_keep_the_odometry_axis():
    t, mode, truth, raw = _swing_drive()
    seen = np.full(len(t), np.nan)
    seen[:5] = 0.0
    a = correct_heading_axes(t, mode, raw)
    b = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert np.array_equal(a.theta, b.theta)


def test_frame_headings_of_a_run_folder(tmp_path):
    run = tmp_path / "run"
    assert FrameHeadings.of_run(run) is None  # no frames
    (run / "sequence").mkdir(parents=True)
    cv2.imwrite(str(run / "sequence" / "frame_000000.png"), np.zeros((24, 32), np.uint8))
    assert FrameHeadings.of_run(run) is None  # no tilt known
    assert FrameHeadings.of_run(run, tilt_deg=12.0) is not None
    (run / "summary.json").write_text(json.dumps({"camera": {"lens": "pinhole", "hfov_deg": 64.0,
                                                             "tilt_deg": 12.0}}))
    view = FrameHeadings.of_run(run)
    assert view is not None and view.tilt_deg == 12.0
    assert np.isnan(view([0, 1])).all()  # a black frame and a missing one
    (run / "summary.json").write_text(json.dumps({"camera": {"lens": "fisheye", "tilt_deg": 12}}))
    assert FrameHeadings.of_run(run) is None


def test_map_cli_rejects_a_bad_tilt(tmp_path, capsys):
    from lowres_nav.cli import main

    assert main(["map", str(tmp_path), "--tilt", "75"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lowres-nav: error: --tilt")
