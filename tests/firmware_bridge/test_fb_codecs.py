"""ODrive CAN Simple and twist codecs: bytes, ranges, and decoding with cantools."""

from __future__ import annotations

import functools
import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from .fb_helpers import ODRIVE_DBC_056, ODRIVE_DBC_0610, shared_dbc_or_skip
from firmware_bridge import odrive as od
from firmware_bridge import twist as tw

cantools = pytest.importorskip("cantools")


# -- ODrive: ids and bytes --------------------------------------------------------

def test_arbitration_id_layout():
    assert od.arbitration_id(0, od.Cmd.SET_INPUT_VEL) == 0x00D
    assert od.arbitration_id(1, od.Cmd.SET_INPUT_VEL) == 0x02D
    assert od.arbitration_id(63, od.Cmd.CLEAR_ERRORS) == 63 << 5 | 0x18
    assert od.split_id(0x2D) == (1, 0x0D)
    for node in (0, 5, 63):
        for cmd in od.Cmd:
            assert od.split_id(od.arbitration_id(node, cmd)) == (node, cmd)


@pytest.mark.parametrize("node,cmd,needle", [(64, 1, "node_id"), (-1, 1, "node_id"),
                                             (0, 32, "cmd_id"), (1.5, 1, "node_id")])
def test_arbitration_id_range_errors_name_the_field(node, cmd, needle):
    with pytest.raises(od.CodecError, match=needle):
        od.arbitration_id(node, cmd)


def test_set_input_vel_bytes_match_the_protocol_notes():
    # the example checked in shared/protocols/README.md
    assert od.encode_set_input_vel(-2.5, 0.25) == bytes.fromhex("000020c00000803e")
    assert od.decode_set_input_vel(bytes.fromhex("000020c00000803e")) == (-2.5, 0.25)


def test_fixed_payloads():
    assert od.encode_set_axis_state(od.AxisState.CLOSED_LOOP_CONTROL) == bytes([8, 0, 0, 0, 0, 0, 0, 0])
    assert od.encode_set_axis_state(od.AxisState.IDLE)[:4] == struct.pack("<I", 1)
    assert od.encode_set_controller_mode(2, 2) == struct.pack("<ii", 2, 2)
    assert od.encode_clear_errors() == b"" and od.encode_estop() == b""
    assert od.decode_set_controller_mode(od.encode_set_controller_mode(2, 1)) == (2, 1)
    assert od.decode_set_axis_state(od.encode_set_axis_state(8)) == 8


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e39, "fast"])
def test_input_vel_rejects_non_float32_values(value):
    with pytest.raises(od.CodecError, match="Input_Vel"):
        od.encode_set_input_vel(value)


def test_input_vel_caller_limit_is_named_in_the_error():
    with pytest.raises(od.CodecError, match=r"Input_Vel: value 12 exceeds limit \+-10"):
        od.encode_set_input_vel(12.0, max_vel=10.0)
    od.encode_set_input_vel(-10.0, max_vel=10.0)  # at the limit is fine


def test_heartbeat_round_trip_and_short_frames():
    hb = od.Heartbeat(0x800, od.AxisState.IDLE, motor_error_flag=True, trajectory_done=True)
    assert od.decode_heartbeat(od.encode_heartbeat(hb)) == hb
    assert od.decode_heartbeat(bytes([1, 0, 0, 0, 8])) == od.Heartbeat(1, 8)
    with pytest.raises(od.CodecError, match="Heartbeat: frame has 3 bytes"):
        od.decode_heartbeat(b"\x00\x00\x00")
    with pytest.raises(od.CodecError, match="Axis_State"):
        od.encode_heartbeat(od.Heartbeat(0, 256))


def test_encoder_estimates_round_trip():
    data = od.encode_encoder_estimates(12.5, -3.25)
    assert data == struct.pack("<ff", 12.5, -3.25)
    assert od.decode_encoder_estimates(data) == (12.5, -3.25)
    with pytest.raises(od.CodecError, match="Get_Encoder_Estimates"):
        od.decode_encoder_estimates(b"\x00" * 4)


def test_describe_axis_error():
    assert od.describe_axis_error(0x800) == "0x800 WATCHDOG_TIMER_EXPIRED"
    assert "ESTOP_REQUESTED" in od.describe_axis_error(0x4800)
    assert "unknown bits 0x2" in od.describe_axis_error(0x2)


# -- ODrive: decoded by the shared DBC ---------------------------------------------

@functools.cache
def _odrive_db(path=ODRIVE_DBC_056):
    return cantools.database.load_file(str(shared_dbc_or_skip(path)))


def _decode_odrive(db, arb_id: int, data: bytes) -> tuple[str, dict]:
    node, cmd = od.split_id(arb_id)
    msg = db.get_message_by_frame_id(cmd if node > 7 else arb_id)
    return msg.name.split("_", 1)[1], msg.decode(data, decode_choices=False) if msg.length else {}


@pytest.mark.parametrize("node", [0, 1, 3, 7, 12, 63])
def test_host_frames_decode_with_the_odrive_056_dbc(node):
    db = _odrive_db()
    name, sig = _decode_odrive(db, od.arbitration_id(node, od.Cmd.SET_INPUT_VEL),
                               od.encode_set_input_vel(-4.75, 0.5))
    assert name == "Set_Input_Vel"
    assert sig == {"Input_Vel": -4.75, "Input_Torque_FF": 0.5}
    name, sig = _decode_odrive(db, od.arbitration_id(node, od.Cmd.SET_AXIS_STATE),
                               od.encode_set_axis_state(od.AxisState.CLOSED_LOOP_CONTROL))
    assert name == "Set_Axis_State"
    assert sig == {"Axis_Requested_State": 8}
    name, sig = _decode_odrive(db, od.arbitration_id(node, od.Cmd.SET_CONTROLLER_MODE),
                               od.encode_set_controller_mode(2, 2))
    assert name == "Set_Controller_Mode"
    assert sig == {"Control_Mode": 2, "Input_Mode": 2}  # VELOCITY_CONTROL, VEL_RAMP
    name, _ = _decode_odrive(db, od.arbitration_id(node, od.Cmd.CLEAR_ERRORS), b"")
    assert name == "Clear_Errors"


def test_axis_frames_decode_with_both_dbcs():
    for path in (ODRIVE_DBC_056, ODRIVE_DBC_0610):
        db = _odrive_db(path)
        _, sig = _decode_odrive(db, od.arbitration_id(1, od.Cmd.HEARTBEAT),
                                od.encode_heartbeat(od.Heartbeat(0x800, 1)))
        assert sig["Axis_Error"] == 0x800 and sig["Axis_State"] == 1
        _, sig = _decode_odrive(db, od.arbitration_id(1, od.Cmd.GET_ENCODER_ESTIMATES),
                                od.encode_encoder_estimates(1.5, -0.25))
        assert sig == {"Pos_Estimate": 1.5, "Vel_Estimate": -0.25}


# -- twist ----------------------------------------------------------------------------

@functools.cache
def _twist_db():
    assert tw.DBC_PATH.is_file(), "twist.dbc must ship inside firmware_bridge/"
    return cantools.database.load_file(str(tw.DBC_PATH))


def test_twist_command_bytes():
    data = tw.encode_command(tw.TwistCommand(0.5, -0.25, 7, False, 0.3))
    assert data == struct.pack("<hhBBBB", 500, -250, 7, 0, 30, 0)
    stop = tw.encode_command(tw.TwistCommand(0.5, 0.5, 8, True))
    assert struct.unpack("<hhBB", stop[:6]) == (0, 0, 8, 1)  # a stop carries zero velocity


def test_twist_dbc_matches_the_codec():
    db = _twist_db()
    assert {m.frame_id for m in db.messages} == {tw.COMMAND_ID, tw.ODOMETRY_ID, tw.STATUS_ID}
    cmd = tw.TwistCommand(-0.523, 1.25, 200, False, 0.5)
    assert db.decode_message(tw.COMMAND_ID, tw.encode_command(cmd)) == pytest.approx(
        {"Linear_X": -0.523, "Angular_Z": 1.25, "Sequence": 200, "Stop": 0, "Lease": 0.5})
    assert db.encode_message(tw.COMMAND_ID, {"Linear_X": -0.523, "Angular_Z": 1.25,
                                             "Sequence": 200, "Stop": 0, "Lease": 0.5}) \
        == tw.encode_command(cmd)
    odo = tw.TwistOdometry(-1234.567, 8.0, -3.1)
    assert db.decode_message(tw.ODOMETRY_ID, tw.encode_odometry(odo)) == pytest.approx(
        {"X": -1234.567, "Y": 8.0, "Theta": -3.1})
    status = tw.TwistStatus(0.3, -0.2, 17, True, False, 250)
    assert db.decode_message(tw.STATUS_ID, tw.encode_status(status)) == pytest.approx(
        {"V_Left": 0.3, "V_Right": -0.2, "Cmd_Sequence": 17, "Watchdog": 1, "Fault": 0,
         "Counter": 250})


@settings(max_examples=150, deadline=None)
@given(v=st.floats(-32.7, 32.7), w=st.floats(-32.7, 32.7), seq=st.integers(0, 255),
       x=st.floats(-8000, 8000), y=st.floats(-8000, 8000), th=st.floats(-50, 50))
def test_twist_round_trips_within_resolution(v, w, seq, x, y, th):
    db = _twist_db()
    data = tw.encode_command(tw.TwistCommand(v, w, seq))
    back = tw.decode_command(data)
    assert abs(back.v - v) <= 0.0005 + 1e-12 and abs(back.omega - w) <= 0.0005 + 1e-12
    assert back.sequence == seq
    assert db.decode_message(tw.COMMAND_ID, data)["Linear_X"] == pytest.approx(back.v)
    odo = tw.decode_odometry(tw.encode_odometry(tw.TwistOdometry(x, y, th)))
    assert abs(odo.x - x) <= 0.0005 + 1e-9 and abs(odo.y - y) <= 0.0005 + 1e-9
    assert -math.pi - 1e-4 <= odo.theta <= math.pi + 1e-4
    dth = (odo.theta - th + math.pi) % (2 * math.pi) - math.pi  # same angle, wrapped
    assert abs(dth) <= 1e-4


@pytest.mark.parametrize("kwargs,needle", [
    ({"v": 33.0, "omega": 0.0, "sequence": 0}, r"Linear_X: value 33 m/s outside \[-32.768, 32.767\] m/s"),
    ({"v": 0.0, "omega": math.nan, "sequence": 0}, "Angular_Z: value nan is not finite"),
    ({"v": 0.0, "omega": 0.0, "sequence": 256}, r"Sequence: value 256 outside \[0, 255\]"),
    ({"v": 0.0, "omega": 0.0, "sequence": 1, "lease": 3.0}, "Lease: value 3 s outside"),
])
def test_twist_range_errors_name_signal_limit_and_value(kwargs, needle):
    with pytest.raises(tw.CodecError, match=needle):
        tw.encode_command(tw.TwistCommand(**kwargs))


def test_twist_frames_must_be_8_bytes():
    with pytest.raises(tw.CodecError, match="Twist_Status: frame has 4 bytes"):
        tw.decode_status(b"\x00" * 4)
