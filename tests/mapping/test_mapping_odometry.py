"""Heading-corrected odometry on simulated drives with known drift; reading run odometry."""

import math

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.mapping.odometry import (Path2D, correct_heading, correct_heading_axes,
                                      load_run_odometry)

DT = 1.0 / 30.0


def _drive(bias_rad_s=0.01, turn_scale=1.0, seconds=20.0):
    """Straight (centering), 90 deg left turn (turning), straight (homing).

    The true robot rotates exactly as commanded. The wheel odometry measures
    distance exactly but its heading drifts by ``bias_rad_s`` while driving
    and it sees turns scaled by ``turn_scale``.
    """
    t, mode, omega = [], [], []
    n1 = int(seconds / DT)
    k = 0
    for i in range(n1):
        t.append(k * DT); mode.append("centering"); omega.append(0.05 * math.sin(i / 20.0)); k += 1
    n_turn = int(round((math.pi / 2) / 0.7 / DT))
    for i in range(n_turn):
        t.append(k * DT); mode.append("turning"); omega.append(0.7); k += 1
    for i in range(n1):
        t.append(k * DT); mode.append("homing"); omega.append(0.15 * ((i // 15) % 3 - 1)); k += 1
    t, omega = np.array(t), np.array(omega)
    v = np.array([0.0 if m == "turning" else 0.4 for m in mode])
    n = len(t)
    tx, ty, tth = np.zeros(n), np.zeros(n), np.zeros(n)
    ox, oy, oth = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n - 1):
        dth = omega[i] * DT
        ds = v[i] * DT
        tth[i + 1] = tth[i] + dth
        mid = tth[i] + 0.5 * dth
        tx[i + 1], ty[i + 1] = tx[i] + ds * math.cos(mid), ty[i] + ds * math.sin(mid)
        odth = dth * turn_scale if mode[i] == "turning" else dth + bias_rad_s * DT
        oth[i + 1] = oth[i] + odth
        omid = oth[i] + 0.5 * odth
        ox[i + 1], oy[i + 1] = ox[i] + ds * math.cos(omid), oy[i] + ds * math.sin(omid)
    return t, np.array(mode, dtype=object), omega, Path2D(tx, ty, tth), Path2D(ox, oy, oth)


def test_corrected_error_is_much_smaller_than_raw_with_heading_drift():
    t, mode, omega, truth, raw = _drive(bias_rad_s=0.01)
    corr = correct_heading(t, mode, omega, raw)
    raw_err, corr_err = raw.final_error(truth), corr.final_error(truth)
    assert raw_err > 0.5  # 0.4 rad of drift over 16 m
    assert corr_err < 0.02 * raw_err
    assert abs(corr.theta[-1] - truth.theta[-1]) < 1e-6
    # distance is the odometry's: path lengths agree
    assert corr.length() == pytest.approx(raw.length(), rel=1e-9)


def test_turns_trust_the_wheel_odometry():
    # the odometry over-reads turns by 5 %; the commanded rotation during the
    # turn is deliberately wrong (0): the corrected heading must follow the
    # odometry in turning mode, not the command
    t, mode, omega, truth, raw = _drive(bias_rad_s=0.0, turn_scale=1.05)
    omega_cmd = omega.copy()
    omega_cmd[mode == "turning"] = 0.0
    corr = correct_heading(t, mode, omega_cmd, raw)
    turn_odo = raw.theta[-1] - raw.theta[0]
    assert corr.theta[-1] - corr.theta[0] == pytest.approx(turn_odo, abs=1e-9)
    assert corr.theta[-1] == pytest.approx(truth.theta[-1] + 0.05 * math.pi / 2, abs=0.02)


def test_no_drift_gives_the_raw_path_back():
    t, mode, omega, truth, raw = _drive(bias_rad_s=0.0)
    corr = correct_heading(t, mode, omega, raw)
    assert np.allclose(corr.x, raw.x, atol=1e-9) and np.allclose(corr.y, raw.y, atol=1e-9)


def test_backwards_motion_keeps_its_sign():
    n = 31
    t = np.arange(n) * DT
    raw = Path2D(-0.01 * np.arange(n), np.zeros(n), np.zeros(n))  # reversing along -x
    corr = correct_heading(t, np.array(["centering"] * n, dtype=object), np.zeros(n), raw)
    assert corr.x[-1] == pytest.approx(-0.3) and abs(corr.y[-1]) < 1e-12


def test_odometry_csv_is_interpolated_at_frame_times(tmp_path):
    (tmp_path / "odometry.csv").write_text(
        "t,x,y,theta,v_left,v_right\n0.0,0,0,3.1,0,0\n1.0,1,0,-3.1,0,0\n2.0,2,2,-3.1,0,0\n")
    odo = load_run_odometry(tmp_path, np.array([0.5, 1.5, 3.0]))
    assert odo.source == "odometry.csv"
    assert odo.raw.x.tolist() == [0.5, 1.5, 2.0]
    assert odo.raw.y.tolist() == [0.0, 1.0, 2.0]
    # theta is unwrapped before interpolating: half way between 3.1 and -3.1 is pi, not 0
    assert abs(abs(odo.raw.theta[0]) - math.pi) < 0.05
    assert odo.truth is None


def test_trajectory_csv_gives_odometry_and_truth(tmp_path):
    rows = ["index,t,x,y,theta,odom_x,odom_y,odom_theta,corr_x,corr_y,corr_theta"]
    for i in range(3):
        rows.append(f"{i},{i / 30},{i},0,0,{i * 1.1},0,0.1,,,")
    (tmp_path / "trajectory.csv").write_text("\n".join(rows) + "\n")
    odo = load_run_odometry(tmp_path, np.arange(3) / 30)
    assert odo.source == "trajectory.csv"
    assert odo.raw.x.tolist() == pytest.approx([0, 1.1, 2.2])
    assert odo.truth.x.tolist() == [0, 1, 2]
    with pytest.raises(InputError, match="3 rows but frames.csv has 4"):
        load_run_odometry(tmp_path, np.arange(4) / 30)


def test_no_odometry_is_a_one_line_error(tmp_path):
    with pytest.raises(InputError, match="no odometry"):
        load_run_odometry(tmp_path, np.arange(3) / 30)


# ---------------------------------------------------------------------------
# the corridor-axis correction (the maps' default)
# ---------------------------------------------------------------------------
def _corridor_drive(legs, drift_per_m=0.0, walk_std=0.0, turn_scale=1.0, wiggle=0.0,
                    curve_m=0.0, step=0.02, seed=0, swerve=None):
    """A robot following straight corridors [(axis_deg, length_m)] joined by turns.

    The true heading holds the corridor axis plus a wiggle of amplitude ``wiggle`` rad
    (period 3 m: the centring's weave, lateral motion of a few cm); turns are in place
    (``turning``) or, with ``curve_m`` > 0, driven in a ``centering`` arc that long.
    The odometry's distances are exact; its heading drifts by ``drift_per_m`` rad per
    metre, takes a random walk of ``walk_std`` rad per step, reads turns
    ``turn_scale`` times their size. ``swerve`` (leg, from_m, to_m, rad): on that leg the
    robot drives ``rad`` off its axis from ``from_m`` to ``to_m`` (ramps of 0.3 m)."""
    rng = np.random.default_rng(seed)
    x = y = ox = oy = s = 0.0
    rows = []

    def move(th_true, mode, err):
        nonlocal x, y, ox, oy, s
        x += step * math.cos(th_true)
        y += step * math.sin(th_true)
        s += step
        err += drift_per_m * step + rng.normal(0.0, walk_std) if walk_std else drift_per_m * step
        ox += step * math.cos(th_true + err)
        oy += step * math.sin(th_true + err)
        rows.append((x, y, th_true, ox, oy, th_true + err, mode))
        return err

    err = 0.0
    axis = math.radians(legs[0][0])
    for k, (hd, length) in enumerate(legs):
        if k:
            d = math.remainder(math.radians(hd) - axis, 2 * math.pi)
            if curve_m > 0:
                n = int(round(curve_m / step))
                for j in range(1, n + 1):
                    err += (turn_scale - 1.0) * d / n
                    err = move(axis + d * j / n, "centering", err)
            else:
                for j in range(1, 41):
                    err += (turn_scale - 1.0) * d / 40
                    rows.append((x, y, axis + d * j / 40, ox, oy, axis + d * j / 40 + err,
                                 "turning"))
            axis += d
        for i in range(int(round(length / step))):
            off = 0.0
            if swerve is not None and swerve[0] == k:
                d_m = i * step
                ramp = min(max((d_m - swerve[1]) / 0.3, 0.0), 1.0, max((swerve[2] - d_m) / 0.3, 0.0))
                off = swerve[3] * ramp
            err = move(axis + off + wiggle * math.sin(2 * math.pi * i * step / 3.0), "centering",
                       err)
    t = np.arange(len(rows)) * DT
    mode = np.array([r[6] for r in rows], dtype=object)
    truth = Path2D(*(np.array([r[k] for r in rows]) for k in (0, 1, 2)))
    raw = Path2D(*(np.array([r[k] for r in rows]) for k in (3, 4, 5)))
    return t, mode, truth, raw


def _mean_error(p, truth):
    return float(np.mean(np.hypot(p.x - truth.x, p.y - truth.y)))


def test_corridor_axes_remove_turn_errors_exactly():
    t, mode, truth, raw = _corridor_drive([(0, 10.0), (90, 10.0), (180, 6.0)], turn_scale=85 / 90)
    corr = correct_heading_axes(t, mode, raw)
    assert raw.final_error(truth) > 1.0
    assert corr.final_error(truth) < 0.02 and _mean_error(corr, truth) < 0.01
    assert corr.theta[-1] == pytest.approx(math.pi, abs=1e-3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_corridor_axes_beat_raw_under_drift_random_walk_and_turn_errors(seed):
    # about the simulator's odometry: 0.008 rad/m drift, a random walk of 0.014 rad per
    # sqrt(m), turns read 3 % long; what is left is the first axis' estimate (the mean
    # odometry heading over the first 3 m, which has drifted by then)
    t, mode, truth, raw = _corridor_drive([(0, 15.0), (90, 10.0), (180, 8.0)],
                                          drift_per_m=0.008, walk_std=0.002, turn_scale=1.03,
                                          wiggle=0.02, seed=seed)
    corr = correct_heading_axes(t, mode, raw)
    assert raw.final_error(truth) > 1.5 and _mean_error(raw, truth) > 0.4
    assert corr.final_error(truth) < 0.25 * raw.final_error(truth)
    assert _mean_error(corr, truth) < 0.5 * _mean_error(raw, truth)
    assert abs(corr.theta[-1] - truth.theta[-1]) < 0.07
    assert corr.length() == pytest.approx(raw.length(), rel=1e-9)  # distances are the odometry's


def test_corridor_axes_on_a_single_corridor_with_drift():
    # one corridor: nothing to snap, but the heading while centred is the axis; the
    # axis itself is the odometry's mean heading over the first 3 m, drifted by then
    t, mode, truth, raw = _corridor_drive([(0, 25.0)], drift_per_m=0.01, wiggle=0.02)
    corr = correct_heading_axes(t, mode, raw)
    assert raw.final_error(truth) > 2.5
    assert corr.final_error(truth) < 0.2 * raw.final_error(truth)
    assert _mean_error(corr, truth) < 0.3 * _mean_error(raw, truth)
    assert np.ptp(corr.theta[300:]) < 1e-9  # past the settling: one heading, the axis


def test_a_turn_driven_in_a_driving_mode_is_not_a_corridor():
    # the 90 deg turn is a 1 m arc in 'centering' with the odometry reading it 5 % short:
    # it is cut out of the stretches and snapped like an in-place turn
    t, mode, truth, raw = _corridor_drive([(0, 10.0), (90, 10.0)], turn_scale=0.95, curve_m=1.0)
    corr = correct_heading_axes(t, mode, raw)
    assert raw.final_error(truth) > 0.6
    assert corr.final_error(truth) < 0.1
    assert corr.theta[-1] == pytest.approx(math.pi / 2, abs=1e-3)
    uncut = correct_heading_axes(t, mode, raw, turn_rad_per_m=0.0)  # one stretch: no snap
    assert uncut.final_error(truth) > 0.5


@pytest.mark.parametrize("out_and_back", [False, True])
def test_a_swerve_off_the_axis_is_followed_not_flattened(out_and_back):
    # a wide lens's robot drives 20 degrees off the corridor for 2 m before a junction
    # (toward the next corridor's lights), then turns there, or swerves out and back: the
    # flat axis would put that part of the path beside the corridor (and the drift check
    # then gave the raw path back); the correction follows the odometry over the swerve
    to = 13.0 if out_and_back else 12.0
    t, mode, truth, raw = _corridor_drive([(0, 12.0), (90, 8.0)], drift_per_m=0.008,
                                          wiggle=0.02, swerve=(0, 10.0, to, math.radians(20)))
    flat = correct_heading_axes(t, mode, raw, swerve_rad=0.0)
    corr = correct_heading_axes(t, mode, raw)
    assert corr.source == "odometry"
    assert corr.final_error(truth) < 0.5 * raw.final_error(truth)
    assert _mean_error(corr, truth) < 0.5 * _mean_error(raw, truth)
    assert corr.final_error(truth) < 0.5 * flat.final_error(truth)
    assert _mean_error(corr, truth) < 0.7 * _mean_error(flat, truth)
    # over the swerve the corrected heading is the true one within the odometry's drift
    i = int(np.argmin(np.abs(truth.x - 11.0)))
    assert abs(corr.theta[i] - truth.theta[i]) < math.radians(3.0)


def test_a_weave_is_not_a_swerve():
    # the centring's weave (+-6 degrees, period 3 m) stays under the swerve threshold:
    # the path past the settling keeps one heading, the axis
    t, mode, truth, raw = _corridor_drive([(0, 25.0)], drift_per_m=0.01, wiggle=0.1)
    corr = correct_heading_axes(t, mode, raw)
    assert np.ptp(corr.theta[300:]) < 1e-9


def test_corridor_axes_without_a_stretch_give_the_raw_path():
    t, mode, truth, raw = _corridor_drive([(0, 0.5)], drift_per_m=0.05)
    corr = correct_heading_axes(t, mode, raw)
    assert np.allclose(corr.x, raw.x) and np.allclose(corr.y, raw.y)


def test_a_turn_the_axes_cannot_round_falls_back_to_the_raw_path():
    # a 40 degree bend (not a multiple of 90): the rule rounds it to 0 and the corrected
    # path runs straight on, metres from the truth; that is more than the odometry's
    # drift can explain, so the default gives the raw path back
    t, mode, truth, raw = _corridor_drive([(0, 12.0), (40, 12.0)], drift_per_m=0.005,
                                          wiggle=0.02)
    old = correct_heading_axes(t, mode, raw, drift_check=False)
    new = correct_heading_axes(t, mode, raw)
    assert old.source == "odometry" and new.source == "raw"
    assert old.final_error(truth) > 3.0 * raw.final_error(truth)
    assert _mean_error(old, truth) > 3.0 * _mean_error(raw, truth)
    assert new.final_error(truth) == pytest.approx(raw.final_error(truth), abs=1e-9)
    assert _mean_error(new, truth) == pytest.approx(_mean_error(raw, truth), abs=1e-9)


def test_the_drift_check_keeps_a_good_correction():
    # the drives of the tests above, drift, random walk and turn errors included: every
    # frame's correction is within what the odometry's drift explains
    from lowres_nav.mapping.odometry import drift_explains

    t, mode, truth, raw = _corridor_drive([(0, 15.0), (90, 10.0), (180, 8.0)],
                                          drift_per_m=0.008, walk_std=0.002, turn_scale=1.03,
                                          wiggle=0.02, seed=1)
    corr = correct_heading_axes(t, mode, raw)
    assert corr.source == "odometry" and drift_explains(corr, raw)
    assert np.array_equal(corr.theta, correct_heading_axes(t, mode, raw, drift_check=False).theta)
    # a heading rotated 10 degrees, where the odometry is still exact, is not; a larger
    # misalignment allowed over the first 2 m only (a start angled off the axis) does not
    # cover it, since it lasts
    turned = Path2D(corr.x, corr.y, corr.theta + math.radians(10.0))
    assert not drift_explains(turned, raw)
    assert not drift_explains(turned, raw, start_misalign_rad=math.radians(16.0))
    assert drift_explains(turned, raw, misalign_rad=math.radians(16.0))


def _lost_lights_drive(off_deg=6.0, drift_per_m=0.004, step=0.02):
    """12 m along x in ``centering`` with a small weave, then 4 m in ``homing`` in which the
    robot swings ``off_deg`` degrees off the axis (the lights lost before a corridor's end);
    the odometry drifts by ``drift_per_m`` rad per metre."""
    x = y = ox = oy = err = 0.0
    rows = []
    n1, n2 = int(12.0 / step), int(4.0 / step)
    for i in range(n1 + n2):
        if i < n1:
            th, mode = 0.02 * math.sin(2 * math.pi * i * step / 3.0), "centering"
        else:
            th, mode = math.radians(off_deg) * min(1.0, (i - n1) / (0.3 * n2)), "homing"
        x += step * math.cos(th)
        y += step * math.sin(th)
        err += drift_per_m * step
        ox += step * math.cos(th + err)
        oy += step * math.sin(th + err)
        rows.append((x, y, th, ox, oy, th + err, mode))
    t = np.arange(len(rows)) * DT
    mode = np.array([r[6] for r in rows], dtype=object)
    truth = Path2D(*(np.array([r[k] for r in rows]) for k in (0, 1, 2)))
    raw = Path2D(*(np.array([r[k] for r in rows]) for k in (3, 4, 5)))
    return t, mode, truth, raw


def test_where_the_lights_are_lost_the_path_follows_the_odometry():
    # the flat axis leaves out the swing off it in 'homing' and ends further from the truth
    # than a little-drifting odometry (t-junction seed 0's case); the default follows the
    # odometry's heading changes over the lost run that ends the corridor and beats raw on
    # both errors (the flat axis, hold_modes=(), was the default until this round)
    t, mode, truth, raw = _lost_lights_drive(drift_per_m=0.002)
    flat = correct_heading_axes(t, mode, raw, hold_modes=())
    held = correct_heading_axes(t, mode, raw)
    assert flat.final_error(truth) > raw.final_error(truth)
    assert held.final_error(truth) < 0.5 * raw.final_error(truth)
    assert _mean_error(held, truth) < 0.8 * _mean_error(raw, truth)
    assert held.final_error(truth) < 0.5 * flat.final_error(truth)
    assert _mean_error(held, truth) < _mean_error(flat, truth)
    # a corridor driven in 'homing' (no lights), but for a few frames that took
    # something for a light, keeps its axis
    hom = np.array(["homing"] * len(t), dtype=object)
    hom[:10] = "centering"
    assert np.array_equal(correct_heading_axes(t, hom, raw).theta,
                          correct_heading_axes(t, hom, raw, hold_modes=()).theta)


def test_where_the_lights_are_lost_the_odometry_drift_is_taken_out():
    # a steady drift of 0.8 deg/m (unequal wheel radii): over the 4 m lost run the odometry's
    # heading changes carry 3.2 deg of it; the correction on the lit frames shows the drift
    # rate, so the followed heading keeps the first axis's error only (~1 deg: the odometry's
    # window), where the flat axis is the swing less that error (~5 deg) off and the odometry carried
    # from the last lit frame the drift too
    t, mode, truth, raw = _lost_lights_drive(off_deg=6.0, drift_per_m=0.014)
    held = correct_heading_axes(t, mode, raw)
    flat = correct_heading_axes(t, mode, raw, hold_modes=())
    lost = np.flatnonzero(mode == "homing")[1:]
    err = np.degrees(np.abs(held.theta[lost] - truth.theta[lost]))
    assert err.max() < 2.0
    assert np.degrees(np.abs(flat.theta[lost] - truth.theta[lost])).max() > 4.0
    carried = raw.theta[lost] - raw.theta[lost[0] - 1] + held.theta[lost[0] - 1]
    assert np.degrees(np.abs(carried - truth.theta[lost])).max() > err.max() + 2.0

    # what each path adds to its position error over the lost run (m); their final errors
    # say little here: the first axis's error over the 12 m before cancels the flat one's
    def added(p):
        e = np.array([p.x - truth.x, p.y - truth.y])
        return float(np.hypot(*(e[:, lost[-1]] - e[:, lost[0]])))

    assert added(held) < 0.4 * added(flat)


def test_a_departure_within_the_weave_keeps_the_axis():
    # 2 deg off the axis over the lost run, within the centring's weave (4 deg): not told
    # from it, the run keeps the flat axis
    t, mode, truth, raw = _lost_lights_drive(off_deg=2.0, drift_per_m=0.002)
    assert np.array_equal(correct_heading_axes(t, mode, raw).theta,
                          correct_heading_axes(t, mode, raw, hold_modes=()).theta)


def test_lights_lost_inside_a_corridor_keep_its_axis():
    # the navigator loses the lights for 1 m in the middle of a corridor, and the odometry
    # slips by 3 deg there while the robot stays on the line: the lost run does not end the
    # corridor, so the axis holds (the lights come back on the same line)
    t, mode, truth, raw = _lost_lights_drive(off_deg=0.0, drift_per_m=0.0)
    n = len(t)
    mode = np.array(["centering"] * n, dtype=object)
    mid = slice(n // 3, n // 3 + 50)
    mode[mid] = "homing"
    th = raw.theta.copy()
    th[n // 3 + 25:] += math.radians(3.0)  # a slip: the odometry turns, the robot does not
    ds = np.hypot(np.diff(raw.x), np.diff(raw.y))
    mids = 0.5 * (th[:-1] + th[1:])
    ox = np.concatenate(([raw.x[0]], raw.x[0] + np.cumsum(ds * np.cos(mids))))
    oy = np.concatenate(([raw.y[0]], raw.y[0] + np.cumsum(ds * np.sin(mids))))
    slipped = Path2D(ox, oy, th)
    held = correct_heading_axes(t, mode, slipped)
    assert np.array_equal(held.theta, correct_heading_axes(t, mode, slipped, hold_modes=()).theta)
    assert np.degrees(np.abs(held.theta[mid] - truth.theta[mid])).max() < 1.5


def test_compare_prints_the_table_for_sim_run_folders(tmp_path, capsys):
    import csv

    from lowres_nav.mapping.compare import main as compare_main
    from lowres_nav.navigator import FrameRecord

    t, mode, truth, raw = _corridor_drive([(0, 12.0), (90, 8.0)], drift_per_m=0.01)
    run = tmp_path / "runs" / "w-s0"
    run.mkdir(parents=True)
    cols = FrameRecord.fields()
    with open(run / "frames.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i in range(len(t)):
            row = {c: "" for c in cols}
            row.update(index=i, t=t[i], mode=mode[i], omega=0.0, v=0.4)
            w.writerow([row[c] for c in cols])
    with open(run / "trajectory.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("index", "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta"))
        for i in range(len(t)):
            w.writerow((i, t[i], truth.x[i], truth.y[i], truth.theta[i], raw.x[i], raw.y[i],
                        raw.theta[i]))
    assert compare_main([str(tmp_path / "runs")]) == 2  # no summary.json: not a finished run
    capsys.readouterr()
    (run / "summary.json").write_text("{}")
    assert compare_main([str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert "| w | 0 |" in out and "(no frames)" in out
    assert "odometry: beats raw on final and mean error in 1 of 1 runs" in out
    assert "default beats raw on final and mean error in 1 of 1 worlds" in out


def test_per_world_averages_the_seeds_before_comparing_with_raw():
    from lowres_nav.mapping.compare import per_world, world_and_seed

    assert world_and_seed("museum-s2") == ("museum", "2")
    assert world_and_seed("t-junction-s10") == ("t-junction", "10")
    assert world_and_seed("my-run") == ("my-run", "")
    rows = [  # (final, mean) errors in m: a world with one run worse than raw on the final
        {"run": "a-s0", "raw": (0.31, 0.37), "default": (0.36, 0.19)},
        {"run": "a-s1", "raw": (0.95, 0.53), "default": (0.32, 0.23)},
        {"run": "b-s0", "raw": (1.0, 1.0), "default": (1.2, 0.5)},
    ]
    (wa, na, oka, fa, ma), (wb, nb, okb, fb, mb) = per_world(rows)
    assert (wa, na, oka, wb, nb, okb) == ("a", 2, True, "b", 1, False)
    assert fa == pytest.approx(0.34 / 0.63) and ma == pytest.approx(0.21 / 0.45)
    assert fb == pytest.approx(1.2) and mb == pytest.approx(0.5)


def test_true_runs_finds_every_run_of_true_entries():
    from lowres_nav.mapping.odometry import true_runs
    assert true_runs([]) == []
    assert true_runs([False, False]) == []
    assert true_runs([True, True, False, True, False, False, True]) == [(0, 2), (3, 4), (6, 7)]


def test_a_short_swerve_off_the_axis_does_not_send_the_path_to_raw():
    # 20 m along x, exact odometry (the path is only the truth re-laid along the axis); the
    # robot swerves 24 degrees out and back over 1 m at 6 m, which the flat axis erases:
    # the corrected heading is then 24 degrees off the odometry's there, past the bound,
    # but only for a metre; a wrong axis lasts
    from lowres_nav.mapping.odometry import drift_explains

    step = 0.02
    s = np.arange(0.0, 20.0, step)
    th = np.where(np.abs(s - 6.5) < 0.5, math.radians(24.0) * (1.0 - np.abs(s - 6.5) / 0.5), 0.0)
    x = np.concatenate(([0.0], np.cumsum(step * np.cos(th[:-1]))))
    y = np.concatenate(([0.0], np.cumsum(step * np.sin(th[:-1]))))
    raw = Path2D(x, y, th)
    flat = Path2D(x, y, np.zeros_like(th))
    assert drift_explains(flat, raw)
    assert not drift_explains(flat, raw, window_m=0.5)  # the check as it was
    wrong = Path2D(x, y, np.where(s > 6.0, math.radians(24.0), 0.0))  # an axis off for 14 m
    assert not drift_explains(wrong, raw)


def _noisy_view(truth, axis_rad, flip_deg, rng, bias_from=None, bias_deg=0.0):
    """A seen misalignment (robot heading minus axis, rad) that flips between +-flip_deg
    about the truth frame to frame (two rows of lights, the centroid jumping between
    them); from frame ``bias_from`` on, ``bias_deg`` more of the flips go one way."""
    true_mis = np.array([math.remainder(th - axis_rad, 2 * math.pi) for th in truth.theta])
    flips = np.where(rng.random(len(true_mis)) < 0.5, 1.0, -1.0) * math.radians(flip_deg)
    seen = true_mis + flips
    if bias_from is not None:
        seen[bias_from:] += math.radians(bias_deg)
    return seen


def test_a_noisy_but_steady_view_still_gives_the_first_axis():
    # the held-out court's case: the first metre's seen misalignment scatters +-5 degrees
    # (fails the agreement gate), but its centre sits on the truth; the odometry's own
    # first axis holds its drift (0.01 rad/m) over the 3 m window and the robot's weave.
    # A view this noisy is not followed (following it frame by frame bends the path more)
    t, mode, truth, raw = _corridor_drive([(180, 20.0)], drift_per_m=0.01, wiggle=0.02)
    for seed in (3, 4, 5):
        seen = _noisy_view(truth, math.pi, 5.0, np.random.default_rng(seed))
        off = correct_heading_axes(t, mode, raw, view_heading=seen, steady_view_m=0.0)
        assert off.source == "odometry"
        steady = correct_heading_axes(t, mode, raw, view_heading=seen)
        assert steady.source == "seen"
        assert steady.final_error(truth) < 0.8 * off.final_error(truth)


def test_a_view_that_drifts_from_part_to_part_gives_no_steady_axis():
    # the same scatter, but from the second metre on the view follows something 6 degrees
    # off (the lights of another corridor): the thirds' medians disagree, no seen axis
    t, mode, truth, raw = _corridor_drive([(180, 20.0)], drift_per_m=0.01, wiggle=0.02)
    seen = _noisy_view(truth, math.pi, 5.0, np.random.default_rng(3), bias_from=50,
                       bias_deg=6.0)
    p = correct_heading_axes(t, mode, raw, view_heading=seen, drift_check=False,
                             follow_noise_rad=0.0)
    assert p.source == "odometry"


def test_a_view_too_noisy_to_follow_is_not_followed():
    # a clean first metre gives the first axis; on the rest of the corridor the view
    # scatters +-6 degrees and leans 1.5 degrees one way: followed, it bends the path
    t, mode, truth, raw = _corridor_drive([(0, 25.0)], drift_per_m=0.01, wiggle=0.01)
    rng = np.random.default_rng(5)
    seen = _noisy_view(truth, 0.0, 0.0, rng)
    noisy = _noisy_view(truth, 0.0, 6.0, rng, bias_from=0, bias_deg=1.5)
    seen[100:] = noisy[100:]
    followed = correct_heading_axes(t, mode, raw, view_heading=seen, follow_noise_rad=0.0)
    gated = correct_heading_axes(t, mode, raw, view_heading=seen)
    assert followed.source == gated.source == "seen"
    assert gated.final_error(truth) < 0.5 * followed.final_error(truth)
