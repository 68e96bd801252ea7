"""Safety helpers around a :class:`~firmware_bridge.base.Base`: a trip-once driver
gate and a stall watchdog.

- :class:`SafeDriver` passes ``send(v, omega)`` to the base until it is
  *tripped*; tripping sends a stop and refuses every later ``send`` (one lock
  orders the two, so a command can never slip out after the stop).
- :class:`Watchdog` trips the driver from its own thread when the control loop
  has not called :meth:`Watchdog.feed` for ``deadline`` seconds, so the wheels
  stop even while the loop is stuck (in a camera driver, a GC pause, a hung
  navigator step).

Both take an injectable clock (seconds, monotonic).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

from .base import Base, Command

log = logging.getLogger(__name__)


class SafeDriver:
    """Gate in front of a base: commands pass until :meth:`trip`, then only stops."""

    def __init__(self, base: Base) -> None:
        self.base = base
        self._lock = threading.Lock()
        self.tripped_reason: str | None = None
        self.stop_errors: list[str] = []

    @property
    def tripped(self) -> bool:
        return self.tripped_reason is not None

    def send(self, v: float, omega: float) -> Command | None:
        """Send (v m/s, omega rad/s) unless tripped; returns what went out (None if refused)."""
        with self._lock:
            if self.tripped_reason is not None:
                return None
            return self.base.send(v, omega)

    def trip(self, reason: str) -> bool:
        """Stop the base and refuse further commands; True on the first trip."""
        with self._lock:
            first = self.tripped_reason is None
            if first:
                self.tripped_reason = reason
            self._stop_locked()
            return first

    def stop(self) -> bool:
        """Send a stop now without tripping; never raises. True if it went out."""
        with self._lock:
            return self._stop_locked()

    def _stop_locked(self) -> bool:
        try:
            self.base.stop()
            return True
        except Exception as exc:  # the stop path must not raise: report and go on
            msg = f"{type(exc).__name__}: {exc}"
            self.stop_errors.append(msg)
            log.error("stop command failed: %s", msg)
            return False


class Watchdog:
    """Calls ``on_expire(reason)`` once when :meth:`feed` was not called for ``deadline`` s.

    :meth:`check` does the test synchronously (for tests with a fake clock);
    :meth:`start` runs it in a daemon thread every ``deadline / 5`` seconds.
    """

    def __init__(self, deadline: float, on_expire: Callable[[str], object],
                 clock: Callable[[], float] = time.monotonic,
                 poll: float | None = None) -> None:
        if not deadline > 0:
            raise ValueError(f"watchdog deadline must be > 0 s, got {deadline!r}")
        self.deadline = float(deadline)
        self.on_expire = on_expire
        self.clock = clock
        self.poll = float(poll) if poll is not None else min(0.05, self.deadline / 5.0)
        self._last_feed = clock()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.expired = threading.Event()
        self.reason: str | None = None
        self.max_gap = 0.0  # s, longest interval seen between feeds

    def feed(self) -> None:
        now = self.clock()
        with self._lock:
            gap = now - self._last_feed
            if gap > self.max_gap:
                self.max_gap = gap
            self._last_feed = now

    def check(self, now: float | None = None) -> bool:
        """Trip if the deadline passed; returns True when (now or before) expired."""
        if self.expired.is_set():
            return True
        now = self.clock() if now is None else now
        with self._lock:
            gap = now - self._last_feed
        if gap <= self.deadline:
            return False
        self.reason = (f"loop stalled: no iteration for {gap:.2f} s "
                       f"(deadline {self.deadline:.2f} s)")
        self.expired.set()
        try:
            self.on_expire(self.reason)
        except Exception:  # pragma: no cover - on_expire is SafeDriver.trip, which never raises
            log.exception("watchdog action failed")
        return True

    def start(self) -> "Watchdog":
        if self._thread is None:
            self.feed()
            self._thread = threading.Thread(target=self._run, name="stall-watchdog", daemon=True)
            self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self.poll):
            if self.check():
                return

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None
