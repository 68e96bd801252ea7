"""What the simulated robot sees with: the frame camera or an event camera.

The closed loop (:mod:`.runner`) asks its sensor for the navigator's next frame at
the true pose, once per frame time:

* :class:`FrameSensor` -- the world's camera, the renderer's image as it always was;
* :class:`EventSensor` -- an event camera at its own resolution and field of view:
  the renderer gives the scene radiance (grey levels at exposure 1,
  :meth:`Renderer.radiance`), read as sRGB-encoded like the camera model does
  (:func:`~lowres_nav.sim.camera.grey_to_linear`), the world's light level turns it into
  lux-equivalent, a :class:`~lowres_nav.events.sim.DvsArray` turns the stream of
  those into events, and the last ``window_s`` of events becomes the navigator's
  frame (:mod:`lowres_nav.events.frames`).

The pixel model lives in :mod:`lowres_nav.events.sim` (it has nothing to do with
worlds: a video could drive it as well); this module is only the glue to the
renderer and the runner.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from ..events.core import US, Events
from ..events.frames import EventFramer, FrameSpec
from ..events.sim import DvsArray, DvsSpec
from .render import Renderer
from .robot import Pose
from .world import World

SENSOR_KINDS = ("frames", "events")


class FrameSensor:
    """The world's frame camera: ``capture`` returns the rendered uint8 image."""

    kind = "frames"

    def __init__(self, world: World, seed: int) -> None:
        self.renderer = Renderer(world, seed=seed)

    def capture(self, t: float, pose: Pose,
                velocity: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """The camera's frame at ``pose``; ``velocity`` (v m/s, omega rad/s) blurs it."""
        return self.renderer.render(pose.x, pose.y, pose.theta, *velocity)

    def summary(self) -> dict[str, Any]:
        cam = self.renderer.camera
        return {"kind": self.kind, "profile": cam.profile, "width": cam.width,
                "height": cam.height, "hfov_deg": cam.hfov_deg}


class EventSensor:
    """An event camera on the robot, in the place of the frame camera.

    ``spec`` is the pixel array (its own size and field of view; it sits where
    the world's camera does, same height and tilt), ``frames`` how the events
    become the navigator's frame, ``renders_per_frame`` how many radiance
    images are rendered per frame interval (1: at the frame times only, the
    default; more renders intermediate poses, linearly interpolated between the
    last two, for finer event timing). ``seed`` draws the background activity.
    ``last_events`` holds the events of the last frame interval (for recording).

    An event camera at rest sees nothing but noise, so a robot standing at its
    start would see a blank first frame and stop. The simulated robot therefore
    *arrives* at its start pose: ``preroll_s`` seconds of approach at
    ``preroll_speed`` m/s along the start heading are simulated before t = 0
    (their events fill the first window; none of them are recorded), then the
    robot starts from rest as it always does. ``preroll_s = 0`` switches it off.
    """

    kind = "events"

    def __init__(self, world: World, spec: DvsSpec, frames: FrameSpec | None = None,
                 seed: int = 0, renders_per_frame: int = 1, preroll_s: float = 1.0,
                 preroll_speed: float = 0.4) -> None:
        self.spec = spec.check()
        self.preroll_s = max(0.0, float(preroll_s))
        self.preroll_speed = float(preroll_speed)
        self.world = world
        self.frames = (frames or FrameSpec()).check()
        if renders_per_frame < 1:
            raise ValueError("renders_per_frame must be >= 1")
        self.renders_per_frame = int(renders_per_frame)
        # the scene as a pinhole at the sensor's size and field of view, where the world's
        # camera sits (same height and tilt); no camera noise, glare or lens of its own
        cam = replace(world.camera, width=spec.width, height=spec.height,
                      hfov_deg=spec.hfov_deg, noise_std=0.0, bloom_px=0.0, model="ideal",
                      glare_fraction=0.0, motion_blur=False,
                      profile="event-sensor", lens="pinhole", k1=0.0, k2=0.0)
        self.renderer = Renderer(world, camera=cam, seed=seed)
        #: linear radiance (1 = grey 255 at exposure 1) -> lux-equivalent at this light level
        self.lux_per_linear = float(world.illuminance_lux)
        self.array = DvsArray(spec, noise_seed=seed)
        self.framer = EventFramer(self.frames, (spec.width, spec.height))
        self.last_events = Events.empty()
        self._prev: tuple[float, Pose] | None = None
        self.events_total = 0
        #: seconds spent rendering radiance / simulating pixels / drawing frames
        self.cost_s = {"render": 0.0, "pixels": 0.0, "frame": 0.0}

    @property
    def sensor_size(self) -> tuple[int, int]:
        return self.spec.width, self.spec.height

    def lux(self, x: float, y: float, theta: float) -> np.ndarray:
        """The light on every pixel (lux-equivalent, (h, w) float32) from a pose: the
        world's grey levels as the camera model reads them (sRGB-encoded, so the same
        linear radiance reaches both sensors), times the world's illuminance."""
        # linear_radiance: the ideal model's linear atlas (grey_to_linear of the world's
        # grey levels, sampled in linear light) times the world's radiance_scale
        img = self.renderer.linear_radiance(x, y, theta)
        img *= np.float32(self.lux_per_linear / self.world.radiance_scale)
        return img

    def capture(self, t: float, pose: Pose,
                velocity: tuple[float, float] | None = None) -> np.ndarray:
        """Advance the pixels to ``t`` (s) at ``pose`` and return the navigator's frame
        (``velocity`` is not needed: the pixels see the poses in between)."""
        chunks = []
        if self._prev is None:
            self._preroll(t, pose)
        else:
            t_prev, p_prev = self._prev
            n = self.renders_per_frame
            dth = math.remainder(pose.theta - p_prev.theta, 2 * math.pi)
            for k in range(1, n + 1):
                a = k / n
                chunks.append(self._feed(p_prev.x + a * (pose.x - p_prev.x),
                                         p_prev.y + a * (pose.y - p_prev.y),
                                         p_prev.theta + a * dth, t_prev + a * (t - t_prev)))
        self._prev = (t, pose)
        f0 = time.perf_counter()
        self.last_events = Events.concat(chunks)
        self.events_total += len(self.last_events)
        self.framer.push(self.last_events)
        # the window [t - dt, t]: the events up to this instant count (+1 us)
        frame = self.framer.frame(int(round(t * US)) + 1)
        self.cost_s["frame"] += time.perf_counter() - f0
        return frame

    def _feed(self, x: float, y: float, theta: float, t: float) -> Events:
        r0 = time.perf_counter()
        lux = self.lux(x, y, theta)
        r1 = time.perf_counter()
        events = self.array.feed(lux, t)
        self.cost_s["render"] += r1 - r0
        self.cost_s["pixels"] += time.perf_counter() - r1
        return events

    def _preroll(self, t: float, pose: Pose) -> None:
        """Settle the pixels and feed the approach to ``pose`` (see the class docstring);
        its events go to the window only, not to ``last_events``."""
        n = max(1, int(math.ceil(self.preroll_s * 30.0))) if self.preroll_s > 0 else 0
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        # never from behind the wall at the robot's back
        room = self.world.ray_distance(pose.x, pose.y, pose.theta + math.pi) - 0.1
        length = max(0.0, min(self.preroll_speed * self.preroll_s, room))
        for k in range(n + 1):
            back = length * (1.0 - k / n) if n else 0.0
            tk = t - (self.preroll_s * (1.0 - k / n) if n else 0.0)
            self.framer.push(self._feed(pose.x - back * c, pose.y - back * s, pose.theta, tk))

    def summary(self) -> dict[str, Any]:
        return {"kind": self.kind, "sensor": self.spec.as_dict(),
                "frames": self.frames.as_dict(),
                "preroll_s": self.preroll_s,
                "renders_per_frame": self.renders_per_frame,
                "events": self.events_total,
                "signal_events": self.array.counts[0],
                "background_events": self.array.counts[1],
                "cost_s": {k: round(v, 4) for k, v in self.cost_s.items()}}


#: the keys ``make_sensor`` takes in its ``events`` options
EVENT_OPTION_KEYS = ("sensor", "representation", "binning", "window_s", "renders_per_frame",
                     "spec_overrides", "frame_overrides", "record_format")


def make_sensor(kind: str, world: World, seed: int,
                events: dict[str, Any] | None = None) -> FrameSensor | EventSensor:
    """The robot's sensor: ``frames`` (the world's camera) or ``events``.

    ``events`` options: ``sensor`` (a name in :data:`lowres_nav.events.sim.SENSORS`,
    default ``davis346``), ``representation``, ``binning``, ``window_s`` (see
    :class:`~lowres_nav.events.frames.FrameSpec`), ``renders_per_frame``, and
    ``spec_overrides`` (DvsSpec fields, e.g. ``{"ba_rate_hz": 0.5}``), ``frame_overrides``
    (FrameSpec fields, e.g. ``{"decay_s": 1.0}``), ``record_format``
    (``npy``, ``h5``, ``aedat4`` or ``txt``: what ``--record`` writes).
    """
    from ..errors import InputError
    from ..events.sim import sensor_spec

    if kind not in SENSOR_KINDS:
        raise InputError(f"sensor must be one of {', '.join(SENSOR_KINDS)}, got {kind!r}")
    if kind == "frames":
        if events:
            raise InputError("event options need --sensor events")
        return FrameSensor(world, seed)
    opts = dict(events or {})
    unknown = set(opts) - set(EVENT_OPTION_KEYS)
    if unknown:
        raise InputError(f"unknown event sensor options: {', '.join(sorted(unknown))}")
    spec = sensor_spec(opts.get("sensor") or "davis346", **(opts.get("spec_overrides") or {}))
    base = FrameSpec()
    frames = replace(base, representation=opts.get("representation") or base.representation,
                     binning=opts.get("binning") or base.binning,
                     window_s=opts.get("window_s") or base.window_s,
                     **(opts.get("frame_overrides") or {})).check()
    sensor = EventSensor(world, spec, frames, seed=seed,
                         renders_per_frame=int(opts.get("renders_per_frame") or 1))
    fmt = opts.get("record_format") or "npy"
    if fmt not in RECORD_FORMATS:
        raise InputError(f"event record format must be one of {', '.join(RECORD_FORMATS)}, "
                         f"got {fmt!r}")
    sensor.record_name = f"events.{fmt}"
    return sensor


RECORD_FORMATS = ("npy", "h5", "aedat4", "txt")


class EventSequence:
    """``--record`` with an event camera: ``events.npy`` (+ ``events.json``), ``times.txt``
    (the navigator's frame times) and ``odometry.csv`` -- a folder replay reads."""

    def __init__(self, folder, sensor: EventSensor, name: str | None = None) -> None:
        import csv
        from pathlib import Path

        from ..events.io import EventWriter

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in self.folder.glob("frame_*.png"):
            old.unlink()
        self.sensor = sensor
        name = name or getattr(sensor, "record_name", "events.npy")
        for old in self.folder.glob("events.*"):
            old.unlink()
        self.writer = EventWriter(self.folder / name, sensor.spec.width, sensor.spec.height,
                                  meta={"sensor": sensor.spec.as_dict(),
                                        "frames": sensor.summary()["frames"]})
        self._times = open(self.folder / "times.txt", "w", encoding="utf-8")
        self._odo = open(self.folder / "odometry.csv", "w", newline="", encoding="utf-8")
        self._odo_csv = csv.writer(self._odo)
        self._odo_csv.writerow(("t", "x", "y", "theta", "v_left", "v_right"))
        self.count = 0
        self._file: dict[str, Any] = {}

    def add(self, frame: np.ndarray, t: float, odo) -> None:
        self.writer.add(self.sensor.last_events)
        self._times.write(f"{t!r}\n")
        self._odo_csv.writerow((repr(t), repr(odo.x), repr(odo.y), repr(odo.theta),
                                repr(odo.v_left), repr(odo.v_right)))
        self.count += 1

    def close(self) -> None:
        self._file = self.writer.close()
        self._times.close()
        self._odo.close()

    def describe(self) -> dict[str, Any]:
        return {"events_file": self._file}


def benchmark_events(world: World | str = "straight", frames: int = 300, seed: int = 0,
                     events: dict[str, Any] | None = None) -> dict[str, Any]:
    """The event sensor's cost on one core along a scripted drive (0.4 m/s, weaving
    +-0.3 rad/s), with the navigator stepping on every frame as in the loop.

    Returns events/s generated (per second of wall time and per simulated second),
    ms per navigator frame for render / pixels / frame / navigator, and the
    real-time factor (simulated seconds per wall second; >= 1 is real time); the same
    per CPU second of this process (``cpu_ms_per_frame``, ``events_per_cpu_s``,
    ``realtime_factor_cpu``): on a shared machine the wall figures include the time
    other jobs held the core, the CPU ones do not.
    """
    import cv2

    from ..navigator import Navigator
    from .world import load_world

    if isinstance(world, str):
        world = load_world(world)
    sensor = make_sensor("events", world, seed, events)
    nav = Navigator()
    x0, y0, th0 = world.start_pose
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    nav_s = 0.0
    try:
        sensor.capture(0.0, Pose(x0, y0, th0))  # the pre-roll and first frame: not timed
        sensor.cost_s = dict.fromkeys(sensor.cost_s, 0.0)
        sensor.events_total = 0
        start = time.perf_counter()
        cpu0 = time.process_time()
        for i in range(1, frames + 1):
            t = i / 30.0
            th = th0 + 0.15 * math.sin(2.0 * t)
            frame = sensor.capture(t, Pose(x0 + 0.4 * t * math.cos(th0),
                                           y0 + 0.4 * t * math.sin(th0), th))
            n0 = time.perf_counter()
            nav.step(frame, t)
            nav_s += time.perf_counter() - n0
        elapsed = time.perf_counter() - start
        cpu = time.process_time() - cpu0
    finally:
        cv2.setNumThreads(threads)
    sim_s = frames / 30.0
    per = {k: 1000.0 * v / frames for k, v in sensor.cost_s.items()}
    per["navigator"] = 1000.0 * nav_s / frames
    return {"world": world.name, "sensor": sensor.spec.name, "width": sensor.spec.width,
            "height": sensor.spec.height, "frames": frames, "seconds": elapsed,
            "events": sensor.events_total, "events_per_sim_s": sensor.events_total / sim_s,
            "events_per_wall_s": sensor.events_total / elapsed,
            "ms_per_frame": 1000.0 * elapsed / frames, "ms_per_stage": per,
            "realtime_factor": sim_s / elapsed,
            # this process's CPU time: the cost on one core even when other jobs share it
            "cpu_ms_per_frame": 1000.0 * cpu / frames, "events_per_cpu_s": sensor.events_total / cpu,
            "realtime_factor_cpu": sim_s / cpu}
