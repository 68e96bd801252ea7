"""The "twist" CAN protocol: our own compact body-velocity frames (see ``twist.dbc``).

For a base whose firmware does its own wheel kinematics: the host sends the body
velocity, the firmware answers with its odometry. Three standard 11-bit frames,
all 8 bytes, little-endian (Intel) signals, described in ``twist.dbc`` shipped
next to this file so anyone's firmware (or cantools) can decode them:

``Twist_Command`` 0x101, host -> base, sent at the control rate
    Linear_X   int16  @0   0.001 m/s     forward speed (REP 103 x)
    Angular_Z  int16  @16  0.001 rad/s   yaw rate, > 0 turns left (REP 103)
    Sequence   uint8  @32  counts up by one per frame, wraps 255 -> 0
    Stop       bit    @40  1 = stop now (velocities are then zero)
    Lease      uint8  @48  0.01 s        stop by yourself if no newer command
                                          arrives within this time (0 = firmware default)
``Twist_Odometry`` 0x102, base -> host
    X          int24  @0   0.001 m       odometry-frame position (+-8388 m)
    Y          int24  @24  0.001 m
    Theta      int16  @48  0.0001 rad    heading, wrapped to [-pi, pi)
``Twist_Status`` 0x103, base -> host (also the link heartbeat)
    V_Left     int16  @0   0.001 m/s     measured wheel surface speeds
    V_Right    int16  @16  0.001 m/s
    Cmd_Sequence uint8 @32               Sequence of the last command accepted
    Watchdog   bit    @40  1 = stopped because commands stopped arriving
    Fault      bit    @41  1 = any other fault, wheels disabled
    Counter    uint8  @56  counts up by one per status frame

The codec is pure (values <-> bytes); range errors name the signal, its limit
and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .odrive import CodecError

COMMAND_ID = 0x101
ODOMETRY_ID = 0x102
STATUS_ID = 0x103

DBC_PATH = Path(__file__).with_name("twist.dbc")


@dataclass(frozen=True, slots=True)
class _Signal:
    name: str
    start: int  # bit position of the least significant bit (Intel order)
    length: int  # bits
    signed: bool
    scale: float
    unit: str = ""

    @property
    def raw_range(self) -> tuple[int, int]:
        if self.signed:
            return -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        return 0, (1 << self.length) - 1

    def to_raw(self, value) -> int:
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise CodecError(f"{self.name}: value {value!r} is not a number") from None
        lo, hi = self.raw_range
        unit = f" {self.unit}" if self.unit else ""
        limit = f"[{lo * self.scale:g}, {hi * self.scale:g}]{unit}"
        if not math.isfinite(value):
            raise CodecError(f"{self.name}: value {value} is not finite (limit {limit})")
        raw = round(value / self.scale)
        if not lo <= raw <= hi:
            raise CodecError(f"{self.name}: value {value:g}{unit} outside {limit}")
        return raw

    def from_raw(self, raw: int) -> float:
        return raw * self.scale


def _pack(signals: tuple[_Signal, ...], values: dict) -> bytes:
    word = 0
    for sig in signals:
        raw = sig.to_raw(values[sig.name])
        word |= (raw & ((1 << sig.length) - 1)) << sig.start
    return word.to_bytes(8, "little")


def _unpack(signals: tuple[_Signal, ...], data: bytes, frame: str) -> dict:
    data = bytes(data)
    if len(data) != 8:
        raise CodecError(f"{frame}: frame has {len(data)} bytes, needs 8")
    word = int.from_bytes(data, "little")
    out = {}
    for sig in signals:
        raw = (word >> sig.start) & ((1 << sig.length) - 1)
        if sig.signed and raw >> (sig.length - 1):
            raw -= 1 << sig.length
        out[sig.name] = sig.from_raw(raw)
    return out


_COMMAND = (
    _Signal("Linear_X", 0, 16, True, 0.001, "m/s"),
    _Signal("Angular_Z", 16, 16, True, 0.001, "rad/s"),
    _Signal("Sequence", 32, 8, False, 1),
    _Signal("Stop", 40, 1, False, 1),
    _Signal("Lease", 48, 8, False, 0.01, "s"),
)
_ODOMETRY = (
    _Signal("X", 0, 24, True, 0.001, "m"),
    _Signal("Y", 24, 24, True, 0.001, "m"),
    _Signal("Theta", 48, 16, True, 0.0001, "rad"),
)
_STATUS = (
    _Signal("V_Left", 0, 16, True, 0.001, "m/s"),
    _Signal("V_Right", 16, 16, True, 0.001, "m/s"),
    _Signal("Cmd_Sequence", 32, 8, False, 1),
    _Signal("Watchdog", 40, 1, False, 1),
    _Signal("Fault", 41, 1, False, 1),
    _Signal("Counter", 56, 8, False, 1),
)


@dataclass(frozen=True, slots=True)
class TwistCommand:
    """Body velocity command: ``v`` m/s, ``omega`` rad/s (> 0 left), ``lease`` s."""

    v: float
    omega: float
    sequence: int
    stop: bool = False
    lease: float = 0.0


@dataclass(frozen=True, slots=True)
class TwistOdometry:
    """Pose in the firmware's odometry frame: ``x``, ``y`` m, ``theta`` rad."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True, slots=True)
class TwistStatus:
    """Wheel surface speeds (m/s), last accepted command sequence and fault flags."""

    v_left: float
    v_right: float
    cmd_sequence: int
    watchdog: bool = False
    fault: bool = False
    counter: int = 0


def wrap_angle(theta: float) -> float:
    """Angle wrapped to [-pi, pi) radians."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def encode_command(cmd: TwistCommand) -> bytes:
    v, omega = (0.0, 0.0) if cmd.stop else (cmd.v, cmd.omega)
    return _pack(_COMMAND, {"Linear_X": v, "Angular_Z": omega,
                            "Sequence": cmd.sequence, "Stop": int(bool(cmd.stop)),
                            "Lease": cmd.lease})


def decode_command(data: bytes) -> TwistCommand:
    d = _unpack(_COMMAND, data, "Twist_Command")
    return TwistCommand(d["Linear_X"], d["Angular_Z"], int(d["Sequence"]),
                        bool(d["Stop"]), round(d["Lease"], 2))


def encode_odometry(odo: TwistOdometry) -> bytes:
    theta = wrap_angle(float(odo.theta)) if math.isfinite(odo.theta) else odo.theta
    # wrap_angle may give exactly pi - tiny; clamp the rare rounding to +pi
    raw_max = _ODOMETRY[2].raw_range[1] * _ODOMETRY[2].scale
    theta = min(theta, raw_max) if math.isfinite(theta) else theta
    return _pack(_ODOMETRY, {"X": odo.x, "Y": odo.y, "Theta": theta})


def decode_odometry(data: bytes) -> TwistOdometry:
    d = _unpack(_ODOMETRY, data, "Twist_Odometry")
    return TwistOdometry(d["X"], d["Y"], d["Theta"])


def encode_status(st: TwistStatus) -> bytes:
    return _pack(_STATUS, {"V_Left": st.v_left, "V_Right": st.v_right,
                           "Cmd_Sequence": st.cmd_sequence, "Watchdog": int(bool(st.watchdog)),
                           "Fault": int(bool(st.fault)), "Counter": st.counter})


def decode_status(data: bytes) -> TwistStatus:
    d = _unpack(_STATUS, data, "Twist_Status")
    return TwistStatus(d["V_Left"], d["V_Right"], int(d["Cmd_Sequence"]),
                       bool(d["Watchdog"]), bool(d["Fault"]), int(d["Counter"]))
