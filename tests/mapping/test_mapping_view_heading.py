"""The seen heading of a run folder's frames, and the first axis taken from it."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np

from lowres_nav.mapping.odometry import Path2D, correct_heading_axes
from lowres_nav.mapping.view_heading import FrameHeadings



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
    # first the axis window (the first metre), then the first corridor: how much of it the
    # view sees, and the swing
    assert len(asked) == 3 and asked[0][0] == 0 and len(asked[0]) < 200
    assert len(asked[1]) > 900 and len(asked[2]) > 900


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


def test_a_first_axis_seen_on_something_else_gives_way_to_the_odometry_axis():
    # over the first 1.2 m the view follows a lit wall patch 15 degrees off the lights'
    # line (what clinic's fixtures do to the light detector), consistently enough to pass
    # the agreement gate; the seen axis is then 15 degrees off and the path worse than
    # raw. The correction is then more than the odometry's drift can explain at the
    # start, so the default keeps the odometry's axis, which beats raw
    t, mode, truth, raw = _swing_drive(drift_per_m=0.01)
    rng = np.random.default_rng(0)
    seen = truth.theta + rng.normal(0.0, math.radians(1.0), len(t))
    seen[:60] -= math.radians(15.0)
    old = correct_heading_axes(t, mode, raw, view_heading=seen, drift_check=False)
    new = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert old.source == "seen" and new.source == "odometry"
    assert old.final_error(truth) > raw.final_error(truth)
    assert _mean_error(old, truth) > _mean_error(raw, truth)
    assert new.final_error(truth) < 0.5 * raw.final_error(truth)
    assert _mean_error(new, truth) < 0.5 * _mean_error(raw, truth)
    assert np.array_equal(new.theta, correct_heading_axes(t, mode, raw).theta)


def test_a_seen_misalignment_a_centred_robot_cannot_have_is_not_followed():
    # over the last 2 m the view follows a reflection 18 degrees off the lights' line,
    # consistently (it passes the agreement with the odometry); a robot that follows the
    # corridor is never that far off its axis, so the path keeps the axis there
    t, mode, truth, raw = _swing_drive(drift_per_m=0.0)
    seen = truth.theta.copy()
    seen[-100:] -= math.radians(18.0)
    old = correct_heading_axes(t, mode, raw, view_heading=seen, misalign_rad=math.inf,
                               start_misalign_rad=math.inf, drift_check=False, swerve_rad=0.0)
    new = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert abs(math.degrees(old.theta[-1] - truth.theta[-1])) > 15.0
    assert abs(math.degrees(new.theta[-1] - truth.theta[-1])) < 1.0
    assert new.final_error(truth) < 0.2 * old.final_error(truth)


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
    assert FrameHeadings.of_run(run) is None  # a fisheye without its distortion
    (run / "summary.json").write_text(json.dumps({"camera": {
        "lens": "fisheye", "hfov_deg": 116.0, "tilt_deg": 6.0, "k1": -0.02, "k2": 0.0}}))
    view = FrameHeadings.of_run(run)
    assert view is not None and (view.lens, view.k1, view.hfov_deg) == ("fisheye", -0.02, 116.0)
    (run / "summary.json").write_text(json.dumps({"camera": {"lens": "cylinder", "tilt_deg": 6}}))
    assert FrameHeadings.of_run(run) is None
    # the simulator maps its run before summary.json is written: it passes its camera entry
    view = FrameHeadings.of_run(run, camera={"lens": "fisheye", "hfov_deg": 116.0,
                                             "tilt_deg": 6.0, "k1": -0.02})
    assert view is not None and (view.lens, view.tilt_deg) == ("fisheye", 6.0)


def test_map_cli_rejects_a_bad_tilt(tmp_path, capsys):
    from lowres_nav.cli import main

    assert main(["map", str(tmp_path), "--tilt", "75"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lowres-nav: error: --tilt")


def _dots(points):
    img = np.full((24, 32), 40, np.uint8)
    for r, c in points:
        img[r, c] = 250
    return img


def test_one_pair_of_light_runs_is_not_a_vanishing_point(tmp_path):
    from lowres_nav.vanishing import light_line_heading

    run = tmp_path / "run"
    (run / "sequence").mkdir(parents=True)
    one_pair = _dots([(2, 15), (2, 16), (6, 15)])  # a light two pixels wide, one more below
    three_runs = _dots([(2, 15), (3, 15), (7, 14)])  # one row of lights: three pairs
    cv2.imwrite(str(run / "sequence" / "frame_000000.png"), one_pair)
    cv2.imwrite(str(run / "sequence" / "frame_000001.png"), three_runs)
    # the percept alone takes any pair; the map's reader asks for two agreeing pairs
    assert np.isfinite(light_line_heading(one_pair, tilt_deg=12.0))
    view = FrameHeadings.of_run(run, tilt_deg=12.0)
    assert view.min_pairs == 2
    got = view([0, 1])
    assert np.isnan(got[0])
    assert got[1] == light_line_heading(three_runs, tilt_deg=12.0)


def test_the_seen_axis_averages_a_view_error_that_changes_with_the_pose():
    # at 32x24 pixels the view's error depends on where the lights fall on the pixel grid:
    # every frame of a stretch of poses shares one error (here +1.5 degrees over the first
    # 0.5 m, -1.5 over the next); a metre's window averages it, half a metre keeps it
    t, mode, truth, raw = _swing_drive(y0=0.0, phi0=0.0, drift_per_m=0.0)
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(truth.x), np.diff(truth.y)))))
    bias = np.where(s % 1.0 < 0.5, math.radians(1.5), math.radians(-1.5))
    seen = truth.theta + bias  # the axis is 0
    short = correct_heading_axes(t, mode, raw, view_heading=seen, view_window_m=0.5,
                                 follow_view_m=0.0)
    corr = correct_heading_axes(t, mode, raw, view_heading=seen, follow_view_m=0.0)
    assert short.source == corr.source == "seen"
    assert abs(math.degrees(short.theta[-1])) > 1.2
    assert abs(math.degrees(corr.theta[-1])) < 0.5


def test_a_view_that_misses_most_of_the_first_corridor_keeps_the_odometry_axis():
    # the lights' line seen on every frame of the first metre (and agreeing there), on few
    # frames after it: 20 % of the first corridor in all, less than min_view_fraction
    t, mode, truth, raw = _swing_drive()
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(truth.x), np.diff(truth.y)))))
    seen = np.where(s < 1.0, truth.theta, np.nan)
    seen[::10] = truth.theta[::10]
    assert np.isfinite(seen).mean() < 0.25
    odo_only = correct_heading_axes(t, mode, raw)
    got = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert got.source == "odometry" and np.array_equal(got.theta, odo_only.theta)
    seen[::3] = truth.theta[::3]  # a third of them: the view serves
    assert correct_heading_axes(t, mode, raw, view_heading=seen).source == "seen"


# ---------------------------------------------------------------------------
# the walls' view: the floor-wall lines' vanishing column
# ---------------------------------------------------------------------------
def _axis_column(phi, *, hfov_deg, tilt_deg, lens="pinhole", k1=0.0):
    """The image column (px, 32x24 image) of the direction along a corridor whose axis is
    ``phi`` to the robot's right (a far point on it, at camera height), projected through a
    camera pitched up by ``tilt_deg``: pinhole or equidistant-with-k1 fisheye."""
    d = np.array([math.cos(phi), -math.sin(phi), 0.0])  # robot frame: x forward, y left, z up
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    fwd, left, up = c * d[0] + s * d[2], d[1], -s * d[0] + c * d[2]  # camera frame
    if lens == "pinhole":
        f = 16.0 / math.tan(math.radians(hfov_deg) / 2.0)
        return 15.5 - f * left / fwd
    half = math.radians(hfov_deg) / 2.0
    f = 16.0 / (half * (1.0 + k1 * half ** 2))
    theta = math.acos(fwd)
    r = f * theta * (1.0 + k1 * theta ** 2)
    return 15.5 - r * left / math.hypot(left, up)


def test_wall_headings_turn_the_vanishing_column_into_the_misalignment():
    from lowres_nav.mapping.view_heading import wall_headings

    phis = np.radians([-12.0, -4.0, 0.0, 3.0, 10.0])  # the axis to the right: robot turned left
    cols = [_axis_column(p, hfov_deg=64.0, tilt_deg=12.0) for p in phis]
    got = wall_headings(cols, hfov_deg=64.0, tilt_deg=12.0)
    assert np.allclose(got, phis, atol=1e-6)  # heading minus axis, > 0 turned left of it
    cols = [_axis_column(p, hfov_deg=116.0, tilt_deg=6.0, lens="fisheye", k1=-0.02) for p in phis]
    got = wall_headings(cols, hfov_deg=116.0, tilt_deg=6.0, lens="fisheye", k1=-0.02)
    assert np.allclose(got, phis, atol=1e-4)
    assert np.isnan(wall_headings([np.nan], hfov_deg=64.0, tilt_deg=0.0)).all()


def test_wall_headings_of_a_run_folder_and_both_views_in_one(tmp_path):
    from lowres_nav.mapping.view_heading import BothHeadings, run_views, wall_headings_of_run

    run = tmp_path / "run"
    (run / "sequence").mkdir(parents=True)
    cv2.imwrite(str(run / "sequence" / "frame_000000.png"), np.zeros((24, 32), np.uint8))
    with open(run / "frames.csv", "w") as fh:
        fh.write("index,t,mode,wall_vp_col\n0,0.0,centering,15.5\n1,0.03,centering,\n")
    assert wall_headings_of_run(run) is None  # the camera not known
    pin = {"lens": "pinhole", "hfov_deg": 64.0, "tilt_deg": 12.0}
    (run / "summary.json").write_text(json.dumps({"camera": pin}))
    got = wall_headings_of_run(run)
    assert got[0] == 0.0 and np.isnan(got[1])
    assert wall_headings_of_run(run, [np.nan, np.nan]) is None  # the walls never seen
    view, walls = run_views(run)
    assert isinstance(view, BothHeadings) and walls is not None  # a pinhole: both at once
    (run / "summary.json").write_text(json.dumps({"camera": {
        "lens": "fisheye", "hfov_deg": 116.0, "tilt_deg": 6.0, "k1": -0.02}}))
    view, walls = run_views(run)
    assert isinstance(view, FrameHeadings) and walls is not None  # a fisheye: walls stand in
    both = BothHeadings(np.array([0.02, np.nan, 0.01, np.nan]), np.array([0.04, 0.03, np.nan,
                                                                          np.nan]))
    out = both([0, 1, 2, 3])
    assert np.allclose(out[:3], [0.03, 0.03, 0.01]) and np.isnan(out[3])


def _weave_drive(length=20.0, step=0.02, weave=math.radians(5.0), drift_per_m=0.004):
    """One corridor along x; the robot weaves about the centre line (heading
    ``weave`` sin, period 7 m: over the odometry's 3 m axis window the mean heading is
    not the axis) and the odometry drifts ``drift_per_m`` rad/m."""
    n = int(length / step)
    s = np.arange(n) * step
    th = weave * np.sin(2 * math.pi * s / 7.0)
    x = np.concatenate(([0.0], np.cumsum(step * np.cos(th[:-1]))))
    y = np.concatenate(([0.0], np.cumsum(step * np.sin(th[:-1]))))
    odo_th = th + drift_per_m * s
    ox = np.concatenate(([0.0], np.cumsum(step * np.cos(odo_th[:-1]))))
    oy = np.concatenate(([0.0], np.cumsum(step * np.sin(odo_th[:-1]))))
    t = np.arange(n) / 30.0
    return t, np.array(["centering"] * n, dtype=object), Path2D(x, y, th), Path2D(ox, oy, odo_th)


def test_the_walls_give_the_first_axis_where_the_lights_give_none():
    # no lights seen (two rows of troffers, small downlights): the odometry's axis holds the
    # weave of its 3 m window; the walls see the misalignment, so their first axis does not
    t, mode, truth, raw = _weave_drive()
    rng = np.random.default_rng(1)
    walls = truth.theta + rng.normal(0.0, math.radians(0.7), len(t))
    walls[::4] = np.nan
    lights = np.full(len(t), np.nan)
    odo_only = correct_heading_axes(t, mode, raw, view_heading=lights)
    corr = correct_heading_axes(t, mode, raw, view_heading=lights, wall_heading=walls)
    assert odo_only.source == "odometry" and corr.source == "walls"
    assert abs(math.degrees(odo_only.theta[-1])) > 2.0  # flat: the axis, which is 0
    # the walls' axis, and the seen weave on top of it (the first stretch follows the view)
    assert abs(math.degrees(corr.theta[-1] - truth.theta[-1])) < 0.5
    assert corr.final_error(truth) < 0.3 * odo_only.final_error(truth)
    assert _mean_error(corr, truth) < 0.5 * _mean_error(odo_only, truth)
    assert corr.final_error(truth) < 0.3 * raw.final_error(truth)
    # a lights' axis the drift check rejects (over the first 1.2 m the view follows a lit
    # wall patch 15 degrees off: the seen axis is that far off) gives way to the walls' too
    wrong = truth.theta + rng.normal(0.0, math.radians(0.7), len(t))
    wrong[:60] -= math.radians(15.0)
    no_walls = correct_heading_axes(t, mode, raw, view_heading=wrong)
    corr2 = correct_heading_axes(t, mode, raw, view_heading=wrong, wall_heading=walls)
    assert no_walls.source == "odometry" and corr2.source == "walls"
    assert np.array_equal(corr2.theta, corr.theta)
    # lights seen: the walls change nothing
    seen = truth.theta + rng.normal(0.0, math.radians(0.7), len(t))
    a = correct_heading_axes(t, mode, raw, view_heading=seen)
    b = correct_heading_axes(t, mode, raw, view_heading=seen, wall_heading=walls)
    assert a.source == b.source == "seen" and np.array_equal(a.theta, b.theta)


def test_a_combined_view_the_gates_reject_falls_back_to_its_lights_alone():
    # the lights agree within 0.4 degrees, the floor-wall lines are noisy (6 degrees):
    # their mean spreads past the 2 degree agreement gate over the first metre, and the
    # lights alone, not the noisy walls' or the odometry's axis, give the first one
    from lowres_nav.mapping.view_heading import BothHeadings

    t, mode, truth, raw = _weave_drive()
    rng = np.random.default_rng(3)
    lights = truth.theta + rng.normal(0.0, math.radians(0.4), len(t))
    walls = truth.theta + rng.normal(0.0, math.radians(6.0), len(t))
    both = BothHeadings(lights, walls)
    corr = correct_heading_axes(t, mode, raw, view_heading=both, wall_heading=walls)
    alone = correct_heading_axes(t, mode, raw, view_heading=lights)
    assert corr.source == "seen" and np.array_equal(corr.theta, alone.theta)
    # the mean itself is rejected by the first metre's gate (that is what the fallback is
    # for; the noisy-but-steady test, off here, comes only after every view's gate) ...
    without = correct_heading_axes(t, mode, raw, view_heading=lambda i: both(i),
                                   wall_heading=walls, steady_view_m=0.0)
    assert without.source in ("walls", "odometry")
    # ... and the lights' path is the better one
    assert corr.final_error(truth) < 0.5 * without.final_error(truth)
    assert corr.final_error(truth) < 0.3 * raw.final_error(truth)


def _swing_after_turn_drive(step=0.02, swing=math.radians(6.0), decay_m=2.5, drift_per_m=0.01):
    """8 m along x on the axis, a 90 degree turn in place (``turning``), then 8 m along y
    with the robot swinging slowly onto the second corridor's line (heading ``swing``
    exp(-s / decay_m) off its axis); the odometry drifts ``drift_per_m`` rad/m. Returns
    also the true misalignment per frame (what the view sees, rad)."""
    rows = []
    x = y = ox = oy = err = 0.0

    def move(th, mis, mode):
        nonlocal x, y, ox, oy, err
        x += step * math.cos(th)
        y += step * math.sin(th)
        err += drift_per_m * step
        ox += step * math.cos(th + err)
        oy += step * math.sin(th + err)
        rows.append((x, y, th, ox, oy, th + err, mode, mis))

    for _ in range(int(8.0 / step)):
        move(0.0, 0.0, "centering")
    for j in range(1, 41):
        a = (math.pi / 2 + swing) * j / 40
        rows.append((x, y, a, ox, oy, a + err, "turning", math.nan))
    for i in range(int(8.0 / step)):
        mis = swing * math.exp(-i * step / decay_m)
        move(math.pi / 2 + mis, mis, "centering")
    t = np.arange(len(rows)) / 30.0
    mode = np.array([r[6] for r in rows], dtype=object)
    truth, raw = (Path2D(*(np.array([r[k] for r in rows]) for k in ks)) for ks in ((0, 1, 2),
                                                                                   (3, 4, 5)))
    return t, mode, truth, raw, np.array([r[7] for r in rows])


def test_the_seen_misalignment_is_followed_on_every_stretch():
    # after the turn the robot swings onto the second corridor's line over metres (the
    # fisheye's robot drives off the axis before a junction too); the axis alone flattens
    # what is left of the swing past the settling; with the first axis seen, the view's
    # misalignment is followed on the second stretch as on the first
    t, mode, truth, raw, mis = _swing_after_turn_drive()
    rng = np.random.default_rng(2)
    seen = mis + rng.normal(0.0, math.radians(0.5), len(t))
    corr = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert corr.source == "seen"
    second = np.arange(len(t)) > len(t) // 2 + 100  # past the turn and the first 2 m after it
    flat_err = np.abs(corr.theta[second] - truth.theta[second])
    assert np.max(flat_err) < math.radians(1.0)  # the swing is followed, not erased
    assert corr.final_error(truth) < 0.05
    no_view_after = seen.copy()
    no_view_after[len(t) // 2:] = np.nan  # the view blind on the second corridor: its axis
    flat = correct_heading_axes(t, mode, raw, view_heading=no_view_after)
    assert flat.source == "seen"
    assert flat.final_error(truth) > 3.0 * corr.final_error(truth)
