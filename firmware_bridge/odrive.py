"""ODrive "CAN Simple" codec: pure functions from values to frame bytes and back.

No bus is touched here, so every frame can be checked byte for byte in tests.

Frame layout (ODrive firmware 0.5.x, compatible with 0.6.x for the messages used):

- 11-bit arbitration id = ``node_id << 5 | cmd_id`` (node 0-63, command 0-31);
- multi-byte values little-endian, floats IEEE-754 float32;
- ``Get_*`` requests are remote (RTR) frames on the same id; the axis answers on it.

Units: velocities in motor turns/s, positions in motor turns, torque in N m.
Every encoder raises :class:`CodecError` naming the signal, the limit and the
offending value when a value does not fit its field.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

MAX_NODE_ID = 63
MAX_CMD_ID = 0x1F
FLOAT32_MAX = 3.4028234663852886e38


class CodecError(ValueError):
    """A value does not fit the frame field it was meant for (or bytes are malformed)."""


class Cmd(IntEnum):
    """CAN Simple command ids (low 5 bits of the arbitration id)."""

    HEARTBEAT = 0x01
    ESTOP = 0x02
    SET_AXIS_STATE = 0x07
    GET_ENCODER_ESTIMATES = 0x09
    SET_CONTROLLER_MODE = 0x0B
    SET_INPUT_VEL = 0x0D
    CLEAR_ERRORS = 0x18


class AxisState(IntEnum):
    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8


class ControlMode(IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2


class AxisError(IntFlag):
    """Axis error bits (0.5.x numbering) that matter to a velocity-controlled wheel."""

    NONE = 0
    INVALID_STATE = 0x1
    MOTOR_FAILED = 0x40
    SENSORLESS_ESTIMATOR_FAILED = 0x80
    ENCODER_FAILED = 0x100
    CONTROLLER_FAILED = 0x200
    WATCHDOG_TIMER_EXPIRED = 0x800
    ESTOP_REQUESTED = 0x4000
    OVER_TEMP = 0x40000


def describe_axis_error(code: int) -> str:
    """Human-readable names of the set bits, e.g. ``'0x800 WATCHDOG_TIMER_EXPIRED'``."""
    names = [e.name for e in AxisError if e.value and code & e.value]
    unknown = code & ~sum(e.value for e in AxisError)
    if unknown:
        names.append(f"unknown bits 0x{unknown:x}")
    return f"0x{code:x} " + "|".join(names) if names else f"0x{code:x}"


# -- arbitration ids -----------------------------------------------------------

def _check_int(signal: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            as_int = int(value)
        except (TypeError, ValueError, OverflowError):
            raise CodecError(f"{signal}: value {value!r} is not an integer") from None
        if as_int != value:
            raise CodecError(f"{signal}: value {value!r} is not an integer")
        value = as_int
    if not lo <= value <= hi:
        raise CodecError(f"{signal}: value {value} outside [{lo}, {hi}]")
    return value


def _check_float32(signal: str, value, limit: float = FLOAT32_MAX) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise CodecError(f"{signal}: value {value!r} is not a number") from None
    if not math.isfinite(value):
        raise CodecError(f"{signal}: value {value} is not finite (limit +-{limit:g})")
    if abs(value) > limit:
        raise CodecError(f"{signal}: value {value:g} exceeds limit +-{limit:g}")
    return value


def arbitration_id(node_id: int, cmd: int) -> int:
    """11-bit CAN id for ``cmd`` addressed to (or sent by) axis ``node_id``."""
    node_id = _check_int("node_id", node_id, 0, MAX_NODE_ID)
    cmd = _check_int("cmd_id", cmd, 0, MAX_CMD_ID)
    return node_id << 5 | cmd


def split_id(arb_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an 11-bit arbitration id."""
    arb_id = _check_int("arbitration_id", arb_id, 0, 0x7FF)
    return arb_id >> 5, arb_id & MAX_CMD_ID


def _need(signal: str, data: bytes, n: int) -> bytes:
    data = bytes(data)
    if len(data) < n:
        raise CodecError(f"{signal}: frame has {len(data)} bytes, needs at least {n}")
    return data


# -- host -> axis --------------------------------------------------------------

def encode_set_axis_state(state: int) -> bytes:
    """Set_Axis_State (0x07): Axis_Requested_State u32 @0, padded to 8 bytes."""
    state = _check_int("Axis_Requested_State", state, 0, 0xFFFFFFFF)
    return struct.pack("<I4x", state)


def decode_set_axis_state(data: bytes) -> int:
    return struct.unpack_from("<I", _need("Set_Axis_State", data, 4))[0]


def encode_set_controller_mode(control_mode: int, input_mode: int) -> bytes:
    """Set_Controller_Mode (0x0B): Control_Mode i32 @0, Input_Mode i32 @4."""
    control_mode = _check_int("Control_Mode", control_mode, 0, 0x7FFFFFFF)
    input_mode = _check_int("Input_Mode", input_mode, 0, 0x7FFFFFFF)
    return struct.pack("<ii", control_mode, input_mode)


def decode_set_controller_mode(data: bytes) -> tuple[int, int]:
    return struct.unpack_from("<ii", _need("Set_Controller_Mode", data, 8))


def encode_set_input_vel(input_vel: float, torque_ff: float = 0.0,
                         max_vel: float = FLOAT32_MAX) -> bytes:
    """Set_Input_Vel (0x0D): Input_Vel f32 @0 (turns/s), Input_Torque_FF f32 @4 (N m).

    ``max_vel`` (turns/s) lets a caller enforce its own speed limit at the codec.
    """
    input_vel = _check_float32("Input_Vel", input_vel, min(max_vel, FLOAT32_MAX))
    torque_ff = _check_float32("Input_Torque_FF", torque_ff)
    return struct.pack("<ff", input_vel, torque_ff)


def decode_set_input_vel(data: bytes) -> tuple[float, float]:
    """(Input_Vel turns/s, Input_Torque_FF N m)."""
    return struct.unpack_from("<ff", _need("Set_Input_Vel", data, 8))


def encode_clear_errors() -> bytes:
    """Clear_Errors (0x18): no payload."""
    return b""


def encode_estop() -> bytes:
    """Estop (0x02): no payload."""
    return b""


# -- axis -> host --------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Heartbeat (0x01): axis error bits, axis state and the 0.5.x error flags."""

    axis_error: int
    axis_state: int
    motor_error_flag: bool = False
    encoder_error_flag: bool = False
    controller_error_flag: bool = False
    trajectory_done: bool = False


def encode_heartbeat(hb: Heartbeat) -> bytes:
    """Heartbeat in the 0.5.x layout: Axis_Error u32 @0, Axis_State u8 @4, flag bytes 5-7."""
    err = _check_int("Axis_Error", hb.axis_error, 0, 0xFFFFFFFF)
    state = _check_int("Axis_State", hb.axis_state, 0, 0xFF)
    return struct.pack("<IBBBB", err, state, int(hb.motor_error_flag),
                       int(hb.encoder_error_flag),
                       int(hb.controller_error_flag) | (0x80 if hb.trajectory_done else 0))


def decode_heartbeat(data: bytes) -> Heartbeat:
    """Decode a heartbeat; bytes 5-7 are read with the 0.5.x meaning when present."""
    data = _need("Heartbeat", data, 5)
    err, state = struct.unpack_from("<IB", data)
    extra = data[5:8] + bytes(3 - len(data[5:8]))
    return Heartbeat(err, state, bool(extra[0] & 1), bool(extra[1] & 1),
                     bool(extra[2] & 1), bool(extra[2] & 0x80))


def encode_encoder_estimates(pos: float, vel: float) -> bytes:
    """Get_Encoder_Estimates (0x09): Pos_Estimate f32 @0 (turns), Vel_Estimate f32 @4 (turns/s)."""
    return struct.pack("<ff", _check_float32("Pos_Estimate", pos),
                       _check_float32("Vel_Estimate", vel))


def decode_encoder_estimates(data: bytes) -> tuple[float, float]:
    """(Pos_Estimate turns, Vel_Estimate turns/s)."""
    return struct.unpack_from("<ff", _need("Get_Encoder_Estimates", data, 8))
