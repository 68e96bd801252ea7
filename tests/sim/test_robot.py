"""Differential-drive kinematics, odometry drift and slip, collisions, SimBase."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_bridge.base import Base, BaseError
from firmware_bridge.kinematics import DriveConfig
from lowres_nav.sim.base import SimBase
from lowres_nav.sim.robot import DiffDriveRobot
from lowres_nav.sim.world import OdometryErrors, load_world

DT = 1.0 / 30.0


def _drive(robot: DiffDriveRobot, v: float, omega: float, seconds: float) -> None:
    robot.command(v, omega)
    for _ in range(int(round(seconds / DT))):
        robot.step(DT)


def test_acceleration_is_limited_at_the_wheels():
    drive = DriveConfig(max_accel=0.5)
    r = DiffDriveRobot(drive, (0.0, 0.0, 0.0))
    r.command(0.4, 0.0)
    r.step(0.2)
    assert r.measured_wheel_speeds == pytest.approx((0.1, 0.1))
    r.step(1.0)
    assert r.measured_wheel_speeds == pytest.approx((0.4, 0.4))
    # distance during the ramp: 0.4^2 / (2 * 0.5) = 0.16 m, then 0.4 m/s
    r2 = DiffDriveRobot(drive, (0.0, 0.0, 0.0))
    _drive(r2, 0.4, 0.0, 3.0)
    assert r2.true_pose.x == pytest.approx(0.16 + 0.4 * (3.0 - 0.8), abs=2e-3)


def test_perfect_odometry_follows_the_truth_on_an_arc():
    r = DiffDriveRobot(DriveConfig(max_accel=100.0), (1.0, 2.0, 0.5))
    _drive(r, 0.3, 0.4, 5.0)  # a left arc of radius 0.75 m
    t, o = r.true_pose, r.odom_pose
    assert (t.x, t.y, t.theta) == pytest.approx((o.x, o.y, o.theta), abs=1e-9)
    assert t.theta == pytest.approx(0.5 + 0.4 * 5.0, abs=1e-3)  # REP 103: omega > 0 is CCW
    # on the circle of radius v / omega around the centre left of the start pose
    cx, cy = 1.0 - 0.75 * math.sin(0.5), 2.0 + 0.75 * math.cos(0.5)
    assert math.hypot(t.x - cx, t.y - cy) == pytest.approx(0.75, abs=2e-3)


@pytest.mark.parametrize("error", [0.01, -0.02])
def test_a_known_wheel_radius_error_gives_the_expected_distance_drift(error):
    errs = OdometryErrors(wheel_radius_error_left=error, wheel_radius_error_right=error)
    r = DiffDriveRobot(DriveConfig(max_accel=100.0), (0.0, 0.0, 0.0), errs)
    _drive(r, 0.5, 0.0, 20.0)
    odo, true = r.odom_pose.x, r.true_pose.x
    assert odo == pytest.approx(10.0, rel=1e-3)
    assert true == pytest.approx(odo * (1.0 + error), rel=1e-9)
    assert r.true_pose.y == pytest.approx(0.0, abs=1e-9)


def test_unequal_wheel_radii_give_the_expected_heading_drift():
    el, er = -0.003, 0.004
    errs = OdometryErrors(wheel_radius_error_left=el, wheel_radius_error_right=er)
    drive = DriveConfig(max_accel=100.0)
    r = DiffDriveRobot(drive, (0.0, 0.0, 0.0), errs)
    _drive(r, 0.5, 0.0, 20.0)
    assert r.odom_pose.theta == pytest.approx(0.0, abs=1e-12)
    # true yaw rate v (er - el) / b for v = 0.5 m/s over 20 s
    assert r.true_pose.theta == pytest.approx(0.5 * (er - el) / drive.wheel_base_m * 20.0,
                                              rel=1e-3)


def test_track_error_scales_rotation_in_place():
    errs = OdometryErrors(track_error=0.05)
    r = DiffDriveRobot(DriveConfig(max_accel=100.0), (0.0, 0.0, 0.0), errs)
    _drive(r, 0.0, 0.5, 2.0)
    assert r.odom_pose.theta == pytest.approx(1.0, rel=1e-3)
    assert r.true_pose.theta == pytest.approx(r.odom_pose.theta / 1.05, rel=1e-9)
    assert r.true_pose.x == pytest.approx(0.0, abs=1e-12)


def test_slip_makes_odometry_drift_randomly_but_reproducibly():
    errs = OdometryErrors(slip_std=0.05, slip_tau_s=0.5)

    def final(seed):
        r = DiffDriveRobot(DriveConfig(), (0.0, 0.0, 0.0), errs, np.random.default_rng(seed))
        _drive(r, 0.4, 0.0, 20.0)
        return r

    a, b, c = final(1), final(1), final(2)
    assert (a.true_pose.x, a.true_pose.y) == (b.true_pose.x, b.true_pose.y)
    assert (a.true_pose.x, a.true_pose.y) != (c.true_pose.x, c.true_pose.y)
    assert a.odom_pose.y == pytest.approx(0.0, abs=1e-12)  # the encoders see no slip
    err = math.hypot(a.true_pose.x - a.odom_pose.x, a.true_pose.y - a.odom_pose.y)
    assert 0.0 < err < 0.1 * a.odom_pose.x


def test_per_seed_radius_spread():
    errs = OdometryErrors(wheel_radius_spread=0.01)
    r1 = DiffDriveRobot(DriveConfig(), (0, 0, 0), errs, np.random.default_rng(1))
    r2 = DiffDriveRobot(DriveConfig(), (0, 0, 0), errs, np.random.default_rng(2))
    assert r1.radius_error_left != r2.radius_error_left
    assert abs(r1.radius_error_left) < 0.05


def test_driving_into_a_wall_is_a_collision_at_the_robot_radius():
    w = load_world("straight")  # walls at y = +-1
    r = DiffDriveRobot(DriveConfig(max_accel=100.0), (5.0, 0.0, math.pi / 2), radius_m=0.2,
                       world=w)
    _drive(r, 0.3, 0.0, 2.0)
    assert not r.collided  # 0.6 m travelled, 0.2 m clearance left
    _drive(r, 0.3, 0.0, 2.0)
    assert r.collided
    assert r.collision_pose.y == pytest.approx(0.8, abs=0.011)  # stopped within one frame
    assert r.collision_t == pytest.approx(2.0 + 0.2 / 0.3, abs=DT + 1e-9)


def test_simbase_is_a_base_with_drifting_odometry_and_a_sim_clock():
    w = load_world("straight")
    errs = OdometryErrors(wheel_radius_error_left=0.02, wheel_radius_error_right=0.02)
    robot = DiffDriveRobot(DriveConfig(), (1.0, 0.0, 0.0), errs, world=w)
    base = SimBase(robot)
    assert isinstance(base, Base) and base.scheme == "sim"
    cmd = base.send(5.0, 0.0)  # clamped by the Base safety layer
    assert cmd.v == pytest.approx(base.drive.max_v) and base.safety.clamped == 1
    nan = base.send(math.nan, 0.0)
    assert (nan.v, nan.omega) == (0.0, 0.0)
    base.send(0.4, 0.0)
    for _ in range(150):
        base.advance(DT)
    odo = base.odometry()
    assert odo.t == pytest.approx(5.0)
    assert odo.v_left == pytest.approx(0.4) and odo.v_right == pytest.approx(0.4)
    # truth travelled 2 % farther than the odometry thinks
    assert robot.true_pose.x - 1.0 == pytest.approx(1.02 * (odo.x - 1.0), rel=1e-6)
    assert base.healthy()
    base.close()
    base.close()  # idempotent
    assert robot.target == (0.0, 0.0)  # close sent a stop
    assert not base.healthy()
    with pytest.raises(BaseError):
        base.advance(DT)
    with pytest.raises(BaseError):
        base.send(0.1, 0.0)
