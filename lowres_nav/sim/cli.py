"""``lowres-nav sim``: closed-loop runs, the world list, the suite, the renderer benchmark."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import UsageError

DEFAULT_OUT = "out/sim"
DEFAULT_SUITE_OUT = "out/sim-suite"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sim", help="drive the navigator in a simulated corridor world (closed loop)",
        description="Closed-loop simulation: render the camera at the true pose, run the "
                    "navigator, send its command to a simulated base, step the physics. "
                    "Writes summary.json, frames.csv, trajectory.csv, truth.json and path.png "
                    "into --out. Exit code 0 when the world's goal was reached without "
                    "collision, 1 otherwise (suite: 1 when a world expected to pass failed).")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--world", metavar="NAME|FILE", help="built-in world name or a world .toml")
    what.add_argument("--list", action="store_true", help="list the built-in worlds")
    what.add_argument("--suite", action="store_true",
                      help="run every world over --seeds seeds and print/save the table")
    what.add_argument("--bench", action="store_true",
                      help="measure the renderer's frames/s on one core for each camera profile "
                           "(or the one --camera names; world: --bench-world)")
    what.add_argument("--list-cameras", action="store_true",
                      help="list the camera profiles and their key parameters")
    what.add_argument("--camera-sheet", metavar="OUT.png",
                      help="write a contact sheet of every camera profile (full size and "
                           "32x24), with real frames beside them when --real-data exists")
    p.add_argument("--camera", metavar="PROFILE",
                   help="camera profile: ideal | webcam | wide (default: the world's [camera] "
                        "profile, else webcam); see --list-cameras")
    p.add_argument("--real-data", metavar="DIR",
                   help="camera sheet: folder of the shared real recordings (default "
                        "$LOWRES_NAV_SHARED/data or ../shared/data when present)")
    what.add_argument("--repeat-suite", action="store_true",
                      help="teach and repeat every route world over --seeds seeds and print/save "
                           "the teach-and-repeat table (default out/repeat-suite)")
    tr_scen = ("start", "offset", "heading", "replay", "lights-off")
    p.add_argument("--scenarios", metavar="A,B,...",
                   help="repeat suite: only these scenarios, of " + ", ".join(tr_scen)
                        + " (default all)")
    p.add_argument("--seconds", type=float, metavar="N",
                   help="simulated time limit, s (default: the world's)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--out", metavar="DIR",
                   help=f"output folder (default {DEFAULT_OUT}/WORLD-sSEED, suite "
                        f"{DEFAULT_SUITE_OUT})")
    p.add_argument("--record", action="store_true",
                   help="also write DIR/sequence/ (frames, times.txt, odometry.csv) for replay")
    p.add_argument("--record-size", metavar="WxH",
                   help="resize recorded frames, e.g. 160x120 (default: the camera size)")
    p.add_argument("--config", metavar="FILE", help="navigator config (TOML); default: defaults")
    p.add_argument("--keep-going", action="store_true",
                   help="do not stop at success; drive until --seconds or a collision "
                        "(the endurance drive: --world loop --seconds 2400 --keep-going)")
    p.add_argument("--no-plot", action="store_true", help="skip path.png")
    p.add_argument("--seeds", type=int, default=3, metavar="K",
                   help="suite: seeds 0..K-1 per world (default 3)")
    p.add_argument("--worlds", metavar="A,B,...", help="suite: only these worlds")
    p.add_argument("--jobs", type=int, default=2, metavar="N",
                   help="suite: worker processes (default 2)")
    tr = p.add_argument_group("teach and repeat")
    tr.add_argument("--teach", metavar="ROUTE_DIR",
                    help="record the navigator's drive as a teach-and-repeat route in ROUTE_DIR")
    tr.add_argument("--repeat", metavar="ROUTE_DIR",
                    help="repeat the route in ROUTE_DIR instead of running the navigator")
    tr.add_argument("--start-offset", metavar="ALONG_M,LATERAL_M[,YAW_DEG]",
                    help="repeat: start this far along the taught path, to its left (m, < 0 "
                         "right) and turned (deg, > 0 left); default 0,0,0")
    tr.add_argument("--odometry-error", type=float, default=1.0, metavar="SCALE",
                    help="repeat: the odometry reads SCALE times the true motion (e.g. 1.05)")
    tr.add_argument("--corrections", default=None, choices=("full", "no-lateral", "heading",
                                                            "replay"),
                    help="repeat: which corrections run (default full, with --sensor events "
                         "no-lateral: docs/events.md; heading: no along-route "
                         "or lateral correction; replay: none)")
    tr.add_argument("--lights-off", type=int, metavar="N",
                    help="repeat: switch off every N-th ceiling light of the world")
    nw = p.add_argument_group("routes on path networks (docs/networks.md)")
    nw.add_argument("--route", metavar="L,F,R",
                    help="take these branches at the junctions (L/F/R or left/forward/right); "
                         "success then means the route was completed")
    nw.add_argument("--route-model", metavar="MODEL",
                    help="a per-route classifier (lowres-nav route train): its action per "
                         "frame goes into frames.csv; without --route it chooses the branches "
                         "and stops where its teach run ended")
    nw.add_argument("--route-junctions", type=int, metavar="N",
                    help="with --route-model alone: the route also ends after N junctions")
    nw.add_argument("--side-percept", choices=("learned", "step"),
                    help="the follower's side-opening percept: the learned floor-wall "
                         "boundary or the strongest log-grey drop (default: learned when "
                         "the camera has the geometry it was trained for, else step)")
    p.add_argument("--frames", type=int, default=300, metavar="N",
                   help="bench: frames to render (default 300)")
    p.add_argument("--bench-world", default="straight", metavar="NAME",
                   help="bench: world to render (default %(default)s)")
    e = p.add_argument_group("sensor and light (docs/events.md)")
    e.add_argument("--sensor", choices=("frames", "events"), default="frames",
                   help="what the navigator sees with: the world's camera (default) or an "
                        "event camera (which, without --config, runs the navigator with the "
                        "event-frame settings of configs/events.toml)")
    e.add_argument("--event-sensor", metavar="NAME",
                   help="event camera: davis346 (346x260, default), dvs128, dvxplorer")
    e.add_argument("--event-frame", metavar="REPR",
                   help="event frame representation: integrated (default), counts, signed, "
                        "onoff, timesurface")
    e.add_argument("--event-binning", choices=("bin", "area"),
                   help="events to 32x24: bin (straight into cells, default) or area")
    e.add_argument("--event-window", type=float, metavar="MS",
                   help="window of the window representations, ms (default 50)")
    e.add_argument("--event-format", choices=("npy", "h5", "aedat4", "txt"),
                   help="--record with events: the file format (default npy)")
    e.add_argument("--illuminance", type=float, metavar="LUX",
                   help="relight the world: LUX lux on the scene (the worlds are written for "
                        "300; 1-5 is a corridor at night)")
    from ..cli import add_log_bag_option

    add_log_bag_option(p)
    p.set_defaults(func=_cmd_sim)


def event_options(args) -> dict | None:
    """The event sensor options of the command line (None with --sensor frames)."""
    given = {"sensor": args.event_sensor, "representation": args.event_frame,
             "binning": args.event_binning,
             "window_s": None if args.event_window is None else args.event_window / 1000.0,
             "record_format": args.event_format}
    given = {k: v for k, v in given.items() if v is not None}
    if args.sensor != "events":
        if given:
            raise UsageError("--event-* options need --sensor events")
        return None
    if args.event_window is not None and not args.event_window > 0:
        raise UsageError(f"--event-window must be > 0 ms, got {args.event_window}")
    return given


def _size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    from ..sources import parse_size

    return parse_size(text, "--record-size", "160x120")


def _check_camera(name: str | None) -> None:
    from .camera import PROFILES

    if name is not None and name not in PROFILES:
        raise UsageError(f"unknown camera profile {name!r}; profiles: {', '.join(PROFILES)}")


def _default_real_data() -> Path | None:
    import os

    env = os.environ.get("LOWRES_NAV_SHARED")
    for cand in ([Path(env) / "data"] if env else []) + [Path("..") / "shared" / "data"]:
        if cand.is_dir():
            return cand
    return None


def _cmd_sim(args) -> int:
    from .world import builtin_worlds, load_world

    _check_camera(args.camera)
    if args.list_cameras:
        from .camera import DEFAULT_PROFILE, PROFILES, describe

        for name, spec in PROFILES.items():
            tag = "  [default]" if name == DEFAULT_PROFILE else ""
            print(f"{name:7s} {describe(spec)}{tag}")
        return 0
    if args.camera_sheet:
        import cv2

        from .camera_sheet import contact_sheet

        real = Path(args.real_data) if args.real_data else _default_real_data()
        if args.real_data and not real.is_dir():
            raise UsageError(f"--real-data {args.real_data}: no such folder")
        out = Path(args.camera_sheet)
        if out.suffix.lower() not in (".png", ".jpg", ".jpeg"):
            raise UsageError("--camera-sheet needs a .png or .jpg file name")
        out.parent.mkdir(parents=True, exist_ok=True)
        profiles = [args.camera] if args.camera else None
        cv2.imwrite(str(out), contact_sheet(profiles, real))
        print(f"camera sheet -> {out}" + (f" (real frames from {real})" if real else
                                          " (no real recordings found)"))
        return 0
    if args.list:
        for name in builtin_worlds():
            w = load_world(name)
            tag = "" if w.expected == "ok" else "  [known failure of the method]"
            print(f"{name:12s} {w.description}{tag}")
        return 0
    if args.bench:
        from .render import benchmark

        if args.frames < 1:
            raise UsageError("--frames must be at least 1")
        if args.sensor == "events":
            from .sensors import benchmark_events

            r = benchmark_events(args.bench_world, args.frames, seed=args.seed,
                                 events=event_options(args))
            st = r["ms_per_stage"]
            print(f"event sensor {r['sensor']} ({r['width']}x{r['height']}) on one core, world "
                  f"{r['world']}, {r['frames']} frames at 30 Hz: {r['ms_per_frame']:.2f} ms per "
                  f"navigator frame (render {st['render']:.2f}, pixels {st['pixels']:.2f}, "
                  f"event frame {st['frame']:.2f}, navigator {st['navigator']:.2f}); "
                  f"{r['events_per_sim_s']:.0f} events per simulated s, "
                  f"{r['events_per_wall_s']:.0f} events/s generated; real-time factor "
                  f"{r['realtime_factor']:.2f} (wall); this process's CPU time "
                  f"{r['cpu_ms_per_frame']:.2f} ms per frame, {r['events_per_cpu_s']:.0f} "
                  f"events per CPU s, real-time factor {r['realtime_factor_cpu']:.2f} (CPU)")
            return 0
        from .camera import PROFILES

        names = [args.camera] if args.camera else list(PROFILES)
        results = [benchmark(args.bench_world, args.frames, seed=args.seed, camera=name)
                   for name in names]
        base = results[0]["fps"]
        for r in results:
            ratio = "" if len(results) == 1 else f", {r['fps'] / base:.2f} x {names[0]}"
            print(f"renderer ({r['camera']}): {r['fps']:.0f} frames/s ({r['ms_per_frame']:.2f} "
                  f"ms/frame) at {r['width']}x{r['height']} on one core, world {r['world']}, "
                  f"{r['frames']} frames{ratio}")
        return 0
    if args.suite:
        if args.log_bag:
            raise UsageError("--log-bag records one run; it does not go with --suite")
        for opt in ("teach", "route", "route_model"):
            if getattr(args, opt, None) is not None:
                raise UsageError(f"--{opt.replace('_', '-')} drives one world; it does not go "
                                 "with --suite (see python -m lowres_nav.network.bench for routes)")
        return _cmd_suite(args)
    if args.repeat_suite:
        return _cmd_repeat_suite(args)
    if not args.world:
        raise UsageError("sim needs --world NAME|FILE, --list, --suite, --repeat-suite, --bench, "
                         "--list-cameras or --camera-sheet OUT.png")
    if args.repeat:
        if args.teach:
            raise UsageError("--teach and --repeat cannot be combined")
        return _cmd_repeat(args)
    for opt in ("start_offset", "lights_off"):
        if getattr(args, opt) is not None:
            raise UsageError(f"--{opt.replace('_', '-')} needs --repeat ROUTE_DIR")
    return _cmd_run(args)


def _load_cfg(path):
    if path is None:
        return None
    from ..config import load_config

    return load_config(path)


def _cmd_run(args) -> int:
    from ..replay import Progress
    from .runner import run_sim
    from .world import load_world

    world = load_world(args.world, camera=args.camera)
    if args.illuminance is not None:
        from .world import with_illuminance

        world = with_illuminance(world, args.illuminance)
    events = event_options(args)
    cfg = _load_cfg(args.config)
    if args.seconds is not None and not args.seconds > 0:
        raise UsageError(f"--seconds must be > 0, got {args.seconds}")
    out = Path(args.out) if args.out else Path(DEFAULT_OUT) / f"{world.name}-s{args.seed}"
    seconds = args.seconds if args.seconds is not None else world.seconds
    rate = cfg.frame_rate_hz if cfg is not None else 30.0
    progress = Progress(f"sim {world.name}", int(seconds * rate), min_frames=3000)
    route, model = None, None
    if args.route_junctions is not None and (args.route_junctions < 1 or args.route is not None
                                             or args.route_model is None):
        raise UsageError("--route-junctions N (N >= 1) goes with --route-model and no --route")
    if args.route is not None:
        from ..network.follower import parse_route

        route = parse_route(args.route)
    if args.route_model is not None:
        from ..network.classifier import load_model

        model = load_model(args.route_model)
    s = run_sim(world, out, seed=args.seed, seconds=args.seconds, config=cfg,
                record=args.record, record_size=_size(args.record_size),
                keep_going=args.keep_going, plot=not args.no_plot, progress=progress,
                log_bag=args.log_bag, teach=args.teach, sensor=args.sensor, events=events,
                route=route, route_model=model, route_junctions=args.route_junctions,
                side_percept=args.side_percept)
    progress.finish(s["frames_processed"])
    ends = ", ".join(f"{e['wall_distance_m']} m" for e in s["end_detections"]) or "none"
    lat = "-" if s["lateral_rms_m"] is None else f"{s['lateral_rms_m']:.3f} m"
    seen = "" if args.sensor == "frames" else (
        f" [events: {s['sensor']['events']} from {s['sensor']['sensor']['name']}]")
    cam = "event camera" if args.sensor == "events" else f"{world.camera.profile} camera"
    print(f"sim {world.name} seed {args.seed} ({cam}){seen}: "
          f"{'SUCCESS' if s['success'] else 'FAIL'} "
          f"({s['stop_reason']}) after {s['sim_seconds']} s; {s['distance_m']} m driven, "
          f"{s['collisions']} collision(s), lateral RMS {lat}, turns {s['turns_taken']}, "
          f"end detections at wall distance: {ends} -> {out / 'summary.json'}")
    if s.get("path_png_note"):
        print(s["path_png_note"], file=sys.stderr)
    if s.get("route"):
        r = s["route"]
        print(f"route {','.join(r['instructions']) or '(classifier)'}: taken "
              f"{','.join(r['taken']) or '-'} -> {'COMPLETED' if r['completed'] else 'not completed'}")
    if s.get("teach"):
        t = s["teach"]
        print(f"taught {t['keyframes']} keyframes over {t['length_m']} m ({t['size_kb']} KB, "
              f"{t['kb_per_m']} KB/m) -> {t['route']}")
    return 0 if s["success"] else 1


def _cmd_repeat(args) -> int:
    from ..repeat.cli import parse_start_offset, print_repeat_summary
    from ..repeat.repeat import RepeatConfig
    from ..repeat.sim import run_repeat_sim
    from .world import load_world

    world = load_world(args.world)
    if args.illuminance is not None:
        from .world import with_illuminance

        world = with_illuminance(world, args.illuminance)
    if args.seconds is not None and not args.seconds > 0:
        raise UsageError(f"--seconds must be > 0, got {args.seconds}")
    out = Path(args.out) if args.out else Path(DEFAULT_OUT) / f"{world.name}-repeat-s{args.seed}"
    s = run_repeat_sim(world, args.repeat, out, seed=args.seed,
                       start_offset=parse_start_offset(args.start_offset),
                       odometry_scale=args.odometry_error,
                       config=None if args.corrections is None
                       else RepeatConfig.named(args.corrections), seconds=args.seconds,
                       lights_off_every=args.lights_off, camera=args.camera,
                       plot=not args.no_plot, sensor=args.sensor, events=event_options(args))
    print_repeat_summary(s, out)
    if s.get("repeat_png_note"):
        print(s["repeat_png_note"], file=sys.stderr)
    return 0 if s["repeat"]["completed"] else 1


def _cmd_repeat_suite(args) -> int:
    from ..repeat.suite import REPEAT_WORLDS, SCENARIO_KEYS, format_table, run_repeat_suite
    from .world import builtin_worlds

    if args.seeds < 1 or args.jobs < 1:
        raise UsageError("--seeds and --jobs must be at least 1")
    worlds = None
    if args.worlds:
        worlds = [w.strip() for w in args.worlds.split(",") if w.strip()]
        for w in worlds:
            if w not in builtin_worlds() and not Path(w).is_file():
                raise UsageError(f"unknown world {w!r}; route worlds: {', '.join(REPEAT_WORLDS)}")
    scenarios = None
    if args.scenarios:
        keys = [k.strip() for k in args.scenarios.split(",") if k.strip()]
        bad = [k for k in keys if k not in SCENARIO_KEYS]
        if bad or not keys:
            raise UsageError(f"unknown scenario {bad[0] if bad else args.scenarios!r}; "
                             f"scenarios: {', '.join(SCENARIO_KEYS)}")
        scenarios = [SCENARIO_KEYS[k] for k in keys]
    _load_cfg(args.config)  # a bad file is one clear line before any drive
    out = Path(args.out) if args.out else Path("out/repeat-suite")
    res = run_repeat_suite(out, worlds=worlds, seeds=args.seeds, jobs=args.jobs,
                           plot=not args.no_plot, camera=args.camera, scenarios=scenarios,
                           sensor=args.sensor, events=event_options(args),
                           illuminance_lux=args.illuminance, config=args.config)
    print(format_table(res["rows"]), end="")
    print(f"{len(res['runs'])} runs in {res['wall_seconds']} s -> {out / 'repeat_suite.md'}")
    return 0


def _cmd_suite(args) -> int:
    from .suite import format_table, run_suite
    from .world import builtin_worlds

    if args.seeds < 1:
        raise UsageError("--seeds must be at least 1")
    if args.jobs < 1:
        raise UsageError("--jobs must be at least 1")
    worlds = None
    if args.worlds:
        worlds = [w.strip() for w in args.worlds.split(",") if w.strip()]
        known = builtin_worlds()
        for w in worlds:
            if w not in known and not Path(w).is_file():
                raise UsageError(f"unknown world {w!r}; built-in worlds: {', '.join(known)}")
    out = Path(args.out) if args.out else Path(DEFAULT_SUITE_OUT)
    res = run_suite(out, worlds=worlds, seeds=args.seeds, jobs=args.jobs, config=args.config,
                    seconds=args.seconds, plot=not args.no_plot, camera=args.camera,
                    sensor=args.sensor, events=event_options(args),
                    illuminance_lux=args.illuminance, record=args.record,
                    record_size=_size(args.record_size))
    cam_note = args.camera or "each world's own (default webcam)"
    print(f"camera: {cam_note}" + ("" if args.sensor == "frames" else ", sensor: events"))
    print(format_table(res["rows"]), end="")
    for side, t in res["landmarks"].items():
        if t and t["present"]:
            print(f"landmarks {side}: {t['detected']}/{t['present']} detected "
                  f"({100.0 * t['detected'] / t['present']:.1f} %), {t['false']} false")
    print(f"{len(res['runs'])} runs in {res['wall_seconds']} s -> {out / 'suite.md'}, "
          f"{out / 'suite.csv'}")
    return 0 if res["ok"] else 1
