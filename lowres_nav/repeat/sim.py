"""Teach and repeat in the closed-loop simulator.

* :class:`SimTeacher` -- what ``lowres-nav sim --world W --teach ROUTE_DIR`` adds to the
  reactive navigator's run: the route, and beside it the true teach poses
  (``teach_truth_tum.txt``, evaluation only).
* :func:`run_repeat_sim` -- ``lowres-nav sim --world W --repeat ROUTE_DIR``: render at the
  true pose -> :class:`~.repeat.RepeatController` (frame, time, drifting odometry) ->
  ``SimBase`` -> physics, on a simulated clock; the truth is used only to place the robot
  at the start and to score the run.

A repeat run folder holds ``frames.csv`` (one RepeatRecord a row), ``trajectory.csv``
(true and odometry pose per frame), ``teach_truth_tum.txt`` (the whole teach),
``teach_tum.txt`` (the taught-path point associated with each repeat pose, stamped with
the repeat's times), ``repeat_tum.txt`` (the true repeat poses), ``summary.json`` (with a
``repeat`` table) and ``repeat.png``.
"""

from __future__ import annotations

import csv
import math
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from firmware_bridge.kinematics import DriveConfig

from ..errors import InputError
from ..runlog import RunLog, write_json
from ..sim.base import SimBase
from ..sim.render import Renderer
from ..sim.robot import DiffDriveRobot
from ..sim.world import World, load_world
from .evaluate import Trajectory, associate, evaluate, read_tum, write_tum
from .repeat import RepeatConfig, RepeatController, RepeatRecord
from .route import TEACH_TRUTH_TUM, load_route
from .teach import TeachRecorder

REPEAT_TRAJECTORY_FIELDS = ("index", "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta",
                            "mode")
#: a repeat is complete when it stopped at the route's end within this of the teach's end, m
COMPLETE_WITHIN_M = 0.5


class SimTeacher:
    """Records the route of a simulated teach drive, plus its true poses (evaluation only)."""

    def __init__(self, folder: str | Path, world: World, seed: int, sensor=None) -> None:
        """``sensor``: the run's :class:`~lowres_nav.sim.sensors.FrameSensor` or
        ``EventSensor`` (default: the world's camera); an event sensor makes an
        ``events`` route (its event frames as keyframes)."""
        self.folder = Path(folder)
        events = getattr(sensor, "kind", "frames") == "events"
        self.recorder = TeachRecorder(
            self.folder, hfov_deg=sensor.spec.hfov_deg if events else world.camera.hfov_deg,
            representation="events" if events else "intensity",
            sensor=route_sensor(sensor, world),
            source={"kind": "sim", "world": world.name, "world_source": world.source,
                    "seed": seed, "camera": [world.camera.width, world.camera.height],
                    "illuminance_lux": world.illuminance_lux})
        self.truth: list[tuple[float, float, float, float]] = []

    def add(self, frame, t: float, odometry, v: float, omega: float, *, truth) -> None:
        self.recorder.add(frame, t, odometry, v, omega)
        self.truth.append((t, truth.x, truth.y, truth.theta))

    def finish(self) -> dict[str, Any]:
        route = self.recorder.finish()
        t, x, y, th = (np.array(c) for c in zip(*self.truth))
        write_tum(self.folder / TEACH_TRUTH_TUM, Trajectory.of(t, x, y, th))
        kb = route.size_bytes() / 1024.0
        length = float(Trajectory.of(t, x, y, th).path_distance()[-1])
        return {"route": str(self.folder), "keyframes": len(route.keyframes),
                "length_m": round(route.length_m, 3), "true_length_m": round(length, 3),
                "route_length_m": round(route.route_length_m, 3), "size_kb": round(kb, 1),
                "kb_per_m": round(kb / length, 2) if length > 0 else None}


def route_sensor(sensor, world: World) -> dict[str, Any]:
    """The manifest's ``sensor`` table for a teach through ``sensor`` (None: the camera)."""
    if getattr(sensor, "kind", "frames") == "events":
        return {"kind": "events", "sensor": sensor.spec.name,
                "width": sensor.spec.width, "height": sensor.spec.height,
                "frames": sensor.frames.as_dict(), "preroll_s": sensor.preroll_s,
                "spec": sensor.spec.as_dict()}
    cam = world.camera
    return {"kind": "frames", "profile": cam.profile, "width": cam.width, "height": cam.height}


def route_event_options(route, given: dict[str, Any] | None) -> dict[str, Any]:
    """The event sensor options of a repeat of an ``events`` route: the route's sensor and
    frame settings, which ``given`` (the command line's) may repeat but not contradict
    (a route of integrated frames cannot be matched against counts frames)."""
    from ..events.frames import FrameSpec

    rs = route.sensor or {}
    frames = dict(rs.get("frames") or {})
    frames.pop("size", None)
    known = set(FrameSpec.__dataclass_fields__)
    frames = {k: v for k, v in frames.items() if k in known}
    taught = {"sensor": rs.get("sensor"), "representation": frames.pop("representation", None),
              "binning": frames.pop("binning", None), "window_s": frames.pop("window_s", None)}
    taught = {k: v for k, v in taught.items() if v is not None}
    for k, v in (given or {}).items():
        if k in taught and v != taught[k]:
            raise InputError(f"route {route.folder} was taught with event {k} {taught[k]!r}; "
                             f"the repeat asks for {v!r} (repeat with the route's settings)")
    opts = {**taught, **(given or {})}
    if frames:
        opts["frame_overrides"] = frames
    return opts


# ---------------------------------------------------------------------------
# placing the robot, changing the world
# ---------------------------------------------------------------------------
def pose_along(teach: Trajectory, along_m: float, lateral_m: float = 0.0,
               yaw_deg: float = 0.0) -> tuple[float, float, float]:
    """A pose ``along_m`` (m of true path) along the teach, ``lateral_m`` to its left
    (m, > 0 left), its heading turned by ``yaw_deg`` (deg, > 0 left)."""
    d = teach.path_distance()
    if not 0.0 <= along_m <= d[-1]:
        raise InputError(f"--start-offset along {along_m:g} m is outside the taught path "
                         f"(0 .. {d[-1]:.2f} m)")
    j = int(np.searchsorted(d, along_m, side="left"))
    j = min(max(j, 0), len(d) - 1)
    # the heading of the motion there (the pose's own heading; robust at in-place turns)
    x, y, th = float(teach.x[j]), float(teach.y[j]), float(teach.theta[j])
    return (x - lateral_m * math.sin(th), y + lateral_m * math.cos(th),
            th + math.radians(yaw_deg))


def lights_off(world: World, every: int) -> World:
    """A copy of ``world`` with every ``every``-th installed ceiling light switched off
    (light indices ``every - 1``, ``2 every - 1``, ...; every = 1: all off)."""
    if every < 1:
        raise InputError(f"--lights-off must be 1 or more, got {every}")
    lights = [replace(li, on=False) if li.on and i % every == every - 1 else li
              for i, li in enumerate(world.lights)]
    return replace(world, lights=lights)


def odometry_scaled(world: World, scale: float):
    """The world's odometry errors with the wheels ``1 / scale`` of their size, so that the
    odometry reads ``scale`` times the distance (and rotation) the wheels really make."""
    if not (math.isfinite(scale) and 0.5 <= scale <= 2.0):
        raise InputError(f"--odometry-error must be a scale between 0.5 and 2, got {scale!r}")
    e = world.odometry
    return replace(e, wheel_radius_error_left=(1.0 + e.wheel_radius_error_left) / scale - 1.0,
                   wheel_radius_error_right=(1.0 + e.wheel_radius_error_right) / scale - 1.0)


# ---------------------------------------------------------------------------
# the repeat run
# ---------------------------------------------------------------------------
def run_repeat_sim(world: World | str | Path, route_dir: str | Path, out_dir: str | Path, *,
                   seed: int = 0, start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   odometry_scale: float = 1.0, config: RepeatConfig | None = None,
                   seconds: float | None = None, lights_off_every: int | None = None,
                   camera=None, plot: bool = True,
                   progress: Callable[[int], None] | None = None, sensor: str = "frames",
                   events: dict[str, Any] | None = None, kernel: str = "auto"
                   ) -> dict[str, Any]:
    """Repeat the route in ``route_dir`` in ``world``; returns the summary dict.

    ``start_offset`` = (along m of true teach path, lateral m (+ left), yaw deg (+ left)) of
    the start from the teach's start. ``odometry_scale``: the odometry reads this many
    times the true motion. ``seconds`` limits the run (default twice the teach's duration
    plus 20 s). ``lights_off_every``: switch off every n-th light. ``camera``: a camera
    profile name (``ideal``, ``webcam``, ``wide``; default the world's) or a
    :class:`~lowres_nav.sim.camera.CameraSpec` to render with instead of the world's.
    ``sensor``: ``frames`` (the camera) or ``events`` (an event camera; ``events`` its
    options as for :func:`~lowres_nav.sim.sensors.make_sensor`, by default the route's
    own); it must be the sensor the route was taught with. ``kernel``: the controller's
    matcher (``auto``, ``numba``, ``numpy``; see :class:`RepeatController`).
    """
    if not isinstance(world, World):
        world = load_world(world)
    if camera is None or isinstance(camera, str):  # a profile name: the world's camera is it
        world, camera = world.with_camera(camera), None
    if lights_off_every:
        world = lights_off(world, lights_off_every)
    cfg = config if config is not None else RepeatConfig()
    repeat_overrides: dict[str, Any] = {}
    if config is None and sensor == "events":  # measured for event frames (events/tuning.py)
        from ..events.tuning import EVENT_REPEAT_OVERRIDES

        repeat_overrides = dict(EVENT_REPEAT_OVERRIDES)
        cfg = replace(cfg, **repeat_overrides)
    route = load_route(route_dir, expect_size=(32, 24))
    if sensor not in ("frames", "events"):
        raise InputError(f"sensor must be frames or events, got {sensor!r}")
    if route.sensor_kind != sensor:
        taught = "an event camera" if route.sensor_kind == "events" else "a frame camera"
        flag = "--sensor events" if route.sensor_kind == "events" else "--sensor frames"
        raise InputError(f"route {route_dir} was taught with {taught} ({route.representation} "
                         f"keyframes); repeat it with {flag}, or teach a new route with "
                         f"--sensor {sensor}")
    if sensor == "frames" and events:
        raise InputError("event options need --sensor events")
    truth_path = Path(route_dir) / TEACH_TRUTH_TUM
    if not truth_path.is_file():
        raise InputError(f"{route_dir}: no {TEACH_TRUTH_TUM}; the simulator needs the teach's "
                         "true path to place the robot and score the repeat (teach with "
                         "lowres-nav sim --world W --teach DIR)")
    teach = read_tum(truth_path)
    src = route.source or {}
    if src.get("kind") == "sim" and src.get("world") not in (None, world.name):
        raise InputError(f"route {route_dir} was taught in world {src.get('world')!r}, "
                         f"not {world.name!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dt = 1.0 / 30.0
    limit_s = float(seconds) if seconds is not None else 2.0 * float(teach.t[-1] - teach.t[0]) + 20
    if not (limit_s > 0 and math.isfinite(limit_s)):
        raise InputError(f"--seconds must be a positive number, got {seconds!r}")
    pose0 = pose_along(teach, *start_offset)
    if world.distance_to_walls(pose0[0], pose0[1]) <= world.robot_radius_m or not world.inside(
            pose0[0], pose0[1]):
        raise InputError(f"--start-offset puts the robot into a wall at ({pose0[0]:.2f}, "
                         f"{pose0[1]:.2f})")
    ss = np.random.SeedSequence([seed, 7])  # not the teach's streams: other noise, other slip
    rng_robot, rng_render = (np.random.default_rng(s) for s in ss.spawn(2))
    errors = odometry_scaled(world, odometry_scale)
    robot = DiffDriveRobot(DriveConfig(**world.drive), pose0, errors, rng_robot,
                           world.robot_radius_m, world)
    base = SimBase(robot)
    render_seed = int(rng_render.integers(2**31))
    if sensor == "events":
        from ..sim.sensors import make_sensor

        vision = make_sensor("events", world, render_seed, route_event_options(route, events))

        def see(t, p):
            return vision.capture(t, p)
    else:
        renderer = Renderer(world, camera=camera, seed=render_seed)

        def see(t, p):
            return renderer.render(p.x, p.y, p.theta)
    ctrl = RepeatController(route, cfg, kernel=kernel)
    ctrl.warm_up()  # the matcher's compile or cache load is not the first frame's step time
    log = RunLog(out, progress=progress, record_type=RepeatRecord)
    traj_f = open(out / "trajectory.csv", "w", newline="", encoding="utf-8")
    traj = csv.writer(traj_f)
    traj.writerow(REPEAT_TRAJECTORY_FIELDS)
    poses: list[tuple[float, float, float, float]] = []
    stop_reason = "time limit"
    lost_frames = 0
    try:
        for i in range(int(math.floor(limit_s / dt + 1e-9))):
            t = i * dt
            p = robot.true_pose
            frame = see(t, p)
            odo = base.odometry()
            rec = ctrl.step(frame, t, odo)
            log.write(rec)
            base.send(rec.v, rec.omega)
            lost_frames += rec.lost_s > 0
            poses.append((t, p.x, p.y, p.theta))
            traj.writerow((i, repr(t), f"{p.x:.5f}", f"{p.y:.5f}", f"{p.theta:.5f}",
                           f"{odo.x:.5f}", f"{odo.y:.5f}", f"{odo.theta:.5f}", rec.mode))
            if rec.finished:
                stop_reason = rec.finished
                break
            base.advance(dt)
            if robot.collided:
                stop_reason = "collision"
                break
    finally:
        base.close()
        traj_f.close()
    t, x, y, th = (np.array(c) for c in zip(*poses))
    rep = Trajectory.of(t, x, y, th)
    assoc, _along = associate(teach, rep)
    write_tum(out / "teach_tum.txt", assoc)
    write_tum(out / "repeat_tum.txt", rep)
    shutil.copyfile(truth_path, out / TEACH_TRUTH_TUM)
    # the figures from the files as written (what evo reads), the end figures from the teach
    res = evaluate(read_tum(out / "teach_tum.txt"), read_tum(out / "repeat_tum.txt"),
                   association="timestamps")
    ends = evaluate(teach, rep, association="nearest")  # a repeat as long as its teach
    # has the same timestamps: "auto" would take them as paired
    for key in ("final_along_error_m", "final_position_error_m", "teach_length_m"):
        res[key] = ends[key]
    completed = (stop_reason == "route end" and not robot.collided
                 and res["final_position_error_m"] <= COMPLETE_WITHIN_M)
    table = {"completed": bool(completed),
             **{k: _r(res[k]) for k in ("ate_rmse_m", "ate_mean_m", "ate_median_m", "ate_max_m",
                                         "rpe_rmse_deg", "rpe_mean_deg", "lateral_rms_m",
                                         "lateral_max_m", "final_along_error_m",
                                         "final_position_error_m")},
             "lost_frames": int(lost_frames), "rpe_pairs": res["rpe_pairs"],
             "teach_length_m": _r(res["teach_length_m"])}
    extra = {
        "command": "sim --repeat", "world": world.name, "seed": seed,
        "route": str(route_dir), "route_keyframes": len(route.keyframes),
        "start_offset": {"along_m": start_offset[0], "lateral_m": start_offset[1],
                         "yaw_deg": start_offset[2]},
        "odometry_scale": odometry_scale, "lights_off_every": lights_off_every,
        "camera": (world.camera if camera is None else camera).summary(),
        "sensor": vision.summary() if sensor == "events" else {"kind": "frames"},
        "illuminance_lux": world.illuminance_lux,
        "corrections": {"heading": cfg.heading_correction, "along": cfg.along_correction,
                        "lateral": cfg.lateral_correction},
        "repeat_config": {f: getattr(cfg, f) for f in cfg.__dataclass_fields__},
        "repeat_overrides": repeat_overrides,
        "stop_reason": stop_reason, "collisions": int(robot.collided),
        "sim_seconds": _r(robot.t), "distance_m": _r(robot.distance_m, 3),
        "final_scale_estimate": _r(float(ctrl.x[1]), 5),
        "repeat": table,
        "files": {"teach_tum": "teach_tum.txt", "repeat_tum": "repeat_tum.txt",
                  "teach_truth_tum": TEACH_TRUTH_TUM, "trajectory": "trajectory.csv"},
    }
    if plot:
        try:
            from .plot import plot_repeat

            plot_repeat(out, world=world)
            extra["repeat_png"] = "repeat.png"
        except ImportError:
            extra["repeat_png"] = None
            extra["repeat_png_note"] = ("repeat.png skipped: matplotlib is not installed "
                                        "(pip install 'lowres-nav[plot]')")
    write_json(out / "truth.json", world.to_dict())
    return log.close(extra)


def _r(x, nd: int = 4):
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)
