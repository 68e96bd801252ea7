"""``lowres-nav profile``: where the time of one navigator step goes.

Runs the real :class:`~lowres_nav.navigator.Navigator` over real frames held in
memory (so disk and decoding do not count), in interleaved blocks of

* the *floor*: OpenCV's grayscale conversion plus area resize of the same
  frame, alone;
* the plain step, timed only from outside;
* the step with its per-stage timers on (``Navigator.stage_marks``),

and prints median and p99 µs per stage, frames per second on one core, the
CPU share at a camera rate, the step/floor ratio, and how much the stage
timers themselves cost. OpenCV is pinned to one thread for the run.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from firmware_bridge.base import sanitize_command
from firmware_bridge.kinematics import DriveConfig
from firmware_bridge.odrive import encode_set_input_vel

from .errors import UsageError
from .navigator import Navigator

COMMAND_STAGE = "command encoding"
DEFAULT_SEQUENCE = "sim_straight_end"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "profile", help="per-stage time budget of the navigator on real frames",
        description="Time every stage of Navigator.step on real frames held in memory and "
                    "compare with the cost of OpenCV's gray conversion + area resize alone.")
    p.add_argument("--source", metavar="FOLDER|VIDEO|sim:WORLD[?camera=PROFILE]",
                   help=f"frames to use (default: the bundled data/{DEFAULT_SEQUENCE})")
    p.add_argument("--frames", type=int, default=3000, metavar="N",
                   help="steps to time in each of the three passes (default %(default)s)")
    p.add_argument("--size", default="320x240", metavar="WxH",
                   help="resize frames to this camera size, as BGR (default %(default)s)")
    p.add_argument("--rate", type=float, default=30.0, metavar="HZ",
                   help="camera rate for the CPU-share column (default %(default)s)")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--kernel", choices=("auto", "numba", "numpy"), default="auto",
                   help="the navigator's percepts (and with --repeat the repeat matcher, with "
                        "--events the event framer): the numba kernel, the numpy reference, "
                        "or auto (numba when installed; default). With the kernel, the numpy "
                        "path's step is timed too, in the same interleaved blocks")
    p.add_argument("--repeat", metavar="ROUTE_DIR",
                   help="time the teach-and-repeat controller's step on this route instead "
                        "(frames: --source, default rendered along the route's sim teach)")
    p.add_argument("--events", metavar="EVENT_FILE",
                   help="time the event path instead: events -> the navigator's frame (the "
                        "default integrated representation) -> Navigator.step, per frame, on "
                        "this recording (e.g. $LOWRES_NAV_SHARED/data/events_dvs128_building/"
                        "building_events.txt), looped")
    p.set_defaults(func=_cmd_profile)


def default_source() -> Path | str:
    """The bundled sequence (repository checkout or current folder), else sim:straight."""
    for root in (Path(__file__).resolve().parents[1], Path.cwd()):
        cand = root / "data" / DEFAULT_SEQUENCE
        if cand.is_dir():
            return cand
    return "sim:straight"


def load_frames(source: Path | str, size: tuple[int, int], limit: int = 600) -> list[np.ndarray]:
    """Up to ``limit`` BGR frames of ``size`` (w, h) from a folder, video or sim:WORLD."""
    w, h = size
    raw: list[np.ndarray] = []
    if isinstance(source, str) and source.startswith("sim:"):
        raw = _sim_frames(source, limit)
    else:
        from .sources import open_source

        for _name, frame, _reason in open_source(source):
            if frame is not None:
                raw.append(frame)
            if len(raw) >= limit:
                break
    if not raw:
        raise UsageError(f"no decodable frames in {source}")
    out = []
    for f in raw:
        if f.ndim == 2:
            f = cv2.cvtColor(f, cv2.COLOR_GRAY2BGR)
        if f.shape[:2] != (h, w):
            f = cv2.resize(f, (w, h), interpolation=cv2.INTER_LINEAR)
        out.append(np.ascontiguousarray(f))
    return out


def _sim_frames(spec: str, limit: int) -> list[np.ndarray]:
    """Frames rendered driving straight down the world's first corridor at 0.4 m/s
    (``sim:WORLD[?camera=PROFILE]``)."""
    from .sim.render import Renderer
    from .sim.world import load_world
    from .sources.cameras import parse_sim_spec

    world_name, profile = parse_sim_spec(spec, "--source")
    world = load_world(world_name, camera=profile)
    renderer = Renderer(world)
    x, y, th = world.start_pose
    frames = []
    step = 0.4 / 30.0
    while len(frames) < limit:
        frames.append(renderer.render(x, y, th, 0.4, 0.0))
        x += step * math.cos(th)
        y += step * math.sin(th)
        if world.ray_distance(x, y, th) < 1.0:
            x, y, th = world.start_pose
    return frames


def _pct(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if values.size else math.nan


def make_navigator(kernel: str = "auto") -> Navigator:
    """A default navigator on the ``kernel`` path, warmed up (compiled or loaded)."""
    from .errors import ConfigError

    try:
        nav = Navigator(kernel=kernel)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    nav.warm_up()
    return nav


def run_profile(source: Path | str | None = None, frames: int = 3000,
                size: tuple[int, int] = (320, 240), rate: float = 30.0,
                blocks: int = 6, kernel: str = "auto") -> dict[str, Any]:
    """Measure and return the profile as a dict (see module docstring). On the kernel
    path a fourth pass times the numpy path's plain step in the same blocks."""
    if frames < blocks:
        raise UsageError(f"--frames must be at least {blocks}")
    src = default_source() if source is None else source
    data = load_frames(src, size)
    nav_plain, nav_staged = make_navigator(kernel), make_navigator(kernel)
    nav_ref = Navigator(kernel="numpy") if nav_plain.kernel != "numpy" else None
    step_stages = nav_staged.stages
    stage_names = step_stages + (COMMAND_STAGE,)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        drive = DriveConfig()
        per_block = math.ceil(frames / blocks)
        floor_ns, plain_ns, staged_total_ns, ref_ns = [], [], [], []
        stage_ns = [[] for _ in stage_names]
        nav_staged.stage_marks = []
        marks = nav_staged.stage_marks
        dt = 1.0 / rate
        n = len(data)
        perf = time.perf_counter_ns
        k_plain = k_staged = k_ref = 0
        for _ in range(blocks):
            for i in range(per_block):  # the floor
                f = data[i % n]
                t0 = perf()
                cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (32, 24),
                           interpolation=cv2.INTER_AREA)
                floor_ns.append(perf() - t0)
            for i in range(per_block):  # plain step + command encoding
                f = data[k_plain % n]
                t0 = perf()
                rec = nav_plain.step(f, k_plain * dt)
                _encode(rec.v, rec.omega, drive)
                plain_ns.append(perf() - t0)
                k_plain += 1
            for i in range(per_block):  # step with stage timers
                f = data[k_staged % n]
                t0 = perf()
                rec = nav_staged.step(f, k_staged * dt)
                t1 = perf()
                _encode(rec.v, rec.omega, drive)
                t2 = perf()
                staged_total_ns.append(t2 - t0)
                for j in range(len(step_stages)):
                    stage_ns[j].append(marks[j + 1] - marks[j])
                stage_ns[-1].append(t2 - t1)
                k_staged += 1
            for i in range(per_block if nav_ref is not None else 0):  # the numpy path
                f = data[k_ref % n]
                t0 = perf()
                rec = nav_ref.step(f, k_ref * dt)
                _encode(rec.v, rec.omega, drive)
                ref_ns.append(perf() - t0)
                k_ref += 1
    finally:
        cv2.setNumThreads(threads)

    us = lambda a: np.asarray(a, dtype=np.float64) / 1000.0  # noqa: E731
    floor, plain, staged = us(floor_ns), us(plain_ns), us(staged_total_ns)
    stages = []
    for name, vals in zip(stage_names, stage_ns):
        v = us(vals)
        stages.append({"stage": name, "median_us": _pct(v, 50), "p99_us": _pct(v, 99)})
    total_med = _pct(plain, 50)
    result = {
        "source": str(src), "frames_in_memory": n, "steps_per_pass": len(plain_ns),
        "size": f"{size[0]}x{size[1]}", "rate_hz": rate, "opencv_threads": 1,
        "kernel": nav_plain.kernel,
        "stages": stages,
        "total": {"median_us": total_med, "p99_us": _pct(plain, 99)},
        "total_with_stage_timers": {"median_us": _pct(staged, 50), "p99_us": _pct(staged, 99)},
        "stage_timer_overhead_pct": 100.0 * (_pct(staged, 50) / total_med - 1.0),
        "floor_gray_resize": {"median_us": _pct(floor, 50), "p99_us": _pct(floor, 99)},
        "ratio_step_to_floor": total_med / _pct(floor, 50),
        "fps_one_core": 1e6 / total_med,
        "cpu_share_pct_at_rate": 100.0 * total_med * 1e-6 * rate,
    }
    if ref_ns:
        ref = us(ref_ns)
        result["numpy_path"] = {"median_us": _pct(ref, 50), "p99_us": _pct(ref, 99),
                                "ratio_to_floor": _pct(ref, 50) / _pct(floor, 50),
                                "ratio_to_kernel": _pct(ref, 50) / total_med}
    return result


def _encode(v: float, omega: float, drive: DriveConfig) -> tuple[bytes, bytes]:
    """What a base does with a command: sanitise, wheel kinematics, two ODrive frames."""
    cmd = sanitize_command(v, omega, drive)
    vl, vr = drive.wheel_speeds(cmd.v, cmd.omega)
    return (encode_set_input_vel(drive.motor_turns_per_s(vl, drive.left_sign)),
            encode_set_input_vel(drive.motor_turns_per_s(vr, drive.right_sign)))


def format_table(r: dict[str, Any]) -> str:
    lines = [f"lowres-nav profile: {r['steps_per_pass']} steps on {r['frames_in_memory']} frames "
             f"from {r['source']}, {r['size']} BGR, OpenCV on 1 thread, "
             f"percepts on the {r.get('kernel', 'numpy')} path",
             "", f"{'stage':<24}{'median us':>11}{'p99 us':>10}{'share':>8}"]
    total = r["total"]["median_us"]
    staged = r["total_with_stage_timers"]["median_us"]
    for s in r["stages"]:
        share = 100.0 * s["median_us"] / staged if staged else math.nan
        lines.append(f"{s['stage']:<24}{s['median_us']:>11.1f}{s['p99_us']:>10.1f}{share:>7.1f}%")
    lines.append("-" * 53)
    lines.append(f"{'total (no stage timers)':<24}{total:>11.1f}{r['total']['p99_us']:>10.1f}")
    lines.append(f"{'total (stage timers on)':<24}{staged:>11.1f}"
                 f"{r['total_with_stage_timers']['p99_us']:>10.1f}")
    lines.append("")
    lines.append(f"frames per second on one core: {r['fps_one_core']:,.0f}")
    lines.append(f"CPU share at {r['rate_hz']:g} Hz: {r['cpu_share_pct_at_rate']:.2f} % of one core")
    lines.append(f"floor (cv2 gray + area resize alone): {r['floor_gray_resize']['median_us']:.1f} us; "
                 f"step / floor = {r['ratio_step_to_floor']:.2f} (target <= 2; the 2008 reference: 3.9)")
    lines.append(f"stage timers change the median total by {r['stage_timer_overhead_pct']:+.1f} % "
                 f"(measured with and without them in interleaved blocks)")
    ref = r.get("numpy_path")
    if ref:
        lines.append(f"numpy path (same blocks): median {ref['median_us']:.1f} us, p99 "
                     f"{ref['p99_us']:.1f} us; step / floor = {ref['ratio_to_floor']:.2f}; "
                     f"numpy / kernel = {ref['ratio_to_kernel']:.2f}")
    return "\n".join(lines)


def _cmd_profile(args) -> int:
    from .sources import parse_size

    size = parse_size(args.size, "--size")
    if args.frames <= 0:
        raise UsageError("--frames must be positive")
    if not args.rate > 0:
        raise UsageError("--rate must be positive")
    source = args.source
    if source is not None and not source.startswith("sim:"):
        source = Path(source)
    if args.events:
        print("profiling the event path ...", file=sys.stderr)
        result = run_events_profile(args.events, args.frames, args.rate, kernel=args.kernel)
        print(format_events_table(result))
        if args.json:
            from .runlog import write_json

            write_json(Path(args.json), result)
        return 0
    if args.repeat:
        print("profiling the repeat step ...", file=sys.stderr)
        result = run_repeat_profile(args.repeat, source, args.frames, size, args.rate,
                                    kernel=args.kernel)
        print(format_repeat_table(result))
        if args.json:
            from .runlog import write_json

            write_json(Path(args.json), result)
        return 0
    print("profiling ...", file=sys.stderr)
    result = run_profile(source, args.frames, size, args.rate, kernel=args.kernel)
    print(format_table(result))
    if args.json:
        from .runlog import write_json

        write_json(Path(args.json), result)
    return 0


# ---------------------------------------------------------------------------
# the teach-and-repeat step
# ---------------------------------------------------------------------------
def _route_frames(route_dir: Path, route, limit: int) -> list[np.ndarray]:
    """Frames rendered along a sim-taught route's true path (every teach pose, in order)."""
    from .repeat.evaluate import read_tum
    from .repeat.route import TEACH_TRUTH_TUM
    from .sim.render import Renderer
    from .sim.world import load_world

    src = route.source or {}
    truth = route_dir / TEACH_TRUTH_TUM
    if src.get("kind") != "sim" or not truth.is_file():
        raise UsageError(f"{route_dir} was not taught in the simulator: give --source FOLDER "
                         "with frames of the route")
    ws = src.get("world_source")
    world = load_world(ws if ws and Path(ws).is_file() else src["world"])
    tr = read_tum(truth)
    renderer = Renderer(world, seed=11)
    step = max(1, len(tr) // limit)
    return [renderer.render(tr.x[i], tr.y[i], tr.theta[i]) for i in range(0, len(tr), step)]


def run_repeat_profile(route_dir, source=None, frames: int = 3000,
                       size: tuple[int, int] = (320, 240), rate: float = 30.0,
                       blocks: int = 6, kernel: str = "auto") -> dict[str, Any]:
    """Median / p99 of ``RepeatController.step`` against the navigator's step and the floor.

    Frames (BGR at ``size``) are held in memory; the odometry fed to the controller
    advances the route's mean keyframe spacing per frame in a straight line, so the
    controller walks the route (and starts again at its end). Three interleaved passes
    as in :func:`run_profile`: floor, navigator step, repeat step; with the compiled
    matcher a fourth, in the same blocks, times the numpy controller's step.
    """
    from firmware_bridge.base import Odometry

    from .errors import ConfigError
    from .repeat import RepeatController, load_route

    route_dir = Path(route_dir)
    route = load_route(route_dir, expect_size=(32, 24))
    if frames < blocks:
        raise UsageError(f"--frames must be at least {blocks}")
    raw = load_frames(source, size) if source is not None else None
    if raw is None:
        raw = [cv2.resize(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR), size)
               for f in _route_frames(route_dir, route, 600)]
    data = [f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in raw]
    n = len(data)
    per_frame_m = route.route_length_m / max(n, 1)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        try:
            ctrl = RepeatController(route, kernel=kernel)
        except ConfigError as exc:
            raise UsageError(str(exc)) from None
        ctrl.warm_up()
        ref = RepeatController(route, kernel="numpy") if ctrl.kernel != "numpy" else None
        nav = make_navigator(kernel)
        per_block = math.ceil(frames / blocks)
        floor_ns, nav_ns, rep_ns, ref_ns = [], [], [], []
        k_ref, x_ref = 0, 0.0
        perf = time.perf_counter_ns
        k_nav = k_rep = 0
        x = 0.0
        dt = 1.0 / rate

        def repeat_block(controller, k: int, x: float, out: list) -> tuple[int, float]:
            """Time ``per_block`` repeat steps, driving along the route at a constant
            speed from frame ``k`` at ``x`` m (restarting at the route's first frame)."""
            for _ in range(per_block):
                j = k % n
                if j == 0:
                    controller.reset()
                    x = 0.0
                odo = Odometry(k * dt, x, 0.0, 0.0)
                t0 = perf()
                controller.step(data[j], k * dt, odo)
                out.append(perf() - t0)
                x += per_frame_m
                k += 1
            return k, x

        for _ in range(blocks):
            for i in range(per_block):
                f = data[i % n]
                t0 = perf()
                cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (32, 24),
                           interpolation=cv2.INTER_AREA)
                floor_ns.append(perf() - t0)
            for i in range(per_block):
                f = data[k_nav % n]
                t0 = perf()
                nav.step(f, k_nav * dt)
                nav_ns.append(perf() - t0)
                k_nav += 1
            k_rep, x = repeat_block(ctrl, k_rep, x, rep_ns)
            if ref is not None:  # the numpy controller, in the same block
                k_ref, x_ref = repeat_block(ref, k_ref, x_ref, ref_ns)
    finally:
        cv2.setNumThreads(threads)
    us = lambda a: np.asarray(a, dtype=np.float64) / 1000.0  # noqa: E731
    floor, navs, reps = us(floor_ns), us(nav_ns), us(rep_ns)
    result = {"route": str(route_dir), "keyframes": len(route.keyframes), "kernel": ctrl.kernel,
            "source": str(source) if source is not None else "rendered along the route",
            "frames_in_memory": n, "steps_per_pass": len(rep_ns), "size": f"{size[0]}x{size[1]}",
            "rate_hz": rate, "opencv_threads": 1,
            "repeat_step": {"median_us": _pct(reps, 50), "p99_us": _pct(reps, 99)},
            "navigator_step": {"median_us": _pct(navs, 50), "p99_us": _pct(navs, 99)},
            "floor_gray_resize": {"median_us": _pct(floor, 50), "p99_us": _pct(floor, 99)},
            "ratio_repeat_to_navigator": _pct(reps, 50) / _pct(navs, 50),
            "ratio_repeat_to_floor": _pct(reps, 50) / _pct(floor, 50),
            "fps_one_core": 1e6 / _pct(reps, 50),
            "cpu_share_pct_at_rate": 100.0 * _pct(reps, 50) * 1e-6 * rate}
    if ref_ns:
        refs = us(ref_ns)
        result["numpy_path"] = {"median_us": _pct(refs, 50), "p99_us": _pct(refs, 99),
                                "ratio_to_floor": _pct(refs, 50) / _pct(floor, 50),
                                "ratio_to_kernel": _pct(refs, 50) / _pct(reps, 50),
                                "fps_one_core": 1e6 / _pct(refs, 50)}
    return result


def format_repeat_table(r: dict[str, Any]) -> str:
    lines = [f"lowres-nav profile --repeat: {r['steps_per_pass']} steps per pass on "
             f"{r['frames_in_memory']} frames ({r['source']}), {r['size']} BGR, route of "
             f"{r['keyframes']} keyframes, OpenCV on 1 thread, matcher on the "
             f"{r.get('kernel', 'numpy')} path", "",
             f"{'step':<34}{'median us':>11}{'p99 us':>10}"]
    for label, key in (("repeat step (RepeatController)", "repeat_step"),
                       ("navigator step (Navigator)", "navigator_step"),
                       ("floor (cv2 gray + area resize)", "floor_gray_resize")):
        lines.append(f"{label:<34}{r[key]['median_us']:>11.1f}{r[key]['p99_us']:>10.1f}")
    lines += ["", f"repeat / navigator = {r['ratio_repeat_to_navigator']:.2f}, "
                  f"repeat / floor = {r['ratio_repeat_to_floor']:.2f}",
              f"frames per second on one core: {r['fps_one_core']:,.0f}; CPU share at "
              f"{r['rate_hz']:g} Hz: {r['cpu_share_pct_at_rate']:.2f} % of one core"]
    ref = r.get("numpy_path")
    if ref:
        lines.append(f"numpy controller (same blocks): median {ref['median_us']:.1f} us, p99 "
                     f"{ref['p99_us']:.1f} us; repeat / floor = {ref['ratio_to_floor']:.2f}; "
                     f"{ref['fps_one_core']:,.0f} frames/s; numpy / kernel = "
                     f"{ref['ratio_to_kernel']:.2f}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# the event path
# ---------------------------------------------------------------------------
def run_events_profile(path, frames: int = 3000, rate: float = 30.0, blocks: int = 6,
                       kernel: str = "auto", size: tuple[int, int] = (320, 240)
                       ) -> dict[str, Any]:
    """Median / p99 per navigator frame of the event path: pushing the frame period's
    events into an :class:`~lowres_nav.events.frames.EventFramer` (default
    :class:`~lowres_nav.events.frames.FrameSpec`) and making the frame, then
    ``Navigator.step`` on it (the event-frame settings), against the frame camera's
    floor (gray + area resize of ``size`` BGR frames of the bundled sequence), in
    interleaved blocks. The recording is cut into frame periods and looped (a new framer
    at each loop, outside the timing)."""
    from .errors import ConfigError, InputError
    from .events.frames import EventFramer, FrameSpec
    from .events.io import read_events
    from .events.tuning import event_navigator_config

    if frames < blocks:
        raise UsageError(f"--frames must be at least {blocks}")
    try:
        rec = read_events(path)
    except InputError as exc:
        raise UsageError(str(exc)) from None
    ev = rec.events
    if len(ev) == 0:
        raise UsageError(f"{path}: no events")
    period = int(round(1e6 / rate))
    t0 = int(ev.t[0])
    n_frames = max(1, (int(ev.t[-1]) - t0) // period)
    cuts = np.searchsorted(ev.t, t0 + period * np.arange(n_frames + 1), side="left")
    chunks = [ev[cuts[k]:cuts[k + 1]] for k in range(n_frames)]
    ends = [t0 + period * (k + 1) for k in range(n_frames)]
    spec = FrameSpec()
    try:
        nav = Navigator(event_navigator_config(), kernel=kernel)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    nav.warm_up()
    # the path asked for and, when it is the kernel, the numpy path in the same blocks
    paths = [{"kernel": nav.kernel, "nav": nav, "framing": [], "total": []}]
    if nav.kernel != "numpy":
        paths.append({"kernel": "numpy", "nav": Navigator(event_navigator_config(), kernel="numpy"),
                      "framing": [], "total": []})
    camera = load_frames(default_source(), size)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        per_block = math.ceil(frames / blocks)
        floor_ns = []
        perf = time.perf_counter_ns
        for p in paths:
            p["framer"], p["k"] = EventFramer(spec, rec.sensor_size, kernel=p["kernel"]), 0
        for _ in range(blocks):
            for i in range(per_block):
                f = camera[i % len(camera)]
                t_a = perf()
                cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (32, 24),
                           interpolation=cv2.INTER_AREA)
                floor_ns.append(perf() - t_a)
            for p in paths:
                path_nav, frame_ns, step_ns = p["nav"], p["framing"], p["total"]
                k = p["k"]
                for i in range(per_block):
                    j = k % n_frames
                    if j == 0:
                        p["framer"] = EventFramer(spec, rec.sensor_size, kernel=p["kernel"])
                        path_nav.reset()
                    framer = p["framer"]
                    t_a = perf()
                    framer.push(chunks[j])
                    img = framer.frame(ends[j])
                    t_b = perf()
                    path_nav.step(img, k / rate)
                    t_c = perf()
                    frame_ns.append(t_b - t_a)
                    step_ns.append(t_c - t_a)
                    k += 1
                p["k"] = k
    finally:
        cv2.setNumThreads(threads)
    us = lambda a: np.asarray(a, dtype=np.float64) / 1000.0  # noqa: E731
    floor = us(floor_ns)
    framing, total = us(paths[0]["framing"]), us(paths[0]["total"])
    med = _pct(total, 50)
    result = {"events": str(path), "sensor": f"{rec.width}x{rec.height}",
              "events_per_frame": len(ev) / n_frames, "frame_periods": n_frames,
              "steps_per_pass": len(total), "rate_hz": rate, "kernel": nav.kernel,
              "representation": spec.representation, "binning": spec.binning,
              "event_framing": {"median_us": _pct(framing, 50), "p99_us": _pct(framing, 99)},
              "navigator_step": {"median_us": _pct(total - framing, 50),
                                 "p99_us": _pct(total - framing, 99)},
              "event_path": {"median_us": med, "p99_us": _pct(total, 99)},
              "floor_gray_resize": {"median_us": _pct(floor, 50), "p99_us": _pct(floor, 99)},
              "ratio_event_path_to_floor": med / _pct(floor, 50),
              "fps_one_core": 1e6 / med, "cpu_share_pct_at_rate": 100.0 * med * 1e-6 * rate}
    if len(paths) > 1:
        framing_r, total_r = us(paths[1]["framing"]), us(paths[1]["total"])
        med_r = _pct(total_r, 50)
        result["numpy_path"] = {
            "event_framing": {"median_us": _pct(framing_r, 50), "p99_us": _pct(framing_r, 99)},
            "navigator_step": {"median_us": _pct(total_r - framing_r, 50),
                               "p99_us": _pct(total_r - framing_r, 99)},
            "event_path": {"median_us": med_r, "p99_us": _pct(total_r, 99)},
            "ratio_event_path_to_floor": med_r / _pct(floor, 50),
            "ratio_to_kernel": med_r / med, "fps_one_core": 1e6 / med_r}
    return result


def format_events_table(r: dict[str, Any]) -> str:
    lines = [f"lowres-nav profile --events: {r['steps_per_pass']} navigator frames from "
             f"{r['events']} ({r['sensor']} sensor, {r['events_per_frame']:.0f} events a frame "
             f"at {r['rate_hz']:g} Hz, {r['representation']} / {r['binning']}), percepts on "
             f"the {r['kernel']} path", "",
             f"{'stage':<34}{'median us':>11}{'p99 us':>10}"]
    for label, key in (("events -> frame (EventFramer)", "event_framing"),
                       ("navigator step", "navigator_step"),
                       ("event path (both)", "event_path"),
                       ("floor (cv2 gray + area resize)", "floor_gray_resize")):
        lines.append(f"{label:<34}{r[key]['median_us']:>11.1f}{r[key]['p99_us']:>10.1f}")
    lines += ["", f"event path / floor = {r['ratio_event_path_to_floor']:.2f}; frames per second "
                  f"on one core: {r['fps_one_core']:,.0f}; CPU share at {r['rate_hz']:g} Hz: "
                  f"{r['cpu_share_pct_at_rate']:.2f} % of one core"]
    ref = r.get("numpy_path")
    if ref:
        lines += ["", "numpy path (same blocks):"]
        for label, key in (("events -> frame (EventFramer)", "event_framing"),
                           ("navigator step", "navigator_step"),
                           ("event path (both)", "event_path")):
            lines.append(f"{label:<34}{ref[key]['median_us']:>11.1f}{ref[key]['p99_us']:>10.1f}")
        lines.append(f"event path / floor = {ref['ratio_event_path_to_floor']:.2f}; "
                     f"{ref['fps_one_core']:,.0f} frames/s; numpy / kernel = "
                     f"{ref['ratio_to_kernel']:.2f}")
    return "\n".join(lines)
