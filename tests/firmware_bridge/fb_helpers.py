"""Shared helpers for the firmware_bridge tests (not a test module)."""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO / ".." / "shared"
ODRIVE_DBC_056 = SHARED / "protocols" / "odrive-cansimple-0.5.6.dbc"
ODRIVE_DBC_0610 = SHARED / "protocols" / "odrive-cansimple-0.6.10.dbc"

NETNS_SETUP = ("ip link set lo up && ip link set lo multicast on && "
               "ip route add 224.0.0.0/4 dev lo")


def shared_dbc_or_skip(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared/ folder sits beside the checkout in CI)")
    return path


def netns_or_skip() -> None:
    """Skip unless a private network namespace with multicast on loopback can be made."""
    try:
        r = subprocess.run(["unshare", "-n", "sh", "-c", NETNS_SETUP], capture_output=True,
                           text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot create a private network namespace (unshare -n): {exc}")
    if r.returncode != 0:
        pytest.skip("cannot create a private network namespace (unshare -n): "
                    + (r.stderr.strip() or f"exit {r.returncode}"))


def wait_for(pred, timeout: float = 5.0, interval: float = 0.005):
    """Poll ``pred()`` until truthy (returns it) or the timeout passes (returns the last value).

    Used to wait for threads; tests assert on the returned state, not on time.
    """
    end = time.monotonic() + timeout
    value = pred()
    while not value and time.monotonic() < end:
        time.sleep(interval)
        value = pred()
    return value


class FakeClock:
    """A manual clock (s) for code that takes ``clock=``; thread-safe."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self.t

    def advance(self, dt: float) -> None:
        with self._lock:
            self.t += dt


class BusTap:
    """Collects every frame seen on a python-can virtual channel (in a thread)."""

    def __init__(self, channel: str) -> None:
        import can

        self.bus = can.Bus(interface="virtual", channel=channel)
        self.frames: list = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(0.02)
            if msg is not None:
                self.frames.append(msg)

    def close(self) -> None:
        self._stop.set()
        self._t.join(1.0)
        self.bus.shutdown()


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavPeer:
    """A pymavlink 'vehicle' on udpin:127.0.0.1:PORT (loopback only), run in a thread.

    Collects every message it receives; once our base has spoken it answers with
    a Rover HEARTBEAT (GUIDED) every ``beat`` s while ``beating`` is set, and
    with LOCAL_POSITION_NED / ATTITUDE when ``pose`` is set to (x, y, vx, vy, yaw,
    yawspeed) in NED.
    """

    def __init__(self, port: int | None = None, sysid: int = 1, key: bytes | None = None,
                 beat: float = 0.05) -> None:
        from firmware_bridge.mavlink import _mavutil

        mavutil = _mavutil()  # MAVLink 2, as the base uses
        self.port = port or free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}",
                                               source_system=sysid, source_component=1)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.messages: list = []
        self.beating = threading.Event()
        self.beating.set()
        self.pose = None
        self.beat = beat
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        next_beat = 0.0
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.02)
            except Exception:
                msg = None
            if msg is not None and msg.get_type() != "BAD_DATA":
                with self.lock:
                    self.messages.append(msg)
            now = time.monotonic()
            if self.conn.clients and now >= next_beat:
                next_beat = now + self.beat
                with self.lock:
                    if self.beating.is_set():
                        # MAV_TYPE_GROUND_ROVER, MAV_AUTOPILOT_ARDUPILOTMEGA, custom mode GUIDED
                        self.conn.mav.heartbeat_send(10, 3, 1, 15, 4)
                    if self.pose is not None:
                        x, y, vx, vy, yaw, yawspeed = self.pose
                        self.conn.mav.local_position_ned_send(0, x, y, 0.0, vx, vy, 0.0)
                        self.conn.mav.attitude_send(0, 0.0, 0.0, yaw, 0.0, 0.0, yawspeed)

    def of_type(self, mtype: str) -> list:
        with self.lock:
            return [m for m in self.messages if m.get_type() == mtype]

    def send_as(self, sysid: int, fn) -> None:
        """Call ``fn(mav)`` with the peer pretending to be system ``sysid``."""
        with self.lock:
            old = self.conn.mav.srcSystem
            self.conn.mav.srcSystem = sysid
            try:
                fn(self.conn.mav)
            finally:
                self.conn.mav.srcSystem = old

    def close(self) -> None:
        self._stop.set()
        self._t.join(2.0)
        self.conn.close()


class FlakyBus:
    """A python-can virtual bus whose ``send`` raises on demand (transport-failure injection).

    Set ``fail = True`` to make every send raise, or pass ``fail_at=N`` to make only the
    N-th send raise (a transient failure).
    """

    def __init__(self, channel, fail_at=None, channel_info=None):
        import can

        self._can = can
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.fail = False
        self.fail_at = fail_at
        self.sent = 0
        self.channel_info = channel if channel_info is None else channel_info

    def send(self, msg, timeout=None):
        self.sent += 1
        if self.fail or self.sent == self.fail_at:
            raise self._can.CanOperationError("Transmit buffer full")
        self.bus.send(msg, timeout)

    def recv(self, timeout=None):
        return self.bus.recv(timeout)

    def shutdown(self):
        self.bus.shutdown()
