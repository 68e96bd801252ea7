"""The closed loop: render at the true pose -> Navigator.step -> SimBase.send -> physics.

One run writes into its output folder:

``frames.csv``      one row per FrameRecord (via :class:`lowres_nav.runlog.RunLog`);
``summary.json``    the RunLog summary plus the ground-truth scores (see
                    :func:`run_sim`);
``trajectory.csv``  per frame: ``index,t``, true ``x,y,theta``, odometry
                    ``odom_x,odom_y,odom_theta``, corrected ``corr_x,corr_y,corr_theta``
                    (left empty here; the mapping work fills them), the corridor
                    ``segment``, ``lateral_m`` and ``heading_err_rad``, ``mode``;
``truth.json``      the world's ground truth (walls, landmarks with world
                    coordinates and side, lights, goal);
``path.png``        the true path over the floor plan (needs matplotlib; without
                    it the summary says so and the run goes on);
``sequence/``       with ``record=True``: ``frame_000000.png`` ... , ``times.txt``
                    and ``odometry.csv``, the layout ``lowres-nav replay`` reads.

Time is simulated: frame ``i`` is taken at ``t = i / frame_rate_hz`` seconds,
nothing sleeps, and a run is reproducible from (world, seed, config).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from firmware_bridge.kinematics import DriveConfig

from ..config import NavigatorConfig
from ..errors import InputError
from ..navigator import Navigator
from ..runlog import RunLog, write_json
from .base import SimBase
from .camera import strip_lookahead
from .robot import DiffDriveRobot, Pose, wrap_angle
from .sensors import EventSequence, make_sensor
from .world import World, load_world

TRAJECTORY_FIELDS = ("index", "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta",
                     "corr_x", "corr_y", "corr_theta", "segment", "lateral_m", "heading_err_rad",
                     "mode")
#: navigator modes in which the robot is meant to follow a corridor
DRIVING_MODES = ("centering", "homing")


# ---------------------------------------------------------------------------
# ground-truth scoring helpers
# ---------------------------------------------------------------------------
class CorridorTracker:
    """Which corridor segment the robot is in, with hysteresis at junctions.

    Among the segments whose rectangle contains the robot, the one whose axis
    is best aligned with the heading (modulo pi) is chosen; the current one is
    kept unless another is better aligned by more than 0.3 rad.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        self.current: str | None = None
        self.changes: list[dict[str, Any]] = []

    def update(self, pose: Pose, t: float) -> tuple[str | None, float, float, int]:
        """(segment name, lateral offset m (+ left of axis), heading error rad, #containing)."""
        best, best_err, inside = None, math.inf, 0
        cur_err = math.inf
        for s in self.world.segments:
            if not s.contains(pose.x, pose.y):
                continue
            inside += 1
            err = _axis_error(pose.theta, s.heading)
            if err < best_err:
                best, best_err = s, err
            if s.name == self.current:
                cur_err = err
        if best is None:
            return self.current, math.nan, math.nan, 0
        if self.current is not None and math.isfinite(cur_err) and cur_err <= best_err + 0.3:
            chosen = self.world.segment(self.current)
        else:
            chosen = best
            if self.current is not None and chosen.name != self.current:
                turn = wrap_angle(chosen.heading - self.world.segment(self.current).heading)
                self.changes.append({"t": round(t, 4), "from": self.current, "to": chosen.name,
                                     "turn": "left" if turn > 0 else "right",
                                     "x": round(pose.x, 3), "y": round(pose.y, 3)})
            self.current = chosen.name
        along, lat = chosen.local(pose.x, pose.y)
        axis = chosen.heading
        herr = wrap_angle(pose.theta - axis)
        if abs(herr) > math.pi / 2:  # driving the corridor backwards
            herr = wrap_angle(herr - math.pi)
            lat = -lat
        return chosen.name, lat, herr, inside


def _axis_error(theta: float, axis: float) -> float:
    e = abs(wrap_angle(theta - axis))
    return min(e, math.pi - e)


def start_pose(world: World, rng: np.random.Generator) -> tuple[float, float, float]:
    """The world's start pose with the per-seed jitter (lateral m, heading rad) applied."""
    x, y, th = world.start_pose
    if world.start_jitter_m > 0:
        d = float(rng.uniform(-world.start_jitter_m, world.start_jitter_m))
        nx, ny = -math.sin(th), math.cos(th)
        cand = (x + d * nx, y + d * ny)
        # never jitter into (or closer to) a wall than the robot radius + 5 cm
        if world.inside(*cand) and world.distance_to_walls(*cand) > world.robot_radius_m + 0.05:
            x, y = cand
    if world.start_jitter_rad > 0:
        th += float(rng.uniform(-world.start_jitter_rad, world.start_jitter_rad))
    return x, y, th


class _Sequence:
    """Writes frames, times.txt and odometry.csv in the layout replay reads."""

    def __init__(self, folder: Path, size: tuple[int, int] | None = None) -> None:
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("frame_*.png"):
            old.unlink()
        self.size = size
        self._times = open(folder / "times.txt", "w", encoding="utf-8")
        self._odo = open(folder / "odometry.csv", "w", newline="", encoding="utf-8")
        self._odo_csv = csv.writer(self._odo)
        self._odo_csv.writerow(("t", "x", "y", "theta", "v_left", "v_right"))
        self.count = 0

    def add(self, frame: np.ndarray, t: float, odo) -> None:
        img = frame
        if self.size is not None and (frame.shape[1], frame.shape[0]) != self.size:
            img = cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(self.folder / f"frame_{self.count:06d}.png"), img)
        self._times.write(f"{t!r}\n")
        self._odo_csv.writerow((repr(t), repr(odo.x), repr(odo.y), repr(odo.theta),
                                repr(odo.v_left), repr(odo.v_right)))
        self.count += 1

    def close(self) -> None:
        self._times.close()
        self._odo.close()

    def describe(self) -> dict[str, Any]:
        return {}


def _r(x: float | None, nd: int = 4):
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


# ---------------------------------------------------------------------------
# the run
# ---------------------------------------------------------------------------
def _view_heading(cam):
    """The route follower's reading of the robot's heading off the corridor axis from the
    ceiling lights (:func:`lowres_nav.vanishing.light_line_heading`, rad, > 0 turned left)
    with this camera's geometry."""
    from functools import partial

    from ..vanishing import light_line_heading

    lens = "pinhole" if cam.is_ideal else cam.lens
    return partial(light_line_heading, hfov_deg=cam.hfov_deg, tilt_deg=cam.tilt_deg, lens=lens,
                   k1=float(getattr(cam, "k1", 0.0)), k2=float(getattr(cam, "k2", 0.0)))


def run_sim(world: World | str | Path, out_dir: str | Path, *, seed: int = 0,
            seconds: float | None = None, config: NavigatorConfig | None = None,
            record: bool = False, record_size: tuple[int, int] | None = None,
            keep_going: bool = False, plot: bool = True, mapping: bool = True,
            progress: Callable[[int], None] | None = None,
            log_bag: str | Path | None = None, camera: str | None = None,
            teach: str | Path | None = None, sensor: str = "frames",
            events: dict[str, Any] | None = None, route: list[str] | None = None,
            route_model: Any = None, route_junctions: int | None = None,
            side_percept: str | None = None) -> dict[str, Any]:
    """Drive the Navigator through a SimBase in ``world``; returns the summary dict.

    ``seconds`` (simulated, default: the world's) limits the run; it stops
    earlier on success (unless ``keep_going``) or at the first collision.
    ``record`` also writes ``out_dir/sequence`` (frames resized to
    ``record_size`` (w, h) pixels when given). Summary keys beyond the RunLog
    ones: ``success``, ``stop_reason``, ``collisions``, ``distance_m``,
    ``lateral_rms_m``, ``lateral_max_m``, ``heading_rms_rad`` (over frames in
    centering/homing mode inside exactly one corridor), ``end_detections``
    (each with the true ``wall_distance_m`` ahead), ``end_wall_distance_mean_m``,
    ``turns`` / ``turns_taken`` (turning-mode episodes with the true rotation),
    ``corridor_changes``, ``odometry_final_error_m`` and more. With
    ``mapping`` (default) the landmark map is built (map.json, map.png) and
    scored against the world's doors: summary keys ``landmarks`` and
    ``odometry`` (see :func:`lowres_nav.mapping.finish_run`). ``log_bag`` also
    writes the run as a ROS 2 MCAP bag (:mod:`lowres_nav.baglog`, simulated time).
    ``camera`` names a camera profile (default: the world's own, else ``webcam``);
    the summary's ``camera`` holds its key parameters.
    With ``teach`` (a folder) the drive is also recorded as a teach-and-repeat route
    there (see :mod:`lowres_nav.repeat.route`), with the true poses beside it for evaluation.
    ``sensor`` is ``frames`` (the world's camera) or ``events`` (an event camera,
    ``events`` its options, see :func:`lowres_nav.sim.sensors.make_sensor`); with
    events, ``record`` writes the event stream instead of frames, and without a
    ``config`` the navigator runs with the event-frame settings
    (:func:`lowres_nav.events.tuning.event_navigator_config`).
    With ``route`` (instructions ``left``/``forward``/``right``) or ``route_model`` (a
    :class:`lowres_nav.network.classifier.RouteModel`) a
    :class:`lowres_nav.network.follower.RouteFollower` drives beside the navigator; the
    summary gains ``route`` (instructions, taken, completed, scored on the world's
    junction squares) and success means the route was completed without collision
    (with the model alone: ``route_junctions`` junctions passed, no collision).
    ``side_percept`` picks the follower's side-opening percept (``learned`` or ``step``;
    None: the learned boundary when its model fits the world's camera, else the drop).
    Every run's summary has ``drive_starts`` (each start of a forward drive after a
    stop or turn with the true distance to the wall ahead) and ``drive_start_min_wall_m``.
    """
    if not isinstance(world, World):
        world = load_world(world)
    world = world.with_camera(camera)
    cfg = config if config is not None else NavigatorConfig()
    overrides: dict[str, Any] = {}
    if config is None and sensor == "events":  # the event-frame settings (events/tuning.py)
        from ..events.tuning import EVENT_FRAME_OVERRIDES, event_navigator_config

        cfg, overrides = event_navigator_config(), dict(EVENT_FRAME_OVERRIDES)
    # the navigator is told the simulated lens's field of view, as a user sets their camera's
    cfg = cfg.replace(camera_hfov_deg=world.camera.hfov_deg)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    limit_s = float(seconds) if seconds is not None else world.seconds
    if not (limit_s > 0 and math.isfinite(limit_s)):
        raise InputError(f"--seconds must be a positive number, got {seconds!r}")
    dt = 1.0 / cfg.frame_rate_hz
    n_frames = int(math.floor(limit_s / dt + 1e-9))

    ss = np.random.SeedSequence(seed)
    rng_start, rng_robot, rng_render = (np.random.default_rng(s) for s in ss.spawn(3))
    pose0 = start_pose(world, rng_start)
    drive = DriveConfig(**world.drive)
    robot = DiffDriveRobot(drive, pose0, world.odometry, rng_robot, world.robot_radius_m, world)
    base = SimBase(robot)
    vision = make_sensor(sensor, world, int(rng_render.integers(2**31)), events)
    nav = Navigator(cfg)
    nav.warm_up()  # the kernel's compile or cache load is not the first frame's step time
    follower = None
    if route is not None or route_model is not None:
        from ..network.floor_model import default_model
        from ..network.follower import FollowerConfig, RouteFollower

        # the learned side-opening boundary knows one camera's geometry; another camera's
        # (the wide lens, a world's own tilt) keeps the strongest drop
        if side_percept is None:
            side_percept = "learned" if default_model().fits(world.camera) else "step"
        follower = RouteFollower(nav, list(route or []),
                                 config=FollowerConfig(side_percept=side_percept),
                                 model=route_model, max_junctions=route_junctions,
                                 view_heading=_view_heading(world.camera))
    true_poses: list[tuple[float, float, float]] = []
    drive_starts: list[dict[str, Any]] = []
    prev_mode = None
    tracker = CorridorTracker(world)
    seq = None
    if record:
        seq = (_Sequence(out / "sequence", record_size) if vision.kind == "frames"
               else EventSequence(out / "sequence", vision))
    bag = None
    if log_bag is not None:
        from ..baglog import BagLog

        bag = BagLog(log_bag, drive=drive)
    teacher = _teacher(teach, world, seed, vision) if teach is not None else None

    lat_sq, head_sq, lat_max, lat_n = 0.0, 0.0, 0.0, 0
    end_detections: list[dict[str, Any]] = []
    turns: list[dict[str, Any]] = []
    turn_start: tuple[float, float] | None = None
    unwrapped, prev_theta = pose0[2], pose0[2]
    goal = world.goal
    met = {"points": not goal.points, "distance": goal.distance_m is None,
           "end_detection": not goal.end_detection}
    met_t: float | None = None
    success = False
    stop_reason = "time limit"
    frames = 0
    traj_f = open(out / "trajectory.csv", "w", newline="", encoding="utf-8")
    traj = csv.writer(traj_f)
    traj.writerow(TRAJECTORY_FIELDS)
    if follower is not None:
        from ..network.follower import RouteRecord

        log = RunLog(out, progress=progress, record_type=RouteRecord)
    else:
        log = RunLog(out, progress=progress)
    try:
        for i in range(n_frames):
            t = i * dt
            p = robot.true_pose
            frame = vision.capture(t, p, robot.true_velocity)
            if follower is None:
                rec = nav.step(frame, t)
            else:
                o = base.odometry()
                rec = follower.step(frame, t, (o.x, o.y, o.theta))
                true_poses.append((p.x, p.y, p.theta))
            log.write(rec)
            base.send(rec.v, rec.omega)
            odo = base.odometry()
            if seq is not None:
                seq.add(frame, t, odo)
            if bag is not None:
                bag.write_odometry(t, odo.x, odo.y, odo.theta, odo.v_left, odo.v_right)
                bag.write(rec, nav.last_image)
            if teacher is not None:
                teacher.add(frame, t, odo, rec.v, rec.omega, truth=p)
            frames += 1
            # ground truth bookkeeping --------------------------------------
            unwrapped += wrap_angle(p.theta - prev_theta)
            prev_theta = p.theta
            segname, lat, herr, inside = tracker.update(p, t)
            if rec.mode in DRIVING_MODES and inside == 1 and math.isfinite(lat):
                lat_sq += lat * lat
                head_sq += herr * herr
                lat_max = max(lat_max, abs(lat))
                lat_n += 1
            traj.writerow((i, repr(t), f"{p.x:.5f}", f"{p.y:.5f}", f"{p.theta:.5f}",
                           f"{odo.x:.5f}", f"{odo.y:.5f}", f"{odo.theta:.5f}", "", "", "",
                           segname or "", "" if not math.isfinite(lat) else f"{lat:.4f}",
                           "" if not math.isfinite(herr) else f"{herr:.4f}", rec.mode))
            if rec.mode in DRIVING_MODES and prev_mode is not None and \
                    prev_mode not in DRIVING_MODES:
                drive_starts.append({"t": _r(t), "x": _r(p.x, 3), "y": _r(p.y, 3),
                                     "wall_ahead_m": _r(world.ray_distance(p.x, p.y, p.theta),
                                                        3)})
            prev_mode = rec.mode
            if rec.mode == "turning" and turn_start is None:
                turn_start = (t, unwrapped)
            elif rec.mode != "turning" and turn_start is not None:
                rot = unwrapped - turn_start[1]
                turns.append({"t_start": _r(turn_start[0]), "t_end": _r(t),
                              "rotation_rad": _r(rot), "direction": "left" if rot > 0 else "right",
                              "ended_in": rec.mode, "segment": segname})
                turn_start = None
            if rec.end_of_corridor:
                wall = world.ray_distance(p.x, p.y, p.theta)
                axis_wall = math.nan
                if segname is not None:
                    axis = world.segment(segname).heading
                    if abs(wrap_angle(p.theta - axis)) > math.pi / 2:
                        axis += math.pi
                    axis_wall = world.ray_distance(p.x, p.y, axis)
                end_detections.append({"index": rec.index, "t": _r(t), "x": _r(p.x, 3),
                                       "y": _r(p.y, 3), "theta": _r(p.theta, 3),
                                       "segment": segname, "wall_distance_m": _r(wall, 3),
                                       "wall_distance_axis_m": _r(axis_wall, 3)})
                # the goal wants the corridor's end ahead, not a side wall it is facing
                if goal.end_detection and axis_wall <= goal.end_max_wall_m:
                    met["end_detection"] = True
            # physics ------------------------------------------------------
            base.advance(dt)
            if robot.collided:
                stop_reason = "collision"
                break
            q = robot.true_pose
            if goal.points and any(math.hypot(q.x - gx, q.y - gy) <= goal.radius_m
                                   for gx, gy in goal.points):
                met["points"] = True
            if goal.distance_m is not None and robot.distance_m >= goal.distance_m:
                met["distance"] = True
            if follower is not None:  # a route's goal is the route, scored after the run
                if follower.finished:
                    stop_reason = "route done"
                    break
                continue
            if all(met.values()) and met_t is None:
                met_t = robot.t
                success = True
                if not keep_going:
                    stop_reason = "success"
                    break
    finally:
        base.close()
        traj_f.close()
        if seq is not None:
            seq.close()
        bag_summary = bag.close() if bag is not None else None

    if success and stop_reason == "collision":
        success = False  # a collision after the goal still fails the run
    route_table = None
    if follower is not None:
        from ..network.score import diagnose_route, path_lengths, score_route

        route_table = {**score_route(world, true_poses, follower.taken if not route else
                                     list(route), robot.collided),
                       **follower.summary()}
        if route:
            route_table["diagnosis"] = diagnose_route(
                route_table, route_table["follower_events"], path_lengths(true_poses),
                robot.collided, stop_reason)
        else:  # classifier alone: scored against the instructions it chose
            route_table["instructions"] = []
        success = bool(route_table["completed"]) if route else \
            bool(follower.finished and not robot.collided)
        met_t = robot.t if success else None
    final = robot.true_pose
    odo_final = robot.odom_pose
    walls_mean = [e["wall_distance_m"] for e in end_detections if e["wall_distance_m"] is not None]
    extra: dict[str, Any] = {
        "world": world.name,
        "world_source": world.source,
        "camera": world.camera.summary(),
        "description": world.description,
        "expected": world.expected,
        "note": world.note,
        "seed": seed,
        "goal": world.goal.describe(),
        "goal_met": met,
        "success": bool(success),
        "success_t": _r(met_t),
        "stop_reason": stop_reason,
        "seconds_limit": limit_s,
        "sim_seconds": _r(robot.t),
        "frame_rate_hz": cfg.frame_rate_hz,
        "collisions": int(robot.collided),
        "collision": None if not robot.collided else {
            "t": _r(robot.collision_t), "x": _r(robot.collision_pose.x, 3),
            "y": _r(robot.collision_pose.y, 3)},
        "distance_m": _r(robot.distance_m, 3),
        "lateral_rms_m": _r(math.sqrt(lat_sq / lat_n)) if lat_n else None,
        "lateral_max_m": _r(lat_max) if lat_n else None,
        "heading_rms_rad": _r(math.sqrt(head_sq / lat_n)) if lat_n else None,
        "lateral_frames": lat_n,
        "end_detections": end_detections,
        "end_wall_distance_mean_m": _r(float(np.mean(walls_mean)), 3) if walls_mean else None,
        "turns_taken": len(turns),
        "turns": turns,
        "corridor_changes": tracker.changes,
        "start_pose": [_r(v) for v in pose0],
        "final_pose": [_r(final.x), _r(final.y), _r(final.theta)],
        "final_odom_pose": [_r(odo_final.x), _r(odo_final.y), _r(odo_final.theta)],
        "odometry_final_error_m": _r(math.hypot(final.x - odo_final.x, final.y - odo_final.y)),
        "odometry_errors": {"wheel_radius_error_left": _r(robot.radius_error_left, 6),
                            "wheel_radius_error_right": _r(robot.radius_error_right, 6),
                            "track_error": world.odometry.track_error,
                            "slip_std": world.odometry.slip_std},
        "base": {"scheme": base.scheme, "commands": base.safety.commands,
                 "clamped": base.safety.clamped, "non_finite": base.safety.non_finite},
        "trajectory_csv": "trajectory.csv",
        "sensor": vision.summary(),
        "navigator_overrides": overrides,
        "illuminance_lux": world.illuminance_lux,
        "drive_starts": drive_starts,
        "drive_start_min_wall_m": min((d["wall_ahead_m"] for d in drive_starts
                                       if d["wall_ahead_m"] is not None), default=None),
    }
    if route_table is not None:
        extra["route"] = {**route_table, "side_percept": follower.cfg.side_percept}
    if seq is not None:
        extra["sequence"] = {"folder": "sequence", "frames": seq.count, **seq.describe()}
    if bag_summary is not None:
        extra["log_bag"] = bag_summary
    if teacher is not None:
        extra["teach"] = teacher.finish()
    write_json(out / "truth.json", world.to_dict())
    if plot:
        try:
            draw_path(world, out / "trajectory.csv", out / "path.png", end_detections,
                      extra["collision"], title=f"{world.name} seed {seed}: "
                      f"{'success' if success else 'FAIL'} ({stop_reason})")
            extra["path_png"] = "path.png"
        except ImportError:
            extra["path_png"] = None
            extra["path_png_note"] = ("path.png skipped: matplotlib is not installed "
                                      "(pip install 'lowres-nav[plot]')")
    else:
        extra["path_png"] = None
    if mapping:
        from ..mapping import finish_run

        # where the side strips meet the walls depends on the lens (the mapping's own
        # formula is the pinhole's)
        cam, half = world.camera, 0.5 * world.segments[0].width
        look = None if cam.lens == "pinhole" else strip_lookahead(cam, half, cfg.strip_fraction)
        extra.update(finish_run(out, ground_truth=world, corridor_half_width=half,
                                hfov_deg=cam.hfov_deg, lookahead_m=look, tilt_deg=cam.tilt_deg,
                                camera=cam.summary()))
    return log.close(extra)


def _teacher(folder: str | Path, world: World, seed: int, vision=None):
    from ..repeat.sim import SimTeacher

    return SimTeacher(folder, world, seed, sensor=vision)


# ---------------------------------------------------------------------------
# path drawing
# ---------------------------------------------------------------------------
def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """trajectory.csv -> columns (numbers as float arrays, empty cells NaN)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        vals = [r[j] for r in body]
        if name in ("segment", "mode"):
            out[name] = np.array(vals, dtype=object)
        else:
            out[name] = np.array([float(v) if v != "" else math.nan for v in vals])
    return out


def draw_path(world: World, trajectory_csv: Path, out_png: Path,
              end_detections: list[dict] | None = None, collision: dict | None = None,
              title: str = "") -> Path:
    """Floor plan (walls, lights, doors, distractors) with the true and odometry paths.

    Imports matplotlib lazily; raises ``ModuleNotFoundError`` without it.
    """
    import matplotlib  # noqa: F401  (ModuleNotFoundError tells the caller)

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    tr = read_trajectory(trajectory_csv)
    x0, x1, y0, y1 = world.bounds(margin=1.0)
    span = max(x1 - x0, y1 - y0)
    fig, ax = plt.subplots(figsize=(min(12, 3 + 9 * (x1 - x0) / span),
                                    min(12, 3 + 9 * (y1 - y0) / span)))
    for li in world.lights:
        ax.add_patch(Rectangle((li.x - li.size_x / 2, li.y - li.size_y / 2), li.size_x,
                               li.size_y, color="gold" if li.on else "0.8", lw=0, zorder=1))
    for w in world.walls:
        ax.plot([w.p0[0], w.p1[0]], [w.p0[1], w.p1[1]], color="k", lw=2, zorder=2)
    for f in world.features:
        if f.is_landmark:
            ax.plot(f.x, f.y, "s" if f.side in ("left", "start") else "*",
                    color="tab:brown", ms=6, zorder=3)
        else:
            ax.plot(f.x, f.y, "D", color="tab:orange", ms=8, zorder=3)
    ax.plot(tr["odom_x"], tr["odom_y"], "--", color="0.5", lw=1, label="odometry", zorder=4)
    ax.plot(tr["x"], tr["y"], color="tab:blue", lw=1.5, label="true path", zorder=5)
    if len(tr["x"]):
        ax.plot(tr["x"][0], tr["y"][0], "^", color="tab:green", ms=9, label="start", zorder=6)
    for gx, gy in world.goal.points:
        ax.add_patch(Circle((gx, gy), world.goal.radius_m, fill=False, color="tab:green",
                            ls=":", zorder=3))
    for e in end_detections or []:
        ax.plot(e["x"], e["y"], "x", color="tab:red", ms=9, mew=2, zorder=7)
    if end_detections:
        ax.plot([], [], "x", color="tab:red", label="end of corridor detected")
    if collision:
        ax.plot(collision["x"], collision["y"], "X", color="red", ms=14, label="collision",
                zorder=8)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
    return out_png
