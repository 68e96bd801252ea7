"""A firmware emulator for the CAN bases: two ODrive axes, or a "twist" base.

It plays the robot's firmware on a python-can bus: it accepts our ODrive CAN
Simple or twist frames, integrates a differential-drive model with the
acceleration limit of :class:`DriveConfig` (``max_accel``, m/s^2 at the wheel),
answers with heartbeats / status (every ``heartbeat_period`` s) and encoder
estimates / odometry (every ``encoder_period`` s), and stops the wheels by
itself when commands stop arriving:

- ODrive: like the firmware's watchdog, every frame addressed to an axis feeds
  it; when it expires in closed-loop control the axis sets error 0x800
  (WATCHDOG_TIMER_EXPIRED) and drops to IDLE until Clear_Errors.
- twist: a command is valid for its Lease (or ``watchdog_timeout`` when 0);
  afterwards the wheels stop and Twist_Status.Watchdog is set until a new
  command arrives.

Use it in-process (``Emulator(bus, protocol=...)`` with ``start()``/``stop()``,
or drive ``handle()``/``tick()`` yourself with an injected clock) or as a
program. Across processes it serves its bus over TCP on loopback in the
socketcand protocol, and the robot side is python-can's stock socketcand
client (:mod:`firmware_bridge.socketcand`)::

    python -m firmware_bridge.emulator socketcand:127.0.0.1:29536 --protocol odrive
    lowres-nav run ... --base 'can:socketcand:can0?host=127.0.0.1&port=29536'

It also runs on any python-can bus a spec names (``can:<interface>:<channel>``);
``udp_multicast`` sends on the machine's network unless confined (see docs/ros2.md).

The emulator's pose is ground truth (x, y m, theta rad, REP 103) starting at 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import odrive as od
from . import twist as tw
from .kinematics import DriveConfig

PROTOCOLS = ("odrive", "twist")
_MAX_SUBSTEP = 0.005  # s, physics integration step bound


@dataclass(slots=True)
class _Wheel:
    speed: float = 0.0  # m/s, surface speed
    distance: float = 0.0  # m travelled (signed)
    target: float = 0.0  # m/s


@dataclass(slots=True)
class _EmuAxis:
    node: int
    sign: int
    state: int = od.AxisState.IDLE
    error: int = 0
    control_mode: int = od.ControlMode.POSITION_CONTROL
    input_mode: int = od.InputMode.PASSTHROUGH
    input_vel: float = 0.0  # motor turns/s
    last_fed: float = 0.0
    watchdog_trips: int = 0


@dataclass(slots=True)
class EmulatorStats:
    frames_rx: int = 0
    commands: int = 0
    watchdog_trips: int = 0
    frames_tx: int = 0
    tx_errors: int = 0
    ignored: int = 0
    by_command: dict = field(default_factory=dict)


class Emulator:
    """Emulated base firmware on ``bus`` (a python-can bus)."""

    def __init__(self, bus, protocol: str = "odrive", *, left: int = 0, right: int = 1,
                 drive: DriveConfig | None = None, clock=time.monotonic,
                 heartbeat_period: float = 0.1, encoder_period: float = 0.01,
                 watchdog_timeout: float = 0.5) -> None:
        if protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
        if left == right:
            raise ValueError("left and right node ids must differ")
        self.bus = bus
        self.protocol = protocol
        self.drive = drive if drive is not None else DriveConfig()
        self.clock = clock
        self.heartbeat_period = float(heartbeat_period)
        self.encoder_period = float(encoder_period)
        self.watchdog_timeout = float(watchdog_timeout)
        self.left, self.right = left, right
        self.axes = {left: _EmuAxis(left, self.drive.left_sign),
                     right: _EmuAxis(right, self.drive.right_sign)}
        self.wheels = {left: _Wheel(), right: _Wheel()}
        self.x = self.y = self.theta = 0.0
        self.path_length = 0.0  # m, body path
        self.stats = EmulatorStats()
        # twist state
        self.twist_seq = 0
        self.twist_deadline = -math.inf
        self.twist_watchdog = False
        self.status_counter = 0
        self._lock = threading.RLock()
        now = clock()
        self._last_t = now
        self._next_hb = now
        self._next_enc = now
        self._thread: threading.Thread | None = None
        self._stop_evt = threading.Event()

    # -- public state -----------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        """True pose (x m, y m, theta rad)."""
        with self._lock:
            return self.x, self.y, self.theta

    def wheel_speeds(self) -> tuple[float, float]:
        """(v_left, v_right) actual wheel surface speeds, m/s."""
        with self._lock:
            return self.wheels[self.left].speed, self.wheels[self.right].speed

    def summary(self) -> dict:
        with self._lock:
            out = {"protocol": self.protocol, "x": self.x, "y": self.y, "theta": self.theta,
                   "path_length_m": self.path_length,
                   "v_left": self.wheels[self.left].speed,
                   "v_right": self.wheels[self.right].speed,
                   "frames_rx": self.stats.frames_rx, "commands": self.stats.commands,
                   "frames_tx": self.stats.frames_tx, "tx_errors": self.stats.tx_errors,
                   "watchdog_trips": self.stats.watchdog_trips,
                   "by_command": dict(self.stats.by_command)}
            if self.protocol == "odrive":
                out["axes"] = {str(a.node): {"state": int(a.state), "error": int(a.error),
                                             "input_vel": a.input_vel}
                               for a in self.axes.values()}
            return out

    # -- threads ------------------------------------------------------------------
    def start(self) -> "Emulator":
        if self._thread is None:
            self._stop_evt.clear()
            self._thread = threading.Thread(target=self._run, name="emulator", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the emulator thread (the bus stays open; it is the caller's)."""
        self._stop_evt.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def __enter__(self) -> "Emulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop_evt.is_set():
            now = self.clock()
            wait = max(0.0, min(self._next_hb, self._next_enc) - now)
            try:
                msg = self.bus.recv(timeout=min(wait, 0.01))
            except Exception:
                if self._stop_evt.is_set():
                    return
                raise
            now = self.clock()
            if msg is not None:
                self.handle(msg, now)
            self.tick(now)

    # -- frame handling -------------------------------------------------------------
    def handle(self, msg, now: float | None = None) -> None:
        """Process one received frame (host -> base) at time ``now`` (s)."""
        now = self.clock() if now is None else now
        if msg.is_error_frame or msg.is_extended_id:
            return
        with self._lock:
            self._advance(now)
            if self.protocol == "odrive":
                self._handle_odrive(msg, now)
            else:
                self._handle_twist(msg, now)

    def _count(self, name: str) -> None:
        self.stats.frames_rx += 1
        self.stats.by_command[name] = self.stats.by_command.get(name, 0) + 1

    def _handle_odrive(self, msg, now: float) -> None:
        node, cmd = msg.arbitration_id >> 5, msg.arbitration_id & 0x1F
        axis = self.axes.get(node)
        if axis is None:
            return
        data = bytes(msg.data)
        if cmd in (od.Cmd.HEARTBEAT,) or (cmd == od.Cmd.GET_ENCODER_ESTIMATES
                                           and not msg.is_remote_frame):
            return  # our own transmissions looped back
        try:
            name = od.Cmd(cmd).name
        except ValueError:
            name = f"0x{cmd:02x}"
        self._count(name)
        axis.last_fed = now  # any frame addressed to the axis feeds its watchdog
        try:
            if cmd == od.Cmd.SET_INPUT_VEL:
                axis.input_vel, _ = od.decode_set_input_vel(data)
                if not math.isfinite(axis.input_vel):
                    axis.input_vel = 0.0
                self.stats.commands += 1
            elif cmd == od.Cmd.SET_CONTROLLER_MODE:
                axis.control_mode, axis.input_mode = od.decode_set_controller_mode(data)
            elif cmd == od.Cmd.SET_AXIS_STATE:
                requested = od.decode_set_axis_state(data)
                if requested == od.AxisState.CLOSED_LOOP_CONTROL:
                    if axis.error == 0:
                        axis.state = od.AxisState.CLOSED_LOOP_CONTROL
                elif requested == od.AxisState.IDLE:
                    axis.state = od.AxisState.IDLE
            elif cmd == od.Cmd.CLEAR_ERRORS:
                axis.error = 0
            elif cmd == od.Cmd.ESTOP:
                axis.error |= od.AxisError.ESTOP_REQUESTED
                axis.state = od.AxisState.IDLE
            elif cmd == od.Cmd.GET_ENCODER_ESTIMATES and msg.is_remote_frame:
                self._send_encoder(axis)
        except od.CodecError:
            self.stats.ignored += 1

    def _handle_twist(self, msg, now: float) -> None:
        if msg.arbitration_id != tw.COMMAND_ID:
            return
        try:
            cmd = tw.decode_command(bytes(msg.data))
        except od.CodecError:
            self.stats.ignored += 1
            return
        self._count("Twist_Command")
        self.stats.commands += 1
        self.twist_seq = cmd.sequence
        lease = cmd.lease if cmd.lease > 0 else self.watchdog_timeout
        self.twist_deadline = now + lease if lease > 0 else math.inf
        self.twist_watchdog = False
        v, omega = (0.0, 0.0) if cmd.stop else (cmd.v, cmd.omega)
        self.wheels[self.left].target, self.wheels[self.right].target = (
            self.drive.wheel_speeds(v, omega))

    # -- time -------------------------------------------------------------------------
    def tick(self, now: float | None = None) -> None:
        """Advance physics and watchdogs to ``now`` (s) and send frames that are due."""
        now = self.clock() if now is None else now
        with self._lock:
            self._advance(now)
            if now >= self._next_hb:
                self._next_hb = _next_deadline(self._next_hb, self.heartbeat_period, now)
                self._send_heartbeats()
            if now >= self._next_enc:
                self._next_enc = _next_deadline(self._next_enc, self.encoder_period, now)
                if self.protocol == "odrive":
                    for axis in self.axes.values():
                        self._send_encoder(axis)
                else:
                    self._send_twist_odometry()

    def _check_watchdogs(self, now: float) -> None:
        if self.protocol == "odrive":
            if self.watchdog_timeout <= 0:
                return
            for axis in self.axes.values():
                if (axis.state == od.AxisState.CLOSED_LOOP_CONTROL
                        and now - axis.last_fed > self.watchdog_timeout):
                    axis.error |= od.AxisError.WATCHDOG_TIMER_EXPIRED
                    axis.state = od.AxisState.IDLE
                    axis.input_vel = 0.0
                    axis.watchdog_trips += 1
                    self.stats.watchdog_trips += 1
        elif now > self.twist_deadline and not self.twist_watchdog:
            for wheel in self.wheels.values():
                wheel.target = 0.0
            if self.stats.commands:
                self.twist_watchdog = True
                self.stats.watchdog_trips += 1

    def _odrive_targets(self) -> None:
        for node, axis in self.axes.items():
            driving = (axis.state == od.AxisState.CLOSED_LOOP_CONTROL
                       and axis.control_mode == od.ControlMode.VELOCITY_CONTROL)
            self.wheels[node].target = (self.drive.wheel_speed_from_motor(axis.input_vel, axis.sign)
                                        if driving else 0.0)

    def _advance(self, now: float) -> None:
        dt_total = now - self._last_t
        if dt_total <= 0:
            return
        steps = max(1, math.ceil(dt_total / _MAX_SUBSTEP))
        dt = dt_total / steps
        t = self._last_t
        max_dv = self.drive.max_accel * dt
        left, right = self.wheels[self.left], self.wheels[self.right]
        for _ in range(steps):
            t += dt
            self._check_watchdogs(t)
            if self.protocol == "odrive":
                self._odrive_targets()
            for wheel in (left, right):
                old = wheel.speed
                wheel.speed += max(-max_dv, min(max_dv, wheel.target - wheel.speed))
                wheel.distance += 0.5 * (old + wheel.speed) * dt
            v, omega = self.drive.body_velocity(left.speed, right.speed)
            mid = self.theta + 0.5 * omega * dt
            self.x += v * math.cos(mid) * dt
            self.y += v * math.sin(mid) * dt
            self.theta += omega * dt
            self.path_length += abs(v) * dt
        self._last_t = now

    # -- transmit -----------------------------------------------------------------------
    def _tx(self, arb_id: int, data: bytes) -> None:
        import can

        try:
            self.bus.send(can.Message(arbitration_id=arb_id, data=data, is_extended_id=False),
                          timeout=0.05)
            self.stats.frames_tx += 1
        except Exception:  # a full or closed bus must not kill the emulator
            self.stats.tx_errors += 1

    def _send_heartbeats(self) -> None:
        if self.protocol == "odrive":
            for axis in self.axes.values():
                self._tx(od.arbitration_id(axis.node, od.Cmd.HEARTBEAT),
                         od.encode_heartbeat(od.Heartbeat(int(axis.error), int(axis.state))))
        else:
            self.status_counter = (self.status_counter + 1) & 0xFF
            left, right = self.wheels[self.left], self.wheels[self.right]
            self._tx(tw.STATUS_ID, tw.encode_status(tw.TwistStatus(
                _clip(left.speed, 32.7), _clip(right.speed, 32.7), self.twist_seq,
                self.twist_watchdog, False, self.status_counter)))

    def _send_encoder(self, axis: _EmuAxis) -> None:
        wheel = self.wheels[axis.node]
        turns = self.drive.motor_turns_per_s(wheel.distance, axis.sign)
        vel = self.drive.motor_turns_per_s(wheel.speed, axis.sign)
        self._tx(od.arbitration_id(axis.node, od.Cmd.GET_ENCODER_ESTIMATES),
                 od.encode_encoder_estimates(turns, vel))

    def _send_twist_odometry(self) -> None:
        self._tx(tw.ODOMETRY_ID, tw.encode_odometry(tw.TwistOdometry(
            _clip(self.x, 8388.0), _clip(self.y, 8388.0), self.theta)))


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def _next_deadline(deadline: float, period: float, now: float) -> float:
    """Next absolute deadline after ``now`` on the grid ``deadline + k * period``."""
    deadline += period
    if deadline <= now:  # fell behind: skip the missed slots, never accumulate lateness
        deadline += period * math.ceil((now - deadline) / period + 1e-12)
    return deadline


# -- command line -------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m firmware_bridge.emulator",
        description="Emulate a robot base's firmware (two ODrive axes or a twist base) "
                    "on a python-can bus.")
    p.add_argument("spec", help="socketcand:HOST:PORT (serve the bus over TCP; PORT 0 picks a "
                                "free port) or a bus spec as for open_base: "
                                "can:<interface>:<channel>[?protocol=odrive|twist&left=0&right=1]")
    p.add_argument("--channel", default="can0", metavar="NAME",
                   help="socketcand: the bus name clients open (default %(default)s)")
    p.add_argument("--protocol", choices=PROTOCOLS, help="overrides ?protocol= (default odrive)")
    p.add_argument("--left", type=int, help="left wheel ODrive node id (default 0)")
    p.add_argument("--right", type=int, help="right wheel ODrive node id (default 1)")
    p.add_argument("--watchdog", type=float, default=0.5, metavar="S",
                   help="stop the wheels when no command arrives for S seconds (0 = off)")
    p.add_argument("--max-accel", type=float, metavar="M_S2",
                   help="wheel acceleration limit, m/s^2 (default from DriveConfig)")
    p.add_argument("--duration", type=float, metavar="S", help="exit after S seconds")
    p.add_argument("--after-first-command", type=float, metavar="S",
                   help="exit S seconds after the first wheel command arrives (a base that "
                        "dies mid-run, whatever the client's start-up time; --duration "
                        "still caps the whole life)")
    p.add_argument("--ready", type=Path, metavar="FILE",
                   help="create FILE once the bus is open (for scripts); with socketcand it "
                        "holds 'ready HOST:PORT'")
    p.add_argument("--summary", type=Path, metavar="FILE", help="write a JSON summary on exit")
    return p


def main(argv: list[str] | None = None) -> int:
    from .base import BaseError
    from .canbus import open_can_bus
    from .spec import parse_spec

    args = build_parser().parse_args(argv)
    server = None
    try:
        if args.spec.startswith("socketcand:"):
            from .socketcand import SocketcandServer

            host, port = _socketcand_address(args.spec)
            opts = parse_spec("can:virtual:x").options  # the defaults
            try:
                server = SocketcandServer(host, port, (args.channel,)).start()
            except OSError as exc:
                raise BaseError(f"cannot serve socketcand on {host}:{port}: "
                                f"{exc.strerror or exc}") from None
            bus = server.attach(args.channel)
            where = f"socketcand {server.host}:{server.port} bus {args.channel}"
        else:
            parsed = parse_spec(args.spec)
            if parsed.scheme != "can":
                raise BaseError(f"the emulator needs socketcand:HOST:PORT or a "
                                f"can:<interface>:<channel> spec, got {args.spec!r}")
            opts = parsed.options
            bus = open_can_bus(opts["interface"], opts["channel"], opts["bitrate"],
                               opts["host"], opts["port"])
            where = f"{opts['interface']}:{opts['channel']}"
        protocol = args.protocol or opts["protocol"]
        drive = DriveConfig() if args.max_accel is None else DriveConfig(max_accel=args.max_accel)
    except (BaseError, ValueError) as exc:
        if server is not None:
            server.stop()
        print(f"emulator: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    emu = Emulator(bus, protocol,
                   left=opts["left"] if args.left is None else args.left,
                   right=opts["right"] if args.right is None else args.right,
                   drive=drive, watchdog_timeout=args.watchdog)
    try:
        emu.start()
        print(f"emulator: {protocol} base on {where} (watchdog {args.watchdog:g} s)",
              file=sys.stderr, flush=True)
        if args.ready:  # whole or not at all: a watcher may read it as soon as it exists
            tmp = args.ready.with_name(args.ready.name + ".tmp")
            tmp.write_text(f"ready {server.host}:{server.port}\n" if server else "ready\n")
            os.replace(tmp, args.ready)
        if args.after_first_command is None:
            stop.wait(args.duration)
        else:
            end = math.inf if args.duration is None else time.monotonic() + args.duration
            while emu.stats.commands == 0 and not stop.is_set() and time.monotonic() < end:
                stop.wait(0.02)
            stop.wait(max(0.0, min(args.after_first_command, end - time.monotonic())))
    finally:
        emu.stop()
        bus.shutdown()
        if server is not None:
            server.stop()
        summary = emu.summary()
        if args.summary:
            args.summary.write_text(json.dumps(summary, indent=2) + "\n")
        print(f"emulator: done; {summary['commands']} commands, pose x={summary['x']:.3f} "
              f"y={summary['y']:.3f} theta={summary['theta']:.3f}, path "
              f"{summary['path_length_m']:.3f} m, watchdog trips {summary['watchdog_trips']}",
              file=sys.stderr, flush=True)
    return 0


def _socketcand_address(spec: str) -> tuple[str, int]:
    """``socketcand:HOST:PORT`` -> (host, port); an IPv6 host goes in brackets."""
    from .base import BaseError

    body = spec[len("socketcand:"):]
    host, sep, port = body.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        value = int(port)
    except ValueError:
        value = -1
    if not sep or not host or not 0 <= value <= 65535:
        raise BaseError(f"expected socketcand:HOST:PORT (e.g. socketcand:127.0.0.1:29536; "
                        f"PORT 0 picks a free one), got {spec!r}")
    return host, value


if __name__ == "__main__":
    sys.exit(main())
