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
