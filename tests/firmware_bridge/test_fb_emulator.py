"""The firmware emulator, stepped by hand with a fake clock (no threads, no sleeps)."""

from __future__ import annotations

import math

import can
import pytest

from .fb_helpers import FakeClock
from firmware_bridge import odrive as od
from firmware_bridge import twist as tw
from firmware_bridge.emulator import Emulator, _next_deadline
from firmware_bridge.kinematics import DriveConfig


@pytest.fixture
def buses(request):
    name = f"emu-{request.node.name}"
    host = can.Bus(interface="virtual", channel=name)
    firmware = can.Bus(interface="virtual", channel=name)
    yield host, firmware
    host.shutdown()
    firmware.shutdown()


def frame(node, cmd, data=b"", remote=False):
    return can.Message(arbitration_id=od.arbitration_id(node, cmd), data=None if remote else data,
                       is_extended_id=False, is_remote_frame=remote, dlc=8 if remote else len(data))


def drain(bus):
    out = []
    while (msg := bus.recv(0)) is not None:
        out.append(msg)
    return out


def engage(emu, clock, nodes=(0, 1)):
    for n in nodes:
        emu.handle(frame(n, od.Cmd.SET_CONTROLLER_MODE, od.encode_set_controller_mode(2, 2)), clock())
        emu.handle(frame(n, od.Cmd.SET_AXIS_STATE, od.encode_set_axis_state(8)), clock())


def run_for(emu, clock, seconds, dt=0.01, feed=None):
    for _ in range(int(round(seconds / dt))):
        clock.advance(dt)
        if feed:
            feed()
        emu.tick(clock())


def test_odrive_velocity_ramps_at_the_acceleration_limit(buses):
    host, fw = buses
    clock = FakeClock()
    drive = DriveConfig(max_accel=0.5)
    emu = Emulator(fw, "odrive", drive=drive, clock=clock, watchdog_timeout=0)
    engage(emu, clock)
    turns = drive.motor_turns_per_s(0.4)
    for n in (0, 1):
        emu.handle(frame(n, od.Cmd.SET_INPUT_VEL, od.encode_set_input_vel(turns)), clock())
    run_for(emu, clock, 0.4)
    vl, vr = emu.wheel_speeds()
    assert vl == pytest.approx(0.2, abs=1e-6) and vr == pytest.approx(0.2, abs=1e-6)  # 0.5 m/s^2 * 0.4 s
    run_for(emu, clock, 1.0)
    assert emu.wheel_speeds() == pytest.approx((0.4, 0.4))
    x, y, theta = emu.pose
    # 0.8 s ramp to 0.4 m/s covers 0.16 m, then 0.6 s at 0.4 m/s covers 0.24 m
    assert x == pytest.approx(0.40, abs=1e-3) and y == pytest.approx(0.0) and theta == 0.0


def test_odrive_needs_velocity_mode_and_closed_loop(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "odrive", clock=clock, watchdog_timeout=0)
    for n in (0, 1):
        emu.handle(frame(n, od.Cmd.SET_INPUT_VEL, od.encode_set_input_vel(1.0)), clock())
    run_for(emu, clock, 0.5)
    assert emu.pose == (0.0, 0.0, 0.0)  # IDLE: wheels do not turn
    for n in (0, 1):
        emu.handle(frame(n, od.Cmd.SET_AXIS_STATE, od.encode_set_axis_state(8)), clock())
    run_for(emu, clock, 0.5)
    assert emu.pose == (0.0, 0.0, 0.0)  # closed loop but still position control
    engage(emu, clock)
    run_for(emu, clock, 0.5)
    assert emu.pose[0] > 0.05


def test_odrive_signs_turn_left_and_reverse(buses):
    host, fw = buses
    clock = FakeClock()
    drive = DriveConfig(left_sign=-1, right_sign=1)  # left motor mounted mirrored
    emu = Emulator(fw, "odrive", drive=drive, clock=clock, watchdog_timeout=0)
    engage(emu, clock)
    vl, vr = drive.wheel_speeds(0.0, 1.0)  # pure left turn
    emu.handle(frame(0, od.Cmd.SET_INPUT_VEL, od.encode_set_input_vel(drive.motor_turns_per_s(vl, -1))), clock())
    emu.handle(frame(1, od.Cmd.SET_INPUT_VEL, od.encode_set_input_vel(drive.motor_turns_per_s(vr, 1))), clock())
    run_for(emu, clock, 1.0)
    x, y, theta = emu.pose
    assert theta > 0.5 and abs(x) < 1e-9  # counter-clockwise, on the spot


def test_odrive_watchdog_sets_0x800_and_drops_to_idle(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "odrive", clock=clock, watchdog_timeout=0.3)
    engage(emu, clock)
    vel = od.encode_set_input_vel(2.0)

    def feed():
        for n in (0, 1):
            emu.handle(frame(n, od.Cmd.SET_INPUT_VEL, vel), clock())

    run_for(emu, clock, 1.0, feed=feed)  # fed every 10 ms: no trip
    assert emu.stats.watchdog_trips == 0
    moving = emu.wheel_speeds()[0]
    assert moving > 0.5
    drain(host)
    run_for(emu, clock, 0.5)  # commands stop arriving
    assert emu.stats.watchdog_trips == 2  # both axes
    for axis in emu.axes.values():
        assert axis.error & od.AxisError.WATCHDOG_TIMER_EXPIRED
        assert axis.state == od.AxisState.IDLE
    run_for(emu, clock, 2.0)
    assert emu.wheel_speeds() == (0.0, 0.0)  # the wheels stopped by themselves
    beats = [od.decode_heartbeat(m.data) for m in drain(host)
             if m.arbitration_id & 0x1F == od.Cmd.HEARTBEAT]
    assert beats and beats[-1].axis_error == 0x800 and beats[-1].axis_state == 1
    # closed loop is refused until Clear_Errors
    engage(emu, clock)
    assert emu.axes[0].state == od.AxisState.IDLE
    for n in (0, 1):
        emu.handle(frame(n, od.Cmd.CLEAR_ERRORS), clock())
    engage(emu, clock)
    assert all(a.state == od.AxisState.CLOSED_LOOP_CONTROL and a.error == 0
               for a in emu.axes.values())


def test_odrive_periodic_frames_and_rtr(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "odrive", clock=clock, left=4, right=9, watchdog_timeout=0)
    emu.tick(clock())
    run_for(emu, clock, 1.045, dt=0.005)  # mid-way between deadlines: no rounding ties
    frames = drain(host)
    ids = [m.arbitration_id for m in frames]
    hb = {n: ids.count(od.arbitration_id(n, od.Cmd.HEARTBEAT)) for n in (4, 9)}
    enc = {n: ids.count(od.arbitration_id(n, od.Cmd.GET_ENCODER_ESTIMATES)) for n in (4, 9)}
    assert hb == {4: 11, 9: 11}  # t = 0, 0.1, ..., 1.0
    assert enc == {4: 105, 9: 105}  # every 10 ms: t = 0, 0.01, ..., 1.04
    emu.handle(frame(9, od.Cmd.GET_ENCODER_ESTIMATES, remote=True), clock())
    reply = drain(host)
    assert [m.arbitration_id for m in reply] == [od.arbitration_id(9, od.Cmd.GET_ENCODER_ESTIMATES)]
    assert od.decode_encoder_estimates(reply[0].data) == (0.0, 0.0)


def test_odrive_estop(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "odrive", clock=clock, watchdog_timeout=0)
    engage(emu, clock)
    emu.handle(frame(1, od.Cmd.ESTOP), clock())
    assert emu.axes[1].error & od.AxisError.ESTOP_REQUESTED
    assert emu.axes[1].state == od.AxisState.IDLE
    assert emu.axes[0].state == od.AxisState.CLOSED_LOOP_CONTROL


def test_twist_lease_stops_the_wheels(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "twist", clock=clock)
    msg = can.Message(arbitration_id=tw.COMMAND_ID, is_extended_id=False,
                      data=tw.encode_command(tw.TwistCommand(0.3, 0.0, 1, lease=0.2)))
    emu.handle(msg, clock())
    run_for(emu, clock, 0.15)
    assert emu.wheel_speeds()[0] > 0.1 and not emu.twist_watchdog
    run_for(emu, clock, 1.0)
    assert emu.wheel_speeds() == (0.0, 0.0) and emu.twist_watchdog
    statuses = [tw.decode_status(m.data) for m in drain(host) if m.arbitration_id == tw.STATUS_ID]
    assert statuses[-1].watchdog and statuses[-1].cmd_sequence == 1
    counters = [s.counter for s in statuses]
    assert counters == sorted(counters) and len(set(counters)) == len(counters)


def test_twist_turn_left_reports_positive_theta(buses):
    host, fw = buses
    clock = FakeClock()
    emu = Emulator(fw, "twist", clock=clock, watchdog_timeout=0)
    emu.handle(can.Message(arbitration_id=tw.COMMAND_ID, is_extended_id=False,
                           data=tw.encode_command(tw.TwistCommand(0.2, 0.5, 1))), clock())
    run_for(emu, clock, 2.0)
    poses = [tw.decode_odometry(m.data) for m in drain(host) if m.arbitration_id == tw.ODOMETRY_ID]
    assert poses[-1].theta > 0.5 and poses[-1].y > 0.05 and poses[-1].x > 0.2
    assert poses[-1].theta == pytest.approx(emu.theta, abs=2e-3)  # 10 ms stale at most


def test_next_deadline_never_accumulates_lateness():
    assert _next_deadline(1.0, 0.1, 1.05) == pytest.approx(1.1)
    # 0.35 s late: the missed slots are skipped, the grid is kept
    assert _next_deadline(1.0, 0.1, 1.45) == pytest.approx(1.5)
    assert math.isclose(_next_deadline(0.0, 0.01, 0.0), 0.01)


def test_bad_protocol_is_rejected(buses):
    with pytest.raises(ValueError, match="valid: odrive, twist"):
        Emulator(buses[1], "canopen")
