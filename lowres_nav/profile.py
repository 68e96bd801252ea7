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

``--realtime`` times as a robot's control loop would run: the process pinned to
one core, SCHED_FIFO (when permitted; a one-line note and normal scheduling
otherwise), the garbage collector frozen and disabled during the timed passes,
and the passes cut into short blocks with a pause after each (see
:func:`timing_conditions`).
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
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
                   help="the navigator's percepts (and with --repeat the repeat step, with "
                        "--events the event framer): the numba kernel, the numpy reference, "
                        "or auto (numba when installed; default). With the kernel, the numpy "
                        "path's step is timed too, in the same interleaved blocks")
    p.add_argument("--repeat", metavar="ROUTE_DIR",
                   help="time the teach-and-repeat controller's step on this route instead "
                        "(frames: --source, default rendered along the route's sim teach)")
    p.add_argument("--realtime", action="store_true",
                   help="time as a control loop runs: pinned to one core, SCHED_FIFO (root or "
                        "CAP_SYS_NICE; otherwise a note and normal scheduling), the garbage "
                        "collector frozen and off while timing, blocks of at most "
                        f"{REALTIME_BLOCK} steps with a {REALTIME_PAUSE_S * 1e3:g} ms pause "
                        "after each (keeps the kernel's RT throttling away and the machine "
                        "responsive)")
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


def _dist(values: np.ndarray) -> dict[str, float]:
    """Median, p99, p99.9 and max (µs) of one pass, and p99 / median."""
    med = _pct(values, 50)
    p99 = _pct(values, 99)
    return {"median_us": med, "p99_us": p99, "p999_us": _pct(values, 99.9),
            "max_us": float(values.max()) if values.size else math.nan,
            "p99_over_median": p99 / med if med > 0 else math.nan}


# ---------------------------------------------------------------------------
# timing conditions (--realtime)
# ---------------------------------------------------------------------------
#: with --realtime, no pass runs more than this many steps back to back ...
REALTIME_BLOCK = 1000
#: ... and each pass is followed by this pause (s): the RT task gives the core back
#: well inside the kernel's RT throttling budget (95 % of each second by default)
REALTIME_PAUSE_S = 0.05
#: SCHED_FIFO priority asked for (1..99; above every normal task, below the kernel's
#: own RT threads at 99)
REALTIME_PRIORITY = 10


@contextlib.contextmanager
def timing_conditions(realtime: bool, warn=None):
    """The conditions of the timed passes; yields a dict describing them (it goes into
    the results as ``timing``) with a ``pause()`` to call after each pass.

    Without ``realtime``: nothing changes, ``pause`` does nothing. With it: the process
    pinned to one core (the highest-numbered it may use: CPU 0 takes more of the
    machine's interrupts), SCHED_FIFO at :data:`REALTIME_PRIORITY` (when it is not
    permitted, the note goes to ``warn`` and the run goes on with normal scheduling),
    the garbage collector frozen (``gc.freeze``: what exists is never scanned) and
    disabled; ``pause`` sleeps :data:`REALTIME_PAUSE_S`. Everything is restored on exit.
    """
    warn = warn if warn is not None else (lambda msg: print(msg, file=sys.stderr))
    info: dict[str, Any] = {"realtime": bool(realtime), "cpu": None, "policy": "SCHED_OTHER",
                            "gc": "on", "notes": [], "load_average_before": _load_note()}
    if not realtime:
        info["host_jitter"] = host_jitter()
        try:
            yield info, (lambda: None)
        finally:
            info["load_average_after"] = _load_note()
        return

    def note(msg: str) -> None:
        info["notes"].append(msg)
        warn(f"lowres-nav profile: {msg}")

    old_affinity = old_policy = old_param = None
    try:
        old_affinity = os.sched_getaffinity(0)
        cpu = max(old_affinity)
        os.sched_setaffinity(0, {cpu})
        info["cpu"] = cpu
    except (AttributeError, OSError) as exc:
        note(f"could not pin to one core ({exc}): timing on any core")
        old_affinity = None
    try:
        old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
        info["policy"] = f"SCHED_FIFO priority {REALTIME_PRIORITY}"
    except (AttributeError, OSError) as exc:
        reason = "not permitted (needs root or CAP_SYS_NICE)" if isinstance(
            exc, PermissionError) else str(exc)
        note(f"SCHED_FIFO {reason}: timing with normal scheduling")
        old_policy = None
    was_enabled, was_frozen = gc.isenabled(), gc.get_freeze_count() > 0
    gc.collect()
    gc.freeze()
    gc.disable()
    info["gc"] = "frozen and disabled while timing"
    try:
        info["host_jitter"] = host_jitter()
        yield info, (lambda: time.sleep(REALTIME_PAUSE_S))
    finally:
        info["load_average_after"] = _load_note()
        if was_enabled:
            gc.enable()
        if not was_frozen:  # a freeze made before (the live loop's) stays
            gc.unfreeze()
        if old_policy is not None:
            os.sched_setscheduler(0, old_policy, old_param)
        if old_affinity is not None:
            os.sched_setaffinity(0, old_affinity)


def host_jitter(seconds: float = 0.2, threshold_us: float = 20.0) -> dict[str, float]:
    """The host's own interruptions, under the current conditions: a loop that does
    nothing but read the clock for ``seconds``; every gap between two readings over
    ``threshold_us`` is time the process did not have (an interrupt, a scheduler
    slice given to another task, the hypervisor running something else)."""
    perf = time.perf_counter_ns
    thr = int(threshold_us * 1000)
    gaps = []
    last = start = perf()
    end = start + int(seconds * 1e9)
    while last < end:
        now = perf()
        if now - last > thr:
            gaps.append(now - last)
        last = now
    g = np.asarray(gaps, dtype=np.float64) / 1000.0
    span = (last - start) / 1e9
    return {"seconds": span, "threshold_us": threshold_us, "gaps_per_s": g.size / span,
            "lost_pct": 100.0 * g.sum() / 1e6 / span,
            "median_us": float(np.median(g)) if g.size else 0.0,
            "max_us": float(g.max()) if g.size else 0.0}


def _passes(frames: int, blocks: int, realtime: bool) -> tuple[int, int]:
    """(blocks, steps per pass in a block) for ``frames`` steps a pass; with
    ``realtime`` no block longer than :data:`REALTIME_BLOCK`."""
    if realtime:
        blocks = max(blocks, math.ceil(frames / REALTIME_BLOCK))
    return blocks, math.ceil(frames / blocks)


def _load_note() -> str:
    try:
        one, five, _ = os.getloadavg()
        return f"{one:.2f} (1 min), {five:.2f} (5 min)"
    except OSError:
        return "unknown"


def floor_pass(frames: list[np.ndarray], steps: int, out: list[int]) -> None:
    """The floor, ``steps`` times: OpenCV's gray conversion + area resize of the BGR
    ``frames`` in turn, alone; each one's ns appended to ``out``."""
    perf = time.perf_counter_ns
    n = len(frames)
    for i in range(steps):
        f = frames[i % n]
        t0 = perf()
        cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (32, 24), interpolation=cv2.INTER_AREA)
        out.append(perf() - t0)


def step_pass(nav: Navigator, frames: list[np.ndarray], k: int, steps: int, dt: float,
              drive: DriveConfig, out: list[int]) -> int:
    """``steps`` navigator steps + command encoding from frame number ``k`` (time
    ``k * dt`` s, the frames in turn), each one's ns appended to ``out``; returns the
    next frame number."""
    perf = time.perf_counter_ns
    n = len(frames)
    for _ in range(steps):
        f = frames[k % n]
        t0 = perf()
        rec = nav.step(f, k * dt)
        _encode(rec.v, rec.omega, drive)
        out.append(perf() - t0)
        k += 1
    return k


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
                blocks: int = 6, kernel: str = "auto", realtime: bool = False
                ) -> dict[str, Any]:
    """Measure and return the profile as a dict (see module docstring). On the kernel
    path a fourth pass times the numpy path's plain step in the same blocks.
    ``realtime``: see :func:`timing_conditions`."""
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
        blocks, per_block = _passes(frames, blocks, realtime)
        floor_ns, plain_ns, staged_total_ns, ref_ns = [], [], [], []
        stage_ns = [[] for _ in stage_names]
        nav_staged.stage_marks = []
        marks = nav_staged.stage_marks
        dt = 1.0 / rate
        n = len(data)
        perf = time.perf_counter_ns
        k_plain = k_staged = k_ref = 0
        with timing_conditions(realtime) as (timing, pause):
            for _ in range(blocks):
                floor_pass(data, per_block, floor_ns)
                pause()
                # plain step + command encoding
                k_plain = step_pass(nav_plain, data, k_plain, per_block, dt, drive, plain_ns)
                pause()
                for i in range(per_block):  # step with stage timers
                    f = data[k_staged % n]
                    t0 = perf()
                    rec = nav_staged.step(f, k_staged * dt)
                    t1 = perf()
                    _encode(rec.v, rec.omega, drive)
                    t2 = perf()
                    staged_total_ns.append(t2 - t0)
                    _append_stages(stage_ns, marks, t2 - t1)
                    k_staged += 1
                pause()
                if nav_ref is not None:  # the numpy path
                    k_ref = step_pass(nav_ref, data, k_ref, per_block, dt, drive, ref_ns)
                    pause()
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
        "timing": _timing_summary(timing, blocks, per_block),
        "stages": stages,
        "total": _dist(plain),
        "total_with_stage_timers": {"median_us": _pct(staged, 50), "p99_us": _pct(staged, 99)},
        "stage_timer_overhead_pct": 100.0 * (_pct(staged, 50) / total_med - 1.0),
        "floor_gray_resize": _dist(floor),
        "ratio_step_to_floor": total_med / _pct(floor, 50),
        "fps_one_core": 1e6 / total_med,
        "cpu_share_pct_at_rate": 100.0 * total_med * 1e-6 * rate,
    }
    if ref_ns:
        ref = us(ref_ns)
        result["numpy_path"] = {**_dist(ref), "ratio_to_floor": _pct(ref, 50) / _pct(floor, 50),
                                "ratio_to_kernel": _pct(ref, 50) / total_med}
    return result


def _timing_summary(timing: dict[str, Any], blocks: int, per_block: int) -> dict[str, Any]:
    return {**timing, "blocks": blocks, "steps_per_block": per_block}


def format_timing(r: dict[str, Any]) -> str:
    """One line: how the passes were timed, and the load average around them."""
    tm = r.get("timing") or {}
    if tm.get("realtime"):
        how = (f"--realtime: CPU {tm['cpu'] if tm['cpu'] is not None else 'any'}, "
               f"{tm['policy']}, gc {tm['gc']}, ")
    else:
        how = "normal scheduling, gc on, "
    line = (f"timing: {how}{tm.get('blocks', '?')} blocks of {tm.get('steps_per_block', '?')} "
            f"steps a pass; load average {tm.get('load_average_before', '?')} before, "
            f"{tm.get('load_average_after', '?')} after")
    hj = tm.get("host_jitter")
    if hj:
        line += (f"\nhost jitter under these conditions (a loop reading the clock for "
                 f"{hj['seconds']:.1f} s): {hj['gaps_per_s']:.0f} gaps > {hj['threshold_us']:g} us "
                 f"a second, {hj['lost_pct']:.2f} % of the time, median {hj['median_us']:.0f} us, "
                 f"largest {hj['max_us']:.0f} us")
    return line


def format_tail(label: str, d: dict[str, float], width: int = 34) -> str:
    """``label  p50  p99  p99.9  max  p99/p50`` (µs)."""
    return (f"{label:<{width}}{d['median_us']:>9.1f}{d['p99_us']:>9.1f}{d['p999_us']:>9.1f}"
            f"{d['max_us']:>10.1f}{d['p99_over_median']:>9.2f}")


def tail_header(width: int = 34) -> str:
    return f"{'':<{width}}{'p50 us':>9}{'p99 us':>9}{'p99.9 us':>9}{'max us':>10}{'p99/p50':>9}"


def _append_stages(stages: list, marks: list, command_ns: int) -> None:
    """One timed step into ``stages`` (one list per stage, ns): the gaps between the step's
    ``stage_marks`` (one more mark than its stages), then the command encoding."""
    for i in range(len(stages) - 1):
        stages[i].append(marks[i + 1] - marks[i])
    stages[-1].append(command_ns)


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
    lines += ["", "tails (target p99 <= 2 x median):", tail_header(),
              format_tail("step + command encoding", r["total"]),
              format_tail("floor (cv2 gray + area resize)", r["floor_gray_resize"])]
    if ref:
        lines.append(format_tail("numpy path", ref))
    lines.append(format_timing(r))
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
        result = run_events_profile(args.events, args.frames, args.rate, kernel=args.kernel,
                                    realtime=args.realtime)
        print(format_events_table(result))
        if args.json:
            from .runlog import write_json

            write_json(Path(args.json), result)
        return 0
    if args.repeat:
        print("profiling the repeat step ...", file=sys.stderr)
        result = run_repeat_profile(args.repeat, source, args.frames, size, args.rate,
                                    kernel=args.kernel, realtime=args.realtime)
        print(format_repeat_table(result))
        if args.json:
            from .runlog import write_json

            write_json(Path(args.json), result)
        return 0
    print("profiling ...", file=sys.stderr)
    result = run_profile(source, args.frames, size, args.rate, kernel=args.kernel,
                         realtime=args.realtime)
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
                       blocks: int = 6, kernel: str = "auto", realtime: bool = False
                       ) -> dict[str, Any]:
    """``RepeatController.step`` timed as :func:`run_profile` times the navigator's.

    Frames (BGR at ``size``) are held in memory; the odometry fed to the controller
    advances the route's mean keyframe spacing per frame in a straight line, so the
    controller walks the route (and starts again at its end). Interleaved passes in
    each block: the floor, the navigator's step, the repeat step, the repeat step with
    its stage timers (``stage_marks``), each step followed by the command encoding as
    in :func:`run_profile`; on the kernel two more in the same blocks: the controller
    with the compiled matcher but the Python state update (the step before it was
    compiled) and the numpy controller.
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
        staged = RepeatController(route, kernel=kernel)
        staged.stage_marks = []
        stage_names = staged.stages + (COMMAND_STAGE,)
        # the same blocks also time the paths the kernel replaces
        others: dict[str, RepeatController] = {}
        if ctrl._fused is not None:
            half = RepeatController(route, kernel=kernel)
            half._fused = None  # the compiled matcher, the Python state update
            half.reset()
            others["python_filters_path"] = half
        if ctrl.kernel != "numpy":
            others["numpy_path"] = RepeatController(route, kernel="numpy")
        nav = make_navigator(kernel)
        drive = DriveConfig()
        blocks, per_block = _passes(frames, blocks, realtime)
        floor_ns, nav_ns, rep_ns, staged_ns = [], [], [], []
        stage_ns = [[] for _ in stage_names]
        other_ns: dict[str, list[int]] = {name: [] for name in others}
        walk = {id(c): [0, 0.0] for c in (ctrl, staged, *others.values())}  # frame k, x m
        perf = time.perf_counter_ns
        k_nav = 0
        dt = 1.0 / rate

        def repeat_block(controller, out: list, stages: list | None = None) -> None:
            """Time ``per_block`` repeat steps (+ command encoding), driving along the
            route at a constant speed (restarting at the route's first frame)."""
            state = walk[id(controller)]
            k, x = state
            marks = controller.stage_marks
            for _ in range(per_block):
                j = k % n
                if j == 0:
                    controller.reset()
                    x = 0.0
                odo = Odometry(k * dt, x, 0.0, 0.0)
                t0 = perf()
                rec = controller.step(data[j], k * dt, odo)
                t1 = perf()
                _encode(rec.v, rec.omega, drive)
                t2 = perf()
                out.append(t2 - t0)
                if stages is not None and len(marks) == len(stages):  # a complete step
                    _append_stages(stages, marks, t2 - t1)
                x += per_frame_m
                k += 1
            state[:] = k, x

        with timing_conditions(realtime) as (timing, pause):
            for _ in range(blocks):
                floor_pass(data, per_block, floor_ns)
                pause()
                k_nav = step_pass(nav, data, k_nav, per_block, dt, drive, nav_ns)
                pause()
                repeat_block(ctrl, rep_ns)
                pause()
                repeat_block(staged, staged_ns, stage_ns)
                pause()
                for name, other in others.items():
                    repeat_block(other, other_ns[name])
                    pause()
    finally:
        cv2.setNumThreads(threads)
    us = lambda a: np.asarray(a, dtype=np.float64) / 1000.0  # noqa: E731
    floor, navs, reps, stg = us(floor_ns), us(nav_ns), us(rep_ns), us(staged_ns)
    med = _pct(reps, 50)
    result = {"route": str(route_dir), "keyframes": len(route.keyframes), "kernel": ctrl.kernel,
              "compiled_step": ctrl._fused is not None,
              "source": str(source) if source is not None else "rendered along the route",
              "frames_in_memory": n, "steps_per_pass": len(rep_ns),
              "size": f"{size[0]}x{size[1]}", "rate_hz": rate, "opencv_threads": 1,
              "timing": _timing_summary(timing, blocks, per_block),
              "stages": [{"stage": name, "median_us": _pct(us(v), 50), "p99_us": _pct(us(v), 99)}
                         for name, v in zip(stage_names, stage_ns)],
              "repeat_step": _dist(reps),
              "repeat_step_with_stage_timers": {"median_us": _pct(stg, 50),
                                                "p99_us": _pct(stg, 99)},
              "stage_timer_overhead_pct": 100.0 * (_pct(stg, 50) / med - 1.0),
              "navigator_step": _dist(navs),
              "floor_gray_resize": _dist(floor),
              "ratio_repeat_to_navigator": med / _pct(navs, 50),
              "ratio_repeat_to_floor": med / _pct(floor, 50),
              "fps_one_core": 1e6 / med,
              "cpu_share_pct_at_rate": 100.0 * med * 1e-6 * rate}
    for name, vals in other_ns.items():
        v = us(vals)
        result[name] = {**_dist(v), "ratio_to_floor": _pct(v, 50) / _pct(floor, 50),
                        "ratio_to_kernel": _pct(v, 50) / med, "fps_one_core": 1e6 / _pct(v, 50)}
    return result


def format_repeat_table(r: dict[str, Any]) -> str:
    what = ("matching and state update compiled" if r.get("compiled_step") else
            f"matcher on the {r.get('kernel', 'numpy')} path")
    lines = [f"lowres-nav profile --repeat: {r['steps_per_pass']} steps per pass on "
             f"{r['frames_in_memory']} frames ({r['source']}), {r['size']} BGR, route of "
             f"{r['keyframes']} keyframes, OpenCV on 1 thread, {what}", "",
             f"{'stage of the repeat step':<34}{'median us':>11}{'p99 us':>10}{'share':>8}"]
    staged = r["repeat_step_with_stage_timers"]["median_us"]
    for st in r["stages"]:
        share = 100.0 * st["median_us"] / staged if staged else math.nan
        lines.append(f"{st['stage']:<34}{st['median_us']:>11.1f}{st['p99_us']:>10.1f}"
                     f"{share:>7.1f}%")
    lines += ["-" * 63,
              f"{'total (stage timers on)':<34}{staged:>11.1f}"
              f"{r['repeat_step_with_stage_timers']['p99_us']:>10.1f}", "",
              f"{'each + command encoding':<34}{'median us':>11}{'p99 us':>10}"]
    for label, key in (("repeat step (RepeatController)", "repeat_step"),
                       ("navigator step (Navigator)", "navigator_step"),
                       ("floor (cv2 gray + area resize)", "floor_gray_resize")):
        lines.append(f"{label:<34}{r[key]['median_us']:>11.1f}{r[key]['p99_us']:>10.1f}")
    lines += ["", f"repeat / navigator = {r['ratio_repeat_to_navigator']:.2f}, "
                  f"repeat / floor = {r['ratio_repeat_to_floor']:.2f} (target <= 2)",
              f"frames per second on one core: {r['fps_one_core']:,.0f}; CPU share at "
              f"{r['rate_hz']:g} Hz: {r['cpu_share_pct_at_rate']:.2f} % of one core",
              f"stage timers change the median by {r['stage_timer_overhead_pct']:+.1f} % "
              f"(measured with and without them in interleaved blocks)"]
    for key, label, short in (
            ("python_filters_path", "compiled matcher, Python state update", "python"),
            ("numpy_path", "numpy controller", "numpy")):
        ref = r.get(key)
        if ref:
            lines.append(f"{label} (same blocks): median {ref['median_us']:.1f} us, p99 "
                         f"{ref['p99_us']:.1f} us; repeat / floor = {ref['ratio_to_floor']:.2f}; "
                         f"{ref['fps_one_core']:,.0f} frames/s; {short} / kernel = "
                         f"{ref['ratio_to_kernel']:.2f}")
    lines += ["", "tails (target p99 <= 2 x median):", tail_header(),
              format_tail("repeat step", r["repeat_step"]),
              format_tail("navigator step", r["navigator_step"]),
              format_tail("floor (cv2 gray + area resize)", r["floor_gray_resize"])]
    for key in ("python_filters_path", "numpy_path"):
        if r.get(key):
            lines.append(format_tail(key.replace("_", " "), r[key]))
    lines.append(format_timing(r))
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# the event path
# ---------------------------------------------------------------------------
def run_events_profile(path, frames: int = 3000, rate: float = 30.0, blocks: int = 6,
                       kernel: str = "auto", size: tuple[int, int] = (320, 240),
                       realtime: bool = False) -> dict[str, Any]:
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
        blocks, per_block = _passes(frames, blocks, realtime)
        floor_ns = []
        perf = time.perf_counter_ns
        for p in paths:
            p["framer"], p["k"] = EventFramer(spec, rec.sensor_size, kernel=p["kernel"]), 0
        with timing_conditions(realtime) as (timing, pause):
            for _ in range(blocks):
                floor_pass(camera, per_block, floor_ns)
                pause()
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
                    pause()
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
              "event_path": _dist(total),
              "floor_gray_resize": _dist(floor),
              "timing": _timing_summary(timing, blocks, per_block),
              "ratio_event_path_to_floor": med / _pct(floor, 50),
              "fps_one_core": 1e6 / med, "cpu_share_pct_at_rate": 100.0 * med * 1e-6 * rate}
    if len(paths) > 1:
        framing_r, total_r = us(paths[1]["framing"]), us(paths[1]["total"])
        med_r = _pct(total_r, 50)
        result["numpy_path"] = {
            "event_framing": {"median_us": _pct(framing_r, 50), "p99_us": _pct(framing_r, 99)},
            "navigator_step": {"median_us": _pct(total_r - framing_r, 50),
                               "p99_us": _pct(total_r - framing_r, 99)},
            "event_path": _dist(total_r),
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
    lines += ["", "tails (target p99 <= 2 x median):", tail_header(),
              format_tail("event path", r["event_path"]),
              format_tail("floor (cv2 gray + area resize)", r["floor_gray_resize"])]
    if ref:
        lines.append(format_tail("numpy event path", ref["event_path"]))
    lines.append(format_timing(r))
    return "\n".join(lines)
