"""ODrive and twist CAN bases against the emulator on python-can's in-process virtual bus."""

from __future__ import annotations

import functools
import math

import can
import pytest

from .fb_helpers import ODRIVE_DBC_056, BusTap, FlakyBus, shared_dbc_or_skip, wait_for
from firmware_bridge import BaseError, open_base
from firmware_bridge import odrive as od
from firmware_bridge import twist as tw
from firmware_bridge.canbus import OdriveCanBase, TwistCanBase
from firmware_bridge.emulator import Emulator
from firmware_bridge.kinematics import DriveConfig

cantools = pytest.importorskip("cantools")


@functools.cache
def odrive_db():
    return cantools.database.load_file(str(shared_dbc_or_skip(ODRIVE_DBC_056)))


def decode(msg):
    """(node, message name without the AxisN_ prefix, signals) via the shared DBC."""
    node, cmd = od.split_id(msg.arbitration_id)
    m = odrive_db().get_message_by_frame_id(cmd if node > 7 else msg.arbitration_id)
    sig = m.decode(bytes(msg.data), decode_choices=False) if m.length and len(msg.data) else {}
    return node, m.name.split("_", 1)[1], sig


class Rig:
    """An emulator on its own bus object, a tap, and the channel name for the base."""

    def __init__(self, name, protocol="odrive", start=True, **emu_kw):
        self.channel = name
        self.fw_bus = can.Bus(interface="virtual", channel=name)
        self.tap = BusTap(name)
        self.emu = Emulator(self.fw_bus, protocol, **emu_kw)
        if start:
            self.emu.start()

    def host_frames(self, protocol="odrive"):
        if protocol == "odrive":
            return [m for m in self.tap.frames
                    if od.split_id(m.arbitration_id)[1] not in (od.Cmd.HEARTBEAT,
                                                               od.Cmd.GET_ENCODER_ESTIMATES)]
        return [m for m in self.tap.frames if m.arbitration_id == tw.COMMAND_ID]

    def close(self):
        self.emu.stop()
        self.tap.close()
        self.fw_bus.shutdown()


@pytest.fixture
def rig(request):
    rigs = []

    def make(**kw):
        r = Rig(f"fb-{request.node.name}-{len(rigs)}", **kw)
        rigs.append(r)
        return r

    yield make
    for r in rigs:
        r.close()


def test_odrive_startup_commands_and_shutdown_decode_with_the_dbc(rig):
    drive = DriveConfig(wheel_radius_m=0.1, gear_ratio=2.0, left_sign=-1)
    r2 = rig(left=3, right=12, drive=drive)  # node 12 > 7: decoded as Axis0 in the DBC
    with open_base(f"can:virtual:{r2.channel}?protocol=odrive&left=3&right=12", drive) as base:
        assert wait_for(lambda: base.ready), base.fault
        assert base.healthy()
        sent = base.send(0.3, 0.5)
        assert sent.v == 0.3 and sent.omega == 0.5
        assert wait_for(lambda: sum(1 for m in r2.host_frames()
                                    if decode(m)[1] == "Set_Input_Vel") >= 4)
    assert base.closed
    base.close()  # idempotent
    with pytest.raises(BaseError, match="closed"):
        base.send(0.1, 0.0)
    assert wait_for(lambda: len([m for m in r2.host_frames() if decode(m)[1] == "Set_Axis_State"])
                    >= 4)
    frames = [decode(m) for m in r2.host_frames()]
    for node in (3, 12):
        mine = [(name, sig) for n, name, sig in frames if n == node]
        names = [name for name, _ in mine]
        # startup: clear errors, zero velocity, velocity mode, closed loop -- before any motion
        assert names[:4] == ["Clear_Errors", "Set_Input_Vel", "Set_Controller_Mode", "Set_Axis_State"]
        assert mine[1][1] == {"Input_Vel": 0.0, "Input_Torque_FF": 0.0}
        assert mine[2][1] == {"Control_Mode": 2, "Input_Mode": 2}
        assert mine[3][1] == {"Axis_Requested_State": 8}
        # shutdown: zero velocity, then IDLE, last
        assert names[-1] == "Set_Axis_State" and mine[-1][1] == {"Axis_Requested_State": 1}
        assert mine[-2][0] == "Set_Input_Vel" and mine[-2][1]["Input_Vel"] == 0.0
    # the command in turns/s: v_l = 0.3 - 0.5 * 0.2 = 0.2 m/s, v_r = 0.4 m/s; 2 motor turns per
    # wheel turn of 2*pi*0.1 m; the left motor is mounted mirrored
    vel = {n: sig["Input_Vel"] for n, name, sig in frames if name == "Set_Input_Vel"
           and sig["Input_Vel"] != 0.0}
    assert vel[3] == pytest.approx(-0.2 * 2.0 / (2 * math.pi * 0.1), rel=1e-6)
    assert vel[12] == pytest.approx(0.4 * 2.0 / (2 * math.pi * 0.1), rel=1e-6)


def test_odrive_odometry_follows_the_emulated_robot(rig):
    r = rig()
    with open_base(f"can:virtual:{r.channel}?protocol=odrive") as base:
        assert wait_for(lambda: base.ready), base.fault
        assert wait_for(lambda: base.odometry() is not None)
        for _ in range(40):
            base.send(0.4, 0.6)
            wait_for(lambda: False, timeout=0.02)
        x, y, theta = r.emu.pose
        assert wait_for(lambda: math.hypot(base.odometry().x - r.emu.pose[0],
                                           base.odometry().y - r.emu.pose[1]) < 0.02)
        odo = base.odometry()
        assert x > 0.1 and y > 0.0 and theta > 0.1  # a left arc (REP 103)
        assert odo.theta == pytest.approx(r.emu.pose[2], abs=0.02)
        assert odo.v_right > odo.v_left > 0


def test_odrive_repeats_closed_loop_request_for_a_late_firmware(rig):
    r = rig(start=False)
    base = open_base(f"can:virtual:{r.channel}?protocol=odrive&timeout=2")
    try:
        r.emu.tick()  # the firmware missed the startup frames
        r.emu.stats.by_command.clear()
        r.emu.start()
        assert wait_for(lambda: base.ready), base.fault
        assert r.emu.stats.by_command.get("SET_AXIS_STATE", 0) >= 2
    finally:
        base.close()


def test_odrive_heartbeat_loss_is_a_fault(rig):
    r = rig()
    with open_base(f"can:virtual:{r.channel}?protocol=odrive&timeout=0.2") as base:
        assert wait_for(lambda: base.ready), base.fault
        assert base.healthy()
        r.emu.stop()  # the firmware goes silent
        assert wait_for(lambda: not base.healthy())
        assert base.fault.startswith("no heartbeat from ODrive node 0 (left wheel) for")


def test_odrive_firmware_watchdog_error_is_a_fault(rig):
    r = rig(watchdog_timeout=0.15)
    with open_base(f"can:virtual:{r.channel}?protocol=odrive") as base:
        assert wait_for(lambda: base.ready), base.fault
        base.send(0.2, 0.0)
        # no more commands: the emulated ODrive's watchdog expires
        assert wait_for(lambda: base.fault is not None and "WATCHDOG" in base.fault)
        assert "reports axis error 0x800 WATCHDOG_TIMER_EXPIRED" in base.fault
        assert r.emu.stats.watchdog_trips == 2


def test_send_failure_raises_base_error_naming_the_bus(rig):
    r = rig()
    flaky = FlakyBus(r.channel, channel_info="flaky")
    base = OdriveCanBase(flaky)
    try:
        assert wait_for(lambda: base.ready), base.fault
        flaky.fail = True
        with pytest.raises(BaseError, match="CAN send failed on flaky: CanOperationError: "
                                            "Transmit buffer full"):
            base.send(0.2, 0.0)
        assert base.tx_errors == 1
        flaky.fail = False
    finally:
        base.close()
        flaky.shutdown()  # a bus handed in is not ours to shut down


def test_twist_base_sequence_stop_and_odometry(rig):
    r = rig(protocol="twist")
    with open_base(f"can:virtual:{r.channel}?protocol=twist&lease=0.4") as base:
        assert isinstance(base, TwistCanBase)
        assert wait_for(lambda: base.odometry() is not None and base.healthy())
        for _ in range(25):
            base.send(0.3, -0.4)
            wait_for(lambda: False, timeout=0.02)
        base.stop()
        assert wait_for(lambda: r.emu.wheel_speeds() == (0.0, 0.0))
        odo = wait_for(lambda: (o := base.odometry()) and abs(o.x - r.emu.pose[0]) < 0.002 and o)
        assert odo and odo.x > 0.05 and odo.theta < 0  # a right turn
    cmds = [tw.decode_command(m.data) for m in r.host_frames("twist")]
    seqs = [c.sequence for c in cmds]
    assert seqs == [(seqs[0] + i) % 256 for i in range(len(seqs))]  # +1 per frame
    assert cmds[0].stop  # a stop goes out on open
    assert cmds[-1].stop and cmds[-1].v == 0.0 and cmds[-1].omega == 0.0  # and on close
    moving = [c for c in cmds if not c.stop]
    assert moving and all(c.v == 0.3 and c.omega == -0.4 and c.lease == 0.4 for c in moving)


def test_twist_link_loss(rig):
    r = rig(protocol="twist")
    with open_base(f"can:virtual:{r.channel}?protocol=twist&timeout=0.2") as base:
        assert wait_for(base.healthy)
        r.emu.stop()
        assert wait_for(lambda: not base.healthy())
        assert base.fault.startswith("no Twist_Status frame from the base for")


def test_unopenable_interface_is_a_base_error():
    with pytest.raises(BaseError, match="cannot open CAN bus nosuchiface:x"):
        open_base("can:nosuchiface:x")
