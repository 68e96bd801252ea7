"""ArduPilot Rover over MAVLink 2 (pymavlink), as a :class:`~firmware_bridge.base.Base`.

- A HEARTBEAT goes out every second (MAV_TYPE_GCS, our ``sysid``/``compid``;
  ArduPilot's GCS failsafe listens to the system id in its ``MAV_GCS_SYSID``,
  default 255).
- Commands: ``SET_POSITION_TARGET_LOCAL_NED`` in ``MAV_FRAME_BODY_NED`` with
  type_mask 1511 (use vx and yaw_rate only). REP 103 has omega > 0 turning left;
  NED yaw rate > 0 turns right, so ``yaw_rate = -omega``. The vehicle only obeys
  in GUIDED mode; ``set_mode=True`` switches it there on start and
  ``arm=True`` arms it (and disarms on close). Both are off by default.
- Odometry from ``LOCAL_POSITION_NED`` and ``ATTITUDE``, converted to REP 103:
  x = north, y = -east, theta = -yaw (radians).
- Link loss: no vehicle heartbeat for ``link_timeout`` seconds.
- Messages from system ids other than the vehicle's are ignored (counted).
- MAVLink 2 signing with a key file (see :func:`load_signing_key`); the key is
  never logged.

pymavlink picks MAVLink 1 or 2 from the ``MAVLINK20`` environment variable when
it is imported; this module sets it (signing needs MAVLink 2).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import stat
import threading
import time
import warnings
from pathlib import Path

from .base import Base, BaseError, Odometry
from .kinematics import DriveConfig

log = logging.getLogger(__name__)

MAV_FRAME_BODY_NED = 8
TYPE_MASK_VX_YAWRATE = 1511  # ignore position, vz, acceleration, yaw; use vx, vy, yaw_rate
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_STATE_ACTIVE = 4
ROVER_MODES = {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW",
               7: "SIMPLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED"}
GUIDED = 15


def _mavutil():
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        os.environ["MAVLINK20"] = "1"
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


def load_signing_key(path: str | Path) -> bytes:
    """The 32-byte MAVLink 2 signing key stored in ``path``.

    The file may hold the 32 raw bytes, 64 hexadecimal digits, or a passphrase
    (whose SHA-256 is the key, as MAVProxy's ``signing setup`` does). A file
    readable by group or others draws a warning. The key is never logged.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
        mode = path.stat().st_mode
    except OSError as exc:
        raise BaseError(f"cannot read signing key file {path}: {exc.strerror or exc}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        msg = (f"signing key file {path} is accessible by group/others "
               f"(mode {stat.S_IMODE(mode):04o}); run: chmod 600 {path}")
        warnings.warn(msg, stacklevel=2)
        log.warning("%s", msg)
    try:
        text: str | None = raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        text = None
    if text is not None and len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    if len(raw) == 32 and (text is None or not text.isprintable()):
        return raw  # a binary key
    if not text:
        raise BaseError(f"signing key file {path} holds no key (need 32 bytes, 64 hex digits "
                        f"or a passphrase)")
    return hashlib.sha256(text.encode("utf-8")).digest()


class MavlinkBase(Base):
    """An ArduPilot Rover reached through a pymavlink connection string."""

    scheme = "mavlink"

    def __init__(self, connection: str, *, sysid: int = 255, compid: int = 190, target: int = 1,
                 signing_key: str | Path | bytes | None = None, arm: bool = False,
                 set_mode: bool = False, link_timeout: float = 3.0,
                 drive: DriveConfig | None = None, clock=time.monotonic,
                 heartbeat_period: float = 1.0) -> None:
        super().__init__(drive)
        self.connection_string = connection
        self.clock = clock
        self.sysid, self.compid = int(sysid), int(compid)
        self.target_system = int(target)  # 0: lock on to the first vehicle heard
        self.target_component = 1
        self.arm_on_start, self.set_mode_on_start = bool(arm), bool(set_mode)
        if not (math.isfinite(link_timeout) and link_timeout > 0):
            raise BaseError(f"link_timeout must be > 0 s, got {link_timeout!r}")
        self.link_timeout = float(link_timeout)
        self.heartbeat_period = float(heartbeat_period)
        key = None
        if signing_key is not None:
            key = signing_key if isinstance(signing_key, bytes) else load_signing_key(signing_key)
            if len(key) != 32:
                raise BaseError("a MAVLink signing key must be 32 bytes")
        self._mavutil = _mavutil()
        try:
            self.conn = self._mavutil.mavlink_connection(
                connection, source_system=self.sysid, source_component=self.compid)
        except Exception as exc:  # pymavlink raises OSError, ValueError, SerialException...
            raise BaseError(f"cannot open MAVLink connection {connection!r}: "
                            f"{type(exc).__name__}: {exc}") from exc
        self.signed = key is not None
        if key is not None:
            # incoming unsigned messages are then rejected by pymavlink
            self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None)
        del key
        self._tx_lock = threading.Lock()
        self._rx_lock = threading.Lock()
        self._t0 = clock()
        self._last_vehicle_hb: float | None = None
        self.vehicle_mode: int | None = None
        self.vehicle_armed: bool | None = None
        self._local: tuple | None = None  # (t, x, y, vx, vy) NED
        self._att: tuple | None = None  # (t, yaw, yawspeed) NED
        self.ignored_messages = 0
        self.heartbeats_sent = 0
        self.setpoints_sent = 0
        self.acks: list[tuple[int, int]] = []
        self.statustexts: list[str] = []
        self._started_vehicle = False
        self._armed_by_us = False
        self._warned_mode = False
        self._stop_io = threading.Event()
        self._io_thread = threading.Thread(target=self._io_loop, name="mavlink-io", daemon=True)
        self._next_hb = clock()
        self._io_thread.start()
        self.stop()  # a stop goes out first

    # -- transmit ----------------------------------------------------------------
    def _time_boot_ms(self) -> int:
        return int((self.clock() - self._t0) * 1000.0) & 0xFFFFFFFF

    def _send_heartbeat(self) -> None:
        with self._tx_lock:
            self.conn.mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0,
                                         MAV_STATE_ACTIVE)
            self.heartbeats_sent += 1

    def _setpoint(self, v: float, omega: float) -> None:
        with self._tx_lock:
            self.conn.mav.set_position_target_local_ned_send(
                self._time_boot_ms(), self.target_system, self.target_component,
                MAV_FRAME_BODY_NED, TYPE_MASK_VX_YAWRATE,
                0.0, 0.0, 0.0,  # position (ignored)
                float(v), 0.0, 0.0,  # vx forward, vy, vz (m/s)
                0.0, 0.0, 0.0,  # acceleration (ignored)
                0.0, -float(omega))  # yaw (ignored), yaw_rate NED (> 0 turns right)
            self.setpoints_sent += 1

    def _command_long(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        with self._tx_lock:
            self.conn.mav.command_long_send(self.target_system, self.target_component,
                                            command, 0, *p)

    def _send_raw(self, v: float, omega: float) -> None:
        self._setpoint(v, omega)

    def _close_raw(self) -> None:
        try:
            self._setpoint(0.0, 0.0)  # a second zero, in case the first datagram was lost
            if self._armed_by_us:
                self._command_long(MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        finally:
            self._stop_io.set()
            if self._io_thread.is_alive() and threading.current_thread() is not self._io_thread:
                self._io_thread.join(timeout=2.0)
            try:
                self.conn.close()
            except Exception:  # pragma: no cover - best effort
                log.debug("closing the MAVLink connection failed", exc_info=True)

    # -- receive ------------------------------------------------------------------
    def _io_loop(self) -> None:
        while not self._stop_io.is_set():
            now = self.clock()
            if now >= self._next_hb:
                self._next_hb += self.heartbeat_period
                if self._next_hb <= now:
                    self._next_hb = now + self.heartbeat_period
                try:
                    self._send_heartbeat()
                except Exception:
                    log.debug("heartbeat send failed", exc_info=True)
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception:
                if self._stop_io.is_set():
                    return
                log.debug("MAVLink receive failed", exc_info=True)
                time.sleep(0.05)
                continue
            if msg is not None:
                try:
                    self._on_message(msg, self.clock())
                except Exception:
                    log.exception("error handling MAVLink message")

    def _on_message(self, msg, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        src = msg.get_srcSystem()
        if mtype == "HEARTBEAT":
            is_vehicle = msg.type != MAV_TYPE_GCS and msg.autopilot != MAV_AUTOPILOT_INVALID
            if self.target_system == 0 and is_vehicle:
                self.target_system = src
            if src != self.target_system or not is_vehicle:
                self.ignored_messages += 1
                return
            self.target_component = msg.get_srcComponent()
            with self._rx_lock:
                self._last_vehicle_hb = now
                self.vehicle_mode = msg.custom_mode
                self.vehicle_armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            if not self._started_vehicle:
                self._started_vehicle = True
                self._start_vehicle()
            elif self.vehicle_mode != GUIDED and not self._warned_mode:
                self._warned_mode = True
                log.warning("vehicle is in mode %s, not GUIDED: velocity commands are ignored",
                            ROVER_MODES.get(self.vehicle_mode, self.vehicle_mode))
            return
        if src != self.target_system:
            self.ignored_messages += 1
            return
        if mtype == "LOCAL_POSITION_NED":
            with self._rx_lock:
                self._local = (now, msg.x, msg.y, msg.vx, msg.vy)
        elif mtype == "ATTITUDE":
            with self._rx_lock:
                self._att = (now, msg.yaw, msg.yawspeed)
        elif mtype == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
            if msg.result != 0:
                log.warning("vehicle refused command %d (result %d)", msg.command, msg.result)
        elif mtype == "STATUSTEXT":
            text = str(msg.text).rstrip("\x00")
            self.statustexts.append(text)
            log.info("vehicle: %s", text)

    def _start_vehicle(self) -> None:
        if self.set_mode_on_start:
            self._command_long(MAV_CMD_DO_SET_MODE, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
        if self.arm_on_start:
            self._command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            self._armed_by_us = True

    # -- state ----------------------------------------------------------------------
    def odometry(self) -> Odometry | None:
        with self._rx_lock:
            if self._local is None or self._att is None:
                return None
            t_l, x, y, vx, vy = self._local
            t_a, yaw, yawspeed = self._att
        v = vx * math.cos(yaw) + vy * math.sin(yaw)  # forward speed, m/s
        v_left, v_right = self.drive.wheel_speeds(v, -yawspeed)
        return Odometry(max(t_l, t_a), x, -y, -yaw, v_left, v_right)

    @property
    def fault(self) -> str | None:
        """Why the link is unhealthy, or ``None``."""
        if self._closed:
            return "base is closed"
        with self._rx_lock:
            last = self._last_vehicle_hb
        since = self.clock() - (last if last is not None else self._t0)
        if since > self.link_timeout:
            who = f"sysid {self.target_system}" if self.target_system else "any vehicle"
            return f"no MAVLink heartbeat from {who} for {since:.1f} s"
        return None

    def healthy(self) -> bool:
        return self.fault is None


def open_mavlink(target: str, options: dict, drive: DriveConfig | None) -> MavlinkBase:
    """``mavlink:<pymavlink connection string>?...`` (see firmware_bridge.spec)."""
    kw = {k: options[k] for k in ("sysid", "compid", "target", "signing_key", "arm", "set_mode",
                                  "link_timeout") if k in options}
    for key in ("clock", "heartbeat_period"):
        if key in options:
            kw[key] = options[key]
    return MavlinkBase(target, drive=drive, **kw)
