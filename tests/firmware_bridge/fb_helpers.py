"""Shared helpers for the firmware_bridge tests (not a test module)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO / ".." / "shared"
ODRIVE_DBC_056 = SHARED / "protocols" / "odrive-cansimple-0.5.6.dbc"
ODRIVE_DBC_0610 = SHARED / "protocols" / "odrive-cansimple-0.6.10.dbc"
NETAUDIT_DIR = REPO / "tests" / "netaudit"
LOOPBACK_HOSTS = ("127.0.0.1", "::1", "localhost")


def shared_dbc_or_skip(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared/ folder sits beside the checkout in CI)")
    return path


class NetAudit:
    """Subprocess environment that records every socket address the processes use.

    ``env()`` puts ``tests/netaudit`` (its ``sitecustomize``) on PYTHONPATH with
    ``LOWRES_NAV_NET_AUDIT`` set; ``records()`` reads what every process wrote;
    ``outside_loopback()`` lists the network addresses that are not loopback.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def env(self, base: dict | None = None) -> dict:
        env = dict(os.environ if base is None else base)
        env["PYTHONPATH"] = os.pathsep.join([str(NETAUDIT_DIR), str(REPO),
                                             env.get("PYTHONPATH", "")])
        env["LOWRES_NAV_NET_AUDIT"] = str(self.folder)
        return env

    def records(self) -> dict[int, list[dict]]:
        out = {}
        for f in sorted(self.folder.glob("*.jsonl")):
            out[int(f.stem)] = [json.loads(line) for line in f.read_text().splitlines() if line]
        return out

    @staticmethod
    def outside_loopback(rows: list[dict]) -> list[dict]:
        return [r for r in rows if r["family"] in ("AF_INET", "AF_INET6")
                and r["address"][0] not in LOOPBACK_HOSTS]


class EmulatorProcess:
    """``python -m firmware_bridge.emulator socketcand:127.0.0.1:0 ...`` in a subprocess.

    Waits for its ready file and reads the port it picked.
    """

    def __init__(self, tmp: Path, args: list[str], env: dict, channel: str = "can0") -> None:
        self.ready = tmp / "emulator.ready"
        self.summary = tmp / "emulator.json"
        self.channel = channel
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "firmware_bridge.emulator", "socketcand:127.0.0.1:0",
             "--channel", channel, "--ready", str(self.ready), "--summary", str(self.summary),
             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        if not wait_for(lambda: self.ready.is_file() or self.proc.poll() is not None, 30):
            self.close()
            raise AssertionError("the emulator did not start")
        if self.proc.poll() is not None:
            raise AssertionError(f"the emulator exited: {self.proc.communicate()[1]}")
        self.host, _, port = self.ready.read_text().split()[1].rpartition(":")
        self.port = int(port)

    def spec(self, protocol: str) -> str:
        return (f"can:socketcand:{self.channel}?host={self.host}&port={self.port}"
                f"&protocol={protocol}")

    def close(self) -> tuple[str, str]:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            return self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.communicate()

    def result(self) -> dict:
        return json.loads(self.summary.read_text())


def wait_for(pred, timeout: float = 15.0, interval: float = 0.005):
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
