"""Teach: record a route from frames, odometry and the commands that drove the robot.

:class:`TeachRecorder` is fed once per frame (from the simulator, the live loop or a
recorded folder) and decides the keyframes by the :class:`~.route.KeyframeRule`. The
command given on frame ``i`` drives the base until frame ``i + 1``, so the odometry change
seen on frame ``i + 1`` is booked to the command of frame ``i``.

:func:`teach_from_folder` makes a route from any recorded folder with images and an
``odometry.csv`` (``t,x,y,theta,...``; interpolated at the frame times). The commands
come from a ``frames.csv`` beside the images when there is one (a replay or run log with
one row per image), otherwise from the odometry's own velocities.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import InputError
from ..metrics import downsample
from .route import TEACH_CSV, Keyframe, KeyframeRule, Route

#: image representations: name -> function (any-size frame) -> (24, 32) uint8
#: ("events": the event frame the navigator steps on, already 32x24 with the default
#: ``bin`` binning; an ``area``-binned sensor-size one is area-downsampled like a picture)
ENCODERS: dict[str, Callable[[np.ndarray], np.ndarray]] = {"intensity": downsample,
                                                           "events": downsample}
#: a command with |v| and |omega| below these counts as standing still (m/s, rad/s)
STILL_V, STILL_OMEGA = 1e-3, 1e-3


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class TeachRecorder:
    """Builds a route frame by frame; :meth:`finish` writes the folder.

    ``add(frame, t, pose, v, omega)``: ``frame`` any-size grey/BGR uint8 image, ``t`` s,
    ``pose`` the odometry (anything with ``x``, ``y`` (m), ``theta`` (rad), or a tuple),
    ``v`` (m/s) and ``omega`` (rad/s) the command sent after this frame.
    """

    def __init__(self, folder: str | Path | None, rule: KeyframeRule | None = None, *,
                 representation: str = "intensity", hfov_deg: float = 64.0,
                 source: dict[str, Any] | None = None,
                 sensor: dict[str, Any] | None = None) -> None:
        if representation not in ENCODERS:
            raise InputError(f"unknown image representation {representation!r} "
                             f"(known: {', '.join(ENCODERS)})")
        self.folder = Path(folder) if folder is not None else None
        self.rule = rule if rule is not None else KeyframeRule()
        self.representation = representation
        self.encode = ENCODERS[representation]
        self.sensor = sensor
        self.hfov_deg = float(hfov_deg)
        self.source = dict(source or {})
        self.keyframes: list[Keyframe] = []
        self.images: list[np.ndarray] = []
        self.frames: list[tuple] = []  # teach.csv rows
        self._n = 0
        self._prev: tuple[float, float, float, float] | None = None  # t, x, y, theta
        self._prev_cmd = (0.0, 0.0)
        self._along = 0.0
        self._route = 0.0
        self._reset_acc()

    def _reset_acc(self) -> None:
        self._ds = self._dth = self._dur = self._moving = self._vint = self._wint = 0.0

    def add(self, frame: np.ndarray, t: float, pose, v: float, omega: float, *,
            encoded: np.ndarray | None = None) -> Keyframe | None:
        """Feed one frame; returns the new keyframe when this frame became one.

        ``encoded``: the frame already in the route's representation (e.g. the navigator's
        32x24 working image), to save encoding it again.
        """
        x, y, th = _xyt(pose)
        img = self.encode(frame) if encoded is None else encoded
        made = None
        if self._prev is None:
            made = self._keyframe(img, t, x, y, th)
        else:
            pt, px, py, pth = self._prev
            dt = max(0.0, t - pt)
            dx, dy = x - px, y - py
            dth = _wrap(th - pth)
            mid = pth + 0.5 * dth
            step = math.hypot(dx, dy)
            if dx * math.cos(mid) + dy * math.sin(mid) < 0:
                step = -step
            pv, pw = self._prev_cmd
            self._ds += step
            self._dth += dth
            self._dur += dt
            if abs(pv) > STILL_V or abs(pw) > STILL_OMEGA:
                self._moving += dt
            self._vint += pv * dt
            self._wint += pw * dt
            self._along += step
            self._route += abs(step) + self.rule.rotation_weight_m_per_rad * abs(dth)
            if abs(self._ds) >= self.rule.spacing_m or abs(self._dth) >= self.rule.spacing_rad:
                made = self._keyframe(img, t, x, y, th)
        self._prev = (t, x, y, th)
        self._prev_cmd = (float(v), float(omega))
        self._last_img = img
        self.frames.append((self._n, t, x, y, th, float(v), float(omega), len(self.keyframes) - 1))
        self._n += 1
        return made

    def _keyframe(self, img: np.ndarray, t: float, x: float, y: float, th: float) -> Keyframe:
        dur = self._dur
        kf = Keyframe(index=len(self.keyframes), t=float(t), x=float(x), y=float(y),
                      theta=float(th), along_m=self._along, route_m=self._route, ds_m=self._ds,
                      dtheta_rad=self._dth, duration_s=dur, moving_s=self._moving,
                      v_cmd=self._vint / dur if dur > 0 else 0.0,
                      omega_cmd=self._wint / dur if dur > 0 else 0.0, frame=self._n)
        self.keyframes.append(kf)
        self.images.append(img.copy())
        self._reset_acc()
        return kf

    def route(self) -> Route:
        """The route so far, with the last frame as a final keyframe if it moved since."""
        kfs, imgs = list(self.keyframes), list(self.images)
        if self._prev is not None and kfs and kfs[-1].frame != self._n - 1 and (
                abs(self._ds) >= 0.02 or abs(self._dth) >= math.radians(1.0)):
            t, x, y, th = self._prev
            dur = self._dur
            kfs.append(Keyframe(len(kfs), t, x, y, th, self._along, self._route, self._ds,
                                self._dth, dur, self._moving,
                                self._vint / dur if dur > 0 else 0.0,
                                self._wint / dur if dur > 0 else 0.0, self._n - 1))
            imgs.append(self._last_img.copy())
        h, w = (imgs[0].shape if imgs else (24, 32))
        images = np.stack(imgs) if imgs else np.zeros((0, h, w), np.uint8)
        src = dict(self.source, frames=self._n)
        return Route(kfs, images, self.rule, self.representation, self.hfov_deg, src,
                     sensor=self.sensor)

    def finish(self) -> Route:
        """Write the route folder (and teach.csv); returns the route. Empty: InputError."""
        route = self.route()
        if self.folder is None:
            return route
        if len(route.keyframes) < 2:
            raise InputError(f"teach recorded {self._n} frames but the robot never moved "
                             f"{self.rule.spacing_m} m: no route to save in {self.folder}")
        route.save(self.folder)
        with open(self.folder / TEACH_CSV, "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(("frame", "t", "x", "y", "theta", "v_cmd", "omega_cmd", "keyframe"))
            for r in self.frames:
                wr.writerow([repr(v) if isinstance(v, float) else v for v in r])
        return route


def _xyt(pose) -> tuple[float, float, float]:
    if hasattr(pose, "x"):
        return float(pose.x), float(pose.y), float(pose.theta)
    x, y, th = pose
    return float(x), float(y), float(th)


class TeachingController:
    """A navigator (``step(frame, t)``) that also records the route it drives.

    ``step(frame, t, odometry)`` runs the navigator, feeds the recorder the frame, the
    odometry and the command, and returns the navigator's record unchanged. The live
    loop and the simulator call it like any odometry-aware controller.
    """

    needs_odometry = True

    def __init__(self, navigator, recorder: TeachRecorder) -> None:
        self.navigator = navigator
        self.recorder = recorder
        self.finished = ""

    def step(self, frame: np.ndarray, t: float, odometry) -> Any:
        rec = self.navigator.step(frame, t)
        if odometry is not None:
            small = getattr(self.navigator, "last_image", None)
            # the navigator's 32x24 image is the route's encoding of either representation
            same = small is not None
            self.recorder.add(frame, t, odometry, rec.v, rec.omega,
                              encoded=small if same else None)
        return rec


# ---------------------------------------------------------------------------
# from a recorded folder
# ---------------------------------------------------------------------------
def teach_from_folder(folder: str | Path, out: str | Path, rule: KeyframeRule | None = None, *,
                      hfov_deg: float = 64.0, fps: float | None = None) -> Route:
    """A route from a folder of images with ``odometry.csv`` (and optionally frames.csv).

    Frame times: ``times.txt`` in the folder, else ``fps`` (default 30 Hz). The odometry
    is interpolated at the frame times. Commands: the ``v`` and ``omega`` columns of a
    ``frames.csv`` in the folder with one row per image, else the odometry's velocity
    (finite differences), which is what drove the base when the commands are unknown.
    """
    from ..mapping.odometry import load_run_odometry
    from ..sources import ODOMETRY_NAME, TIMES_NAME, open_source, read_times

    folder = Path(folder)
    source = open_source(folder)
    if source.kind != "folder":
        raise InputError(f"{folder}: teach needs a folder of images with {ODOMETRY_NAME}")
    if not (folder / ODOMETRY_NAME).is_file():
        raise InputError(f"{folder}: no {ODOMETRY_NAME} (t,x,y,theta,...) beside the images; "
                         "teach needs the odometry of the drive")
    n = len(source.files)
    if (folder / TIMES_NAME).is_file():
        times = np.asarray(read_times(folder / TIMES_NAME), dtype=float)
        if len(times) < n:
            raise InputError(f"{folder / TIMES_NAME} has {len(times)} entries for {n} images")
        times = times[:n]
        basis = TIMES_NAME
    else:
        rate = 30.0 if fps is None else float(fps)
        times = np.arange(n) / rate
        basis = f"{rate:g} Hz"
    # load_run_odometry prefers trajectory.csv; a recorded sequence has odometry.csv only
    odo = load_run_odometry(folder, times).raw
    cmd_v, cmd_w, cmd_source = _commands(folder, times, odo, n)
    rec = TeachRecorder(out, rule, hfov_deg=hfov_deg,
                        source={"kind": "folder", "path": str(folder), "time_basis": basis,
                                "commands": cmd_source})
    for i, (name, frame, reason) in enumerate(source.frames(jobs=1)):
        if frame is None:
            continue  # an unreadable image: its odometry still counts at the next frame
        rec.add(frame, float(times[i]), (odo.x[i], odo.y[i], odo.theta[i]),
                cmd_v[i], cmd_w[i])
    if rec._n == 0:
        raise InputError(f"none of the {n} images in {folder} could be decoded")
    return rec.finish()


def _has_frames_csv(folder: Path, n: int) -> bool:
    path = folder / "frames.csv"
    if not path.is_file():
        return False
    with open(path, newline="", encoding="utf-8") as fh:
        return sum(1 for _ in fh) - 1 == n


def _commands(folder: Path, times: np.ndarray, odo, n: int
              ) -> tuple[np.ndarray, np.ndarray, str]:
    if _has_frames_csv(folder, n):
        from ..runlog import read_frames_csv

        cols = read_frames_csv(folder / "frames.csv")
        if "v" in cols and "omega" in cols:
            return np.nan_to_num(cols["v"]), np.nan_to_num(cols["omega"]), "frames.csv"
    # velocities from the odometry: the command of frame i moved the base to frame i + 1
    dt = np.diff(times)
    dt[dt <= 0] = np.inf
    dx, dy = np.diff(odo.x), np.diff(odo.y)
    dth = np.diff(odo.theta)
    mid = odo.theta[:-1] + 0.5 * dth
    ds = dx * np.cos(mid) + dy * np.sin(mid)
    v = np.append(ds / dt, 0.0)
    w = np.append(dth / dt, 0.0)
    return v, w, "odometry velocity"


# ---------------------------------------------------------------------------
# from an event recording
# ---------------------------------------------------------------------------
def _odometry_at(path: Path, times: np.ndarray):
    """An ``odometry.csv``-style file (t,x,y,theta,...) interpolated at ``times`` (s)."""
    from ..mapping.odometry import Path2D, _interp, read_odometry_samples

    if not path.is_file():
        raise InputError(f"odometry file not found: {path}")
    t, x, y, th = read_odometry_samples(path)
    if t[-1] < times[0] or t[0] > times[-1]:
        raise InputError(f"{path}: odometry times {t[0]:.3f}..{t[-1]:.3f} s do not overlap the "
                         f"event frames' {times[0]:.3f}..{times[-1]:.3f} s (one clock for both)")
    return Path2D(_interp(times, t, x), _interp(times, t, y), _interp(times, t, th))


def teach_from_events(path: str | Path, out: str | Path, rule: KeyframeRule | None = None, *,
                      odometry: str | Path | None = None, hfov_deg: float | None = None,
                      fps: float | None = None, sensor_size: tuple[int, int] | None = None,
                      bad_events: str = "error", frames=None) -> Route:
    """An ``events`` route from an event recording (a file :func:`~lowres_nav.events.io.
    read_events` reads, or a folder holding one, e.g. ``sim --sensor events --record``'s
    ``sequence/``) and the odometry of the same drive.

    Odometry: ``odometry`` (a CSV ``t,x,y,theta,...`` on the events' clock, s), else
    ``odometry.csv`` beside the recording; without either this is an ``InputError``: a
    route places its keyframes by odometry distance and replays the taught motion from
    it, and an event stream alone has neither. Frame times: ``times.txt`` beside the
    recording when there is one (the simulator's frame times), else ``fps`` (default 30)
    from the first event. Each frame is the event frame of the stream up to that instant
    (``frames``: a :class:`~lowres_nav.events.frames.FrameSpec`, default the simulator's),
    exactly as the simulated event sensor gives it. Commands: the odometry's velocities.
    ``hfov_deg``: the lens's field of view (default: the recording's ``events.json``
    sidecar, else 64).
    """
    from ..events.core import US
    from ..events.frames import EventFramer, FrameSpec
    from ..sources import ODOMETRY_NAME, TIMES_NAME, open_source, read_times

    path = Path(path)
    source = open_source(path, sensor_size=sensor_size, bad_events=bad_events)
    if source.kind != "events":
        raise InputError(f"{path}: not an event recording")
    stream = source.events
    ev = stream.file.events
    if len(ev) == 0:
        raise InputError(f"{stream.path}: no events")
    folder = stream.path.parent
    odo_path = Path(odometry) if odometry is not None else folder / ODOMETRY_NAME
    if odometry is None and not odo_path.is_file():
        raise InputError(f"{stream.path}: no odometry for this recording (no {ODOMETRY_NAME} "
                         "beside it; give --odometry FILE with t,x,y,theta): a route needs "
                         "the drive's odometry to place its keyframes and replay its motion")
    if (folder / TIMES_NAME).is_file() and fps is None:
        times = np.asarray(read_times(folder / TIMES_NAME), dtype=float)
        basis = TIMES_NAME
    else:
        rate = 30.0 if fps is None else float(fps)
        if not (math.isfinite(rate) and rate > 0):
            raise InputError(f"--fps must be a positive number, got {fps!r}")
        stream.period_s = 1.0 / rate
        times = stream.frame_ends().astype(float) / US
        basis = f"{rate:g} Hz from the first event"
    if len(times) < 2:
        raise InputError(f"{stream.path}: fewer than two frame times")
    odo = _odometry_at(odo_path, times)
    cmd_v, cmd_w, cmd_source = _commands(folder if odometry is None else odo_path.parent,
                                         times, odo, len(times))
    meta = dict(getattr(stream.file, "meta", None) or {})
    if frames is None and isinstance(meta.get("frames"), dict):  # the recording's own settings
        known = set(FrameSpec.__dataclass_fields__)
        given = {k: v for k, v in meta["frames"].items() if k in known}
        if "size" in given:
            given["size"] = tuple(given["size"])
        try:
            frames = FrameSpec(**given)
        except (TypeError, ValueError):
            frames = None
    spec = (frames or FrameSpec()).check()
    sens = meta.get("sensor") if isinstance(meta.get("sensor"), dict) else {}
    hfov = float(hfov_deg if hfov_deg is not None else sens.get("hfov_deg", 64.0))
    w, h = stream.file.sensor_size
    rec = TeachRecorder(out, rule, representation="events", hfov_deg=hfov,
                        sensor={"kind": "events", "sensor": sens.get("name", "recording"),
                                "width": int(w), "height": int(h), "frames": spec.as_dict(),
                                "preroll_s": 0.0},
                        source={"kind": "event recording", "path": str(stream.path),
                                "odometry": str(odo_path), "time_basis": basis,
                                "commands": cmd_source, "events": int(len(ev))})
    framer = EventFramer(spec, (w, h))
    # the frame for the instant t holds the events up to it (as EventSensor.capture: +1 us)
    ends = np.round(times * US).astype(np.int64) + 1
    cuts = np.searchsorted(ev.t, ends, side="left")
    start = 0
    for i, (t_end, stop) in enumerate(zip(ends.tolist(), cuts.tolist())):
        framer.push(ev[start:stop])
        start = max(start, stop)
        rec.add(framer.frame(t_end), float(times[i]), (odo.x[i], odo.y[i], odo.theta[i]),
                cmd_v[i], cmd_w[i])
    return rec.finish()
