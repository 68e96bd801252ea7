"""``lowres-nav run``: the live loop that drives a robot base from a camera.

::

    lowres-nav run --camera 0|/dev/videoN|FILE|FOLDER|sim:WORLD --base SPEC
                   [--config FILE] [--log DIR] [--duration S] [--rate HZ]

Per period (``1 / rate`` s, scheduled by absolute deadlines: ``next += period``,
so lateness never accumulates; overruns are counted and missed slots skipped):
check the exit conditions, take the newest camera frame (capture runs in its
own thread and never blocks the loop; the latest frame wins), step the
navigator, log the record, send the command to the base.

Safety on every path: a stop goes out at start and whenever the loop ends
(normal end, exception, SIGINT/SIGTERM, camera lost, base link lost); a
watchdog thread sends a stop when the loop stalls past ``--stall`` s. Every
command passes ``Base.send``, which turns NaN/inf into a stop and clamps to
the drive limits (counted in the summary).

Exit codes: 0 the run ended normally (``--duration`` reached, or a file or
folder camera ran out of frames); 2 usage or input error (nothing was driven);
3 a fault stopped the run (camera lost, base link lost, loop stalled, base send
failed, navigator or internal error) -- one line on stderr names it; 130 / 143
stopped by SIGINT / SIGTERM.

``--camera sim:WORLD`` renders the simulator's camera (the world's camera
profile, or ``sim:WORLD?camera=PROFILE``) at the robot's pose:
the simulated robot's true pose with ``--base sim``, otherwise the pose the
base reports (emulator encoders, MAVLink LOCAL_POSITION_NED/ATTITUDE, ...),
anchored at the world's start pose, and when the base reports none, the pose
integrated from the commands it was sent.
"""

from __future__ import annotations

import gc
import math
import signal
import sys
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, TextIO

import numpy as np

from .errors import InputError, UsageError
from .sources.cameras import EndOfStream, SimCameraSource, open_camera

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_FAULT = 3
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


@dataclass(frozen=True, slots=True)
class CapturedFrame:
    seq: int  # 1, 2, ... in capture order
    t: float  # s, clock() when captured
    image: np.ndarray


class CameraThread:
    """Runs ``source.grab()`` in a thread; :meth:`poll` returns the newest frame, never blocks.

    A device runs free (its ``read()`` paces it; the latest frame wins). A
    source with ``triggered = True`` (file, folder, simulator) grabs one frame
    per :meth:`trigger`, and only once the previous one was taken -- the loop
    triggers once per period, so each frame is ready by the next period and
    none is dropped.

    ``timeout`` (s): no new frame for that long means the camera is lost
    (``first_timeout`` s for the first frame, which may take a device longer).
    """

    def __init__(self, source, *, clock: Callable[[], float] = time.monotonic,
                 timeout: float = 1.0, first_timeout: float = 5.0) -> None:
        self.source = source
        self.clock = clock
        self.timeout = float(timeout)
        self.first_timeout = max(float(first_timeout), self.timeout)
        self._lock = threading.Lock()
        self._latest: CapturedFrame | None = None
        self._stop = threading.Event()
        self.ended = False
        self.error: str | None = None
        self.frames = 0
        self.failures = 0
        self._started_at: float | None = None
        self._thread: threading.Thread | None = None
        self.triggered = bool(getattr(source, "triggered", False))
        self._trigger = threading.Event()
        self._taken = 0  # seq of the newest frame poll() handed out

    def trigger(self) -> None:
        """Ask a triggered source for its next frame (no effect on a free-running device)."""
        self._trigger.set()

    def start(self) -> "CameraThread":
        self._started_at = self.clock()
        self._thread = threading.Thread(target=self._run, name="camera", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        period = None if self.triggered else getattr(self.source, "period", None)
        next_t = time.monotonic()
        while not self._stop.is_set():
            if self.triggered:
                self._trigger.wait(0.1)
                if not self._trigger.is_set():
                    continue
                self._trigger.clear()
                with self._lock:
                    if self._latest is not None and self._latest.seq > self._taken:
                        continue  # the last frame has not been taken yet: none is dropped
            try:
                img = self.source.grab()
            except EndOfStream:
                self.ended = True
                return
            except Exception as exc:
                self.error = f"camera error: {type(exc).__name__}: {exc}"
                return
            if img is not None:
                with self._lock:
                    self.frames += 1
                    self._latest = CapturedFrame(self.frames, self.clock(), img)
            else:
                self.failures += 1
                if period is None and not self.triggered:
                    self._stop.wait(0.01)  # a device that fails fast must not spin
            if period:
                next_t += period
                now = time.monotonic()
                if next_t < now - period:  # fell behind: skip, never accumulate lateness
                    next_t = now
                self._stop.wait(max(0.0, next_t - now))

    def poll(self, after_seq: int = 0) -> CapturedFrame | None:
        """The newest frame if it is newer than ``after_seq``, else ``None``."""
        with self._lock:
            f = self._latest
            if f is None or f.seq <= after_seq:
                return None
            self._taken = max(self._taken, f.seq)
            return f

    def lost(self, now: float | None = None) -> str | None:
        """Fault reason when the camera failed or went quiet, else ``None``."""
        if self.error:
            return self.error
        if self.ended:
            return None
        now = self.clock() if now is None else now
        with self._lock:
            last = self._latest.t if self._latest is not None else None
        if last is None:
            waited = now - (self._started_at if self._started_at is not None else now)
            if waited > self.first_timeout:
                return f"camera lost: no frame within {waited:.1f} s of starting"
            return None
        if now - last > self.timeout:
            return f"camera lost: no new frame for {now - last:.2f} s"
        return None

    def stop(self) -> None:
        self._stop.set()
        self._trigger.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)  # a hung device read stays behind (daemon)
        try:
            self.source.close()
        except Exception:  # pragma: no cover - best effort
            pass


# =============================================================================
# pose for the simulated camera
# =============================================================================

class CommandIntegrator:
    """Unicycle pose integrated from the commands a base was sent (m, rad)."""

    def __init__(self, base, pose: tuple[float, float, float],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.base = base
        self.clock = clock
        self.pose = list(pose)
        self._t = clock()

    def __call__(self) -> tuple[float, float, float]:
        now = self.clock()
        dt, self._t = max(0.0, now - self._t), now
        cmd = self.base.last_command
        if cmd is not None and dt > 0:
            x, y, th = self.pose
            mid = th + 0.5 * cmd.omega * dt
            self.pose = [x + cmd.v * math.cos(mid) * dt, y + cmd.v * math.sin(mid) * dt,
                         th + cmd.omega * dt]
        return tuple(self.pose)


class BasePose:
    """World pose of the robot for the simulated camera.

    The simulator's robot (``base.robot.true_pose``) when there is one; else the
    base's odometry, anchored so that its first reading is the world start pose;
    else the pose integrated from the commands sent.
    """

    def __init__(self, base, start_pose: tuple[float, float, float],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.base = base
        self.start = tuple(float(v) for v in start_pose)
        self._anchor = None
        self._integrator = CommandIntegrator(base, self.start, clock)
        self.source = "commands"

    def __call__(self) -> tuple[float, float, float]:
        robot = getattr(self.base, "robot", None)
        if robot is not None and hasattr(robot, "true_pose"):
            self.source = "truth"
            p = robot.true_pose
            return p.x, p.y, p.theta
        odo = self.base.odometry()
        if odo is None:
            return self._integrator()
        if self._anchor is None:
            self._anchor = (odo.x, odo.y, odo.theta)
            # start from wherever the command integration had got to
            self.start = tuple(self._integrator())
        self.source = "odometry"
        ax, ay, ath = self._anchor
        dx, dy = odo.x - ax, odo.y - ay
        c, s = math.cos(-ath), math.sin(-ath)
        rx, ry = c * dx - s * dy, s * dx + c * dy  # displacement in the anchor's frame
        sx, sy, sth = self.start
        c, s = math.cos(sth), math.sin(sth)
        return sx + c * rx - s * ry, sy + s * rx + c * ry, sth + (odo.theta - ath)


# =============================================================================
# the loop
# =============================================================================

@dataclass
class LoopResult:
    exit_code: int
    reason: str  # one line: why the loop ended
    kind: str  # "duration", "camera_end", "signal", "fault"
    frames: int = 0
    iterations: int = 0
    overruns: int = 0
    missed_slots: int = 0
    max_late_s: float = 0.0
    elapsed_s: float = 0.0
    frames_dropped: int = 0
    stop_sent: bool = True
    extra: dict[str, Any] = field(default_factory=dict)


class LiveLoop:
    """Fixed-rate control loop: camera -> navigator -> base, with every safety exit.

    ``navigator`` is any controller with ``step(frame, t)``, or, when it has a true
    ``needs_odometry`` attribute (teach and repeat), ``step(frame, t, odometry)`` with the
    base's latest :class:`firmware_bridge.base.Odometry` (``None`` when it reports none). A
    record with a non-empty ``finished`` ends the loop: ``"route end"`` normally (exit 0),
    anything else (a lost route) as a fault (exit 3); the stop goes out as on every exit.

    ``camera`` offers ``poll(after_seq)`` and ``lost(now)`` (and ``ended``) like
    :class:`CameraThread`; ``clock`` (s) and ``wait(seconds)`` are injectable for
    tests; ``stop_event`` is set by signal handlers (``signum`` attribute
    recorded by :func:`install_signal_handlers`).
    """

    def __init__(self, navigator, camera, base, *, rate_hz: float, duration: float | None = None,
                 log=None, clock: Callable[[], float] = time.monotonic,
                 wait: Callable[[float], Any] | None = None,
                 stop_event: threading.Event | None = None, stall_s: float | None = 0.5,
                 status: TextIO | None = None, status_interval: float = 0.25,
                 odometry_log=None, bag=None) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise UsageError(f"--rate must be a positive number of Hz, got {rate_hz!r}")
        if duration is not None and not (duration > 0):
            raise UsageError(f"--duration must be positive seconds, got {duration!r}")
        from firmware_bridge.safety import SafeDriver, Watchdog

        self.navigator = navigator
        self.camera = camera
        self.base = base
        self.period = 1.0 / rate_hz
        self.duration = duration
        self.log = log
        self.clock = clock
        self.stop_event = stop_event if stop_event is not None else threading.Event()
        self.wait = wait if wait is not None else self.stop_event.wait
        self.driver = SafeDriver(base)
        # an iteration may wait up to one period for its slot; a stall is lateness beyond that
        self.watchdog = (Watchdog(self.period + stall_s, self.driver.trip, clock)
                         if stall_s is not None else None)
        self.status = status
        self.status_interval = status_interval
        self.odometry_log = odometry_log  # OdometryLog: the base's pose at every frame
        self.bag = bag  # lowres_nav.baglog.BagLog: image, command, odometry, state per frame
        self.last_record = None
        self._with_odometry = bool(getattr(navigator, "needs_odometry", False))

    def _odometry(self):
        """The base's latest odometry for the controller (None if it cannot report)."""
        try:
            return self.base.odometry()
        except Exception:
            return None  # a base that cannot report is caught by healthy() next period

    # ------------------------------------------------------------------
    def _base_fault(self) -> str | None:
        try:
            ok = self.base.healthy()
        except Exception as exc:
            return f"base link lost: health check failed: {type(exc).__name__}: {exc}"
        if ok:
            return None
        robot = getattr(self.base, "robot", None)
        if robot is not None and getattr(robot, "collided", False):
            return "simulated robot collided with a wall"
        reason = getattr(self.base, "fault", None)
        return f"base link lost: {reason or 'base reports unhealthy'}"

    def _log_odometry(self, t0: float) -> None:
        try:
            o = self.base.odometry()
        except Exception:
            return  # a base that cannot report is caught by healthy() next period
        if o is None:
            return
        if self.odometry_log is not None:
            self.odometry_log.write(o.t - t0, o.x, o.y, o.theta, o.v_left, o.v_right)
        if self.bag is not None:
            self.bag.write_odometry(o.t - t0, o.x, o.y, o.theta, o.v_left, o.v_right)

    def run(self) -> LoopResult:
        res = LoopResult(EXIT_FAULT, "", "fault")
        self.driver.stop()  # a stop goes out first
        t0 = self.clock()
        next_t = t0
        last_seq = 0
        v = omega = 0.0
        last_adv = t0
        next_status = t0
        try:
            if self.watchdog is not None:
                self.watchdog.start()
            while True:
                now = self.clock()
                # -- exit conditions ------------------------------------------
                if self.stop_event.is_set():
                    signum = getattr(self.stop_event, "signum", None)
                    name = signal.Signals(signum).name if signum else "stop request"
                    res.exit_code = EXIT_SIGNAL.get(signum, 130) if signum else EXIT_OK
                    res.kind, res.reason = "signal", f"stopped by {name}"
                    break
                if self.watchdog is not None and self.watchdog.expired.is_set():
                    res.kind, res.reason = "fault", self.watchdog.reason
                    break
                if self.duration is not None and now - t0 >= self.duration:
                    res.exit_code, res.kind = EXIT_OK, "duration"
                    res.reason = f"duration {self.duration:g} s reached"
                    break
                lost = self.camera.lost(now)
                if lost:
                    res.kind, res.reason = "fault", lost
                    break
                fault = self._base_fault()
                if fault:
                    res.kind, res.reason = "fault", fault
                    break
                # -- simulated physics runs in real time -----------------------
                advance = getattr(self.base, "advance", None)
                if advance is not None:
                    advance(max(0.0, now - last_adv))
                    last_adv = now
                # -- newest frame -> navigator ---------------------------------
                frame = self.camera.poll(last_seq)
                trigger = getattr(self.camera, "trigger", None)
                if trigger is not None:
                    trigger()  # a triggered source prepares the next period's frame
                if frame is not None:
                    if last_seq and frame.seq > last_seq + 1:
                        res.frames_dropped += frame.seq - last_seq - 1
                    last_seq = frame.seq
                    try:
                        if self._with_odometry:
                            rec = self.navigator.step(frame.image, frame.t - t0, self._odometry())
                        else:
                            rec = self.navigator.step(frame.image, frame.t - t0)
                    except Exception as exc:
                        raise _Fault(f"navigator failed on frame {res.frames}: "
                                     f"{type(exc).__name__}: {exc}") from exc
                    self.last_record = rec
                    res.frames += 1
                    if self.log is not None:
                        self.log.write(rec)
                    if self.odometry_log is not None or self.bag is not None:
                        self._log_odometry(t0)
                    if self.bag is not None:
                        self.bag.write(rec, getattr(self.navigator, "last_image", None))
                    v, omega = rec.v, rec.omega
                    finished = getattr(rec, "finished", "")
                    if finished:  # the controller is done: stop (in finally) and say why
                        if finished == "route end":
                            res.exit_code, res.kind = EXIT_OK, "route_end"
                            res.reason = "route end reached"
                        else:
                            res.exit_code, res.kind, res.reason = EXIT_FAULT, "fault", finished
                        break
                elif getattr(self.camera, "ended", False):
                    res.exit_code, res.kind = EXIT_OK, "camera_end"
                    res.reason = f"camera ran out of frames after {res.frames}"
                    break
                # -- command (every period, so base watchdogs stay fed) --------
                from firmware_bridge.base import BaseError

                try:
                    self.driver.send(v, omega)
                except BaseError as exc:
                    raise _Fault(f"base send failed: {exc}") from exc
                if self.watchdog is not None:
                    self.watchdog.feed()
                res.iterations += 1
                if self.status is not None and now >= next_status:
                    next_status = now + self.status_interval
                    self._print_status(now - t0, res)
                # -- absolute-deadline scheduling ------------------------------
                next_t += self.period
                now = self.clock()
                late = now - next_t
                if late > 0:
                    res.overruns += 1
                    res.max_late_s = max(res.max_late_s, late)
                    if late >= self.period:  # skip the slots we missed entirely
                        skip = int(late // self.period)
                        res.missed_slots += skip
                        next_t += skip * self.period
                delay = next_t - self.clock()
                if delay > 0:
                    self.wait(delay)
        except _Fault as exc:
            res.exit_code, res.kind, res.reason = EXIT_FAULT, "fault", str(exc)
            res.extra["traceback"] = "".join(traceback.format_exception(exc.__cause__ or exc))
        except Exception as exc:
            res.exit_code, res.kind = EXIT_FAULT, "fault"
            res.reason = f"internal error: {type(exc).__name__}: {exc}"
            res.extra["traceback"] = traceback.format_exc()
        finally:
            self.driver.trip(res.reason or "loop ended")  # stop, and refuse any later command
            res.stop_sent = not self.driver.stop_errors
            if self.watchdog is not None:
                self.watchdog.stop()
            res.elapsed_s = self.clock() - t0
            if self.status is not None:
                self._print_status(res.elapsed_s, res)
                self.status.write("\n")
                self.status.flush()
        return res

    def _print_status(self, t: float, res: LoopResult) -> None:
        rec = self.last_record
        mode = rec.mode if rec is not None else "-"
        cmd = self.base.last_command
        v = cmd.v if cmd is not None else 0.0
        w = cmd.omega if cmd is not None else 0.0
        fps = res.frames / t if t > 0 else 0.0
        base_ok = "ok" if self.base.healthy() else "LOST"
        self.status.write(f"\rrun {t:7.1f} s  frame {res.frames:6d}  {mode:<15s} v {v:+.2f} m/s  "
                          f"omega {w:+.2f} rad/s  {fps:5.1f} fps  overruns {res.overruns}  "
                          f"base {base_ok}  ")
        self.status.flush()


class _Fault(Exception):
    """A known fault; its message is the one-line reason."""


def install_signal_handlers(stop_event: threading.Event):
    """SIGINT/SIGTERM set ``stop_event`` (and ``stop_event.signum``); returns a restore function."""
    old = {}

    def handler(signum, frame):
        stop_event.signum = signum
        stop_event.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, handler)
        except ValueError:  # not in the main thread
            pass

    def restore() -> None:
        for sig, h in old.items():
            signal.signal(sig, h)

    return restore


# =============================================================================
# the command
# =============================================================================

def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="drive a robot base live from a camera",
        description="Run the navigator live: camera -> navigator -> robot base, at a fixed rate. "
                    "Exit codes: 0 normal end, 2 usage error, 3 fault (one line says which), "
                    "130/143 SIGINT/SIGTERM.")
    p.add_argument("--camera", required=True, metavar="SRC",
                   help="0 | /dev/videoN | video FILE | image FOLDER | sim:WORLD[?camera=PROFILE] | "
                        "ros2:/TOPIC[?type=image|compressed&domain=0]")
    p.add_argument("--base", required=True, metavar="SPEC",
                   help="can:<interface>:<channel>[?protocol=odrive|twist&left=0&right=1&...] | "
                        "mavlink:<connection>[?sysid=255&target=1&signing_key=FILE&...] | "
                        "ros2:/cmd_vel[?odom=/odom&domain=0] | sim | record")
    p.add_argument("--config", metavar="FILE", help="navigator config (TOML)")
    p.add_argument("--log", metavar="DIR", default="out/run",
                   help="write DIR/frames.csv and DIR/summary.json (default %(default)s)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="loop rate (default: the config's frame_rate_hz, 30)")
    p.add_argument("--camera-timeout", type=float, default=1.0, metavar="S",
                   help="camera lost after S seconds without a new frame (default %(default)s; "
                        "at least two loop periods)")
    p.add_argument("--stall", type=float, default=0.5, metavar="S",
                   help="watchdog: stop the base when an iteration is more than S seconds "
                        "late (default %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    from .cli import add_log_bag_option

    add_log_bag_option(p)
    tr = p.add_argument_group("teach and repeat")
    what = tr.add_mutually_exclusive_group()
    what.add_argument("--teach", metavar="ROUTE_DIR",
                      help="record the navigator's drive as a teach-and-repeat route")
    what.add_argument("--repeat", metavar="ROUTE_DIR",
                      help="repeat a taught route instead of running the navigator; the run "
                           "ends at the route's end (exit 0) or when the route is lost (exit 3)")
    tr.add_argument("--corrections", default="full", choices=("full", "no-lateral", "heading",
                                                              "replay"),
                    help="repeat: which corrections run (default full)")
    nw = p.add_argument_group("routes on path networks (docs/networks.md)")
    nw.add_argument("--route", metavar="L,F,R",
                    help="take these branches at the junctions (L/F/R); the robot stops 3 m "
                         "after the last one")
    nw.add_argument("--route-model", metavar="MODEL",
                    help="a per-route classifier (lowres-nav route train): its action per "
                         "frame goes into frames.csv; without --route it chooses the branches")
    nw.add_argument("--side-percept", choices=("learned", "step"), default="learned",
                    help="the follower's side-opening percept: the floor-wall boundary "
                         "learned for a 64 deg camera 0.40 m up pitched 12 deg, or the "
                         "strongest log-grey drop, for another camera (default learned)")
    tr.add_argument("--hfov", type=float, metavar="DEG",
                    help="teach: the camera's horizontal field of view (default: the sim "
                         "world's, else 64)")
    p.set_defaults(func=cmd_run)


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be a positive number, got {value!r}")


def cmd_run(args) -> int:
    """``lowres-nav run``; returns the exit code (see the module docstring)."""
    from firmware_bridge import BaseError, open_base, parse_spec
    from firmware_bridge.kinematics import DriveConfig

    from .config import NavigatorConfig, load_config
    from .navigator import Navigator
    from .runlog import OdometryLog, RunLog

    for name in ("duration", "rate", "camera_timeout", "stall"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    config = load_config(args.config) if args.config else NavigatorConfig()
    rate = args.rate if args.rate is not None else config.frame_rate_hz
    period = 1.0 / rate
    stream = None if args.quiet else sys.stderr

    stop_event = threading.Event()
    restore_signals = install_signal_handlers(stop_event)  # kept until the base is closed
    base = camera = log = result = pose = odo_log = bag = recorder = None
    teach, repeat = getattr(args, "teach", None), getattr(args, "repeat", None)
    try:
        source = open_camera(args.camera, period)
        world = getattr(source, "world", None)
        if world is not None:  # the simulated camera's lens is known: tell the navigator
            config = config.replace(camera_hfov_deg=source.renderer.camera.hfov_deg)
        record_type = None
        if repeat:
            from .repeat import RepeatConfig, RepeatController, RepeatRecord, load_route

            route = load_route(repeat, expect_size=(32, 24))
            recording = getattr(source, "recording", None)
            sees = "events" if getattr(recording, "kind", None) == "events" else "frames"
            if route.sensor_kind != sees:  # event frames never match camera frames
                raise InputError(f"route {repeat} was taught with "
                                 f"{'an event camera' if sees == 'frames' else 'a frame camera'}"
                                 f" ({route.representation} keyframes) but --camera "
                                 f"{args.camera} gives {sees}")
            navigator = RepeatController(route, RepeatConfig.named(args.corrections),
                                         kernel=config.kernel)  # the navigator config's rule
            record_type = RepeatRecord
        else:
            navigator = Navigator(config)
        # before the base is opened (a base's watchdog would trip during a cache load) and
        # before the camera's first frame
        _warm_up(navigator, stream)
        route, route_model = getattr(args, "route", None), getattr(args, "route_model", None)
        if route is not None or route_model is not None:
            if repeat or teach:
                raise UsageError("--route/--route-model do not go with --teach/--repeat")
            from .network import FollowerConfig, RouteFollower, RouteRecord, parse_route
            from .network.classifier import load_model

            side = getattr(args, "side_percept", None) or "learned"
            navigator = RouteFollower(navigator, parse_route(route) if route else [],
                                      config=FollowerConfig(side_percept=side),
                                      model=load_model(route_model) if route_model else None)
            record_type = RouteRecord
        # a frame per period at most: a slow loop must not look like a lost camera
        camera = CameraThread(source, timeout=max(args.camera_timeout, 2.0 * period))
        try:
            parsed = parse_spec(args.base)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        overrides, drive = {}, None
        if parsed.scheme == "sim" and world is not None and "world" not in parsed.given:
            overrides["world"] = world  # --base sim drives the camera's world
        if parsed.scheme != "sim":
            # robot geometry and limits: the --config file's [drive] table, else the sim
            # world's robot, else the defaults
            drive = _drive_from_config(args.config)
            if drive is None:
                drive = DriveConfig(**world.drive) if world is not None else DriveConfig()
        if teach:
            from .repeat import TeachingController, TeachRecorder

            hfov = args.hfov or (world.camera.hfov_deg if world is not None else 64.0)
            recorder = TeachRecorder(teach, hfov_deg=hfov,
                                     source={"kind": "run", "camera": args.camera,
                                             "base": args.base})
            navigator = TeachingController(navigator, recorder)
        log = RunLog(args.log, record_type=record_type) if record_type else RunLog(args.log)
        odo_log = OdometryLog(log.out_dir / "odometry.csv")
        if getattr(args, "log_bag", None):
            from .baglog import BagLog

            # stamped on the wall clock from the start of the run
            bag = BagLog(args.log_bag, origin_s=time.time(), drive=drive)
        try:
            base = open_base(args.base, drive, **overrides)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        except BaseError as exc:
            raise UsageError(f"cannot open base: {exc}") from None
        if isinstance(source, SimCameraSource):
            pose = BasePose(base, world.start_pose)
            source.pose = pose
        loop = LiveLoop(navigator, camera, base, rate_hz=rate, duration=args.duration,
                        log=log, stop_event=stop_event, stall_s=args.stall, status=stream,
                        odometry_log=odo_log, bag=bag)
        camera.start()
        result = loop.run()
    finally:
        # every way out: stop and close the base, stop the camera, write the summary
        close_error = _close_base(base) if base is not None else None
        if camera is not None:
            camera.stop()
        if odo_log is not None:
            odo_log.close()
        bag_summary = bag.close() if bag is not None else None
        if log is not None and result is None:
            log.close({"command": "run", "base": args.base, "exit_code": EXIT_FAULT,
                       "stop_reason": "error before the loop could run", "fault": None})
        restore_signals()

    if close_error and result.exit_code == EXIT_OK:
        result.exit_code, result.kind = EXIT_FAULT, "fault"
        result.reason = f"base close failed: {close_error}"
    extra = _summary_extra(args, rate, result, base, camera, pose)
    if bag_summary is not None:
        extra["log_bag"] = bag_summary
    if recorder is not None:
        extra["teach"] = _finish_teach(recorder)
    if repeat:
        extra["route"] = str(repeat)
    elif odo_log.rows >= 2 and log.frames >= 2:
        from .mapping import finish_run

        extra["map"] = finish_run(log.out_dir).get("map")
    log.close(extra)
    if getattr(args, "debug", False) and "traceback" in result.extra:
        sys.stderr.write(result.extra["traceback"])
    if result.kind == "fault":
        print(f"lowres-nav: fault: {result.reason}", file=sys.stderr)
    else:
        print(f"lowres-nav: run ended: {result.reason}; {result.frames} frames in "
              f"{result.elapsed_s:.1f} s, {result.overruns} overruns -> {log.summary_path}",
              file=sys.stderr)
    return result.exit_code


def _warm_up(navigator, stream) -> None:
    """Compile or load the navigator's fused kernel (lowres_nav.kernel) now, so that the
    first camera frame's step takes its usual time (a cache load is about a second, a
    first compile tens of seconds: many camera periods). Controllers wrapping a
    navigator (teach) are looked through; those without one have nothing to warm."""
    nav = getattr(navigator, "navigator", navigator)
    warm = getattr(nav, "warm_up", None)
    if warm is not None:
        spent = warm()
        if stream is not None and getattr(nav, "kernel", "numpy") == "numba":
            print(f"lowres-nav: percepts on the numba kernel, ready in "
                  f"{spent['import_s'] + spent['compile_or_load_s']:.2f} s", file=stream)
    # what the imports and the warm-up made (some 115,000 objects with numba loaded) is
    # never scanned by the garbage collector again: a full collection in the loop took
    # 110 ms with them, 0.004 ms without (docs/performance.md)
    gc.freeze()


def _finish_teach(recorder) -> dict[str, Any]:
    """Write the taught route (whatever way the loop ended); a route-less teach is reported."""
    from .errors import InputError

    try:
        route = recorder.finish()
    except InputError as exc:
        print(f"lowres-nav: teach: no route saved: {exc}", file=sys.stderr)
        return {"route": None, "error": str(exc)}
    kb = route.size_bytes() / 1024.0
    print(f"lowres-nav: taught {len(route.keyframes)} keyframes over {route.length_m:.2f} m "
          f"-> {recorder.folder}", file=sys.stderr)
    return {"route": str(recorder.folder), "keyframes": len(route.keyframes),
            "length_m": round(route.length_m, 3), "size_kb": round(kb, 1)}


def _drive_from_config(path):
    if not path:
        return None
    from firmware_bridge.kinematics import load_drive_config

    try:
        return load_drive_config(path)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _close_base(base) -> str | None:
    try:
        base.close()
        return None
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"


def _summary_extra(args, rate: float, res: LoopResult, base, camera: CameraThread,
                   pose: BasePose | None) -> dict[str, Any]:
    odo = None
    try:
        o = base.odometry()
        odo = asdict(o) if o is not None else None
    except Exception:
        pass
    cmd = base.last_command
    cam = {"source": args.camera, "frames_captured": camera.frames,
           "grab_failures": camera.failures, "frames_dropped": res.frames_dropped}
    skipped = getattr(camera.source, "skipped", None)
    if skipped:
        cam["unreadable"] = [{"name": n, "reason": r} for n, r in skipped[:100]]
    return {
        "command": "run",
        "base": args.base,
        "base_scheme": getattr(base, "scheme", "?"),
        "rate_hz": rate,
        "exit_code": res.exit_code,
        "stop_reason": res.reason,
        "stop_kind": res.kind,
        "fault": res.reason if res.kind == "fault" else None,
        "stop_sent": res.stop_sent,
        "elapsed_s": round(res.elapsed_s, 4),
        "loop": {"iterations": res.iterations, "overruns": res.overruns,
                 "missed_slots": res.missed_slots, "max_late_s": round(res.max_late_s, 6)},
        "camera": cam,
        "camera_pose_source": pose.source if pose is not None else None,
        "safety": asdict(base.safety),
        "drive": asdict(base.drive) if getattr(base, "drive", None) is not None else None,
        "last_command": asdict(cmd) if cmd is not None else None,
        "odometry_final": odo,
    }
