"""The ``lowres-nav`` command line: replay, sim, run, map, profile, teach, evaluate.

Each feature module contributes its subcommand through ``register(subparsers)``.
Known errors print one line and exit 2; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from . import __version__
from .errors import LowresNavError

#: modules that add subcommands, in the order they appear in --help
SUBCOMMAND_MODULES = (
    "lowres_nav.cli",  # replay (below)
    "lowres_nav.sim.cli",
    "lowres_nav.live",
    "lowres_nav.mapping.cli",
    "lowres_nav.profile",
    "lowres_nav.repeat.cli",  # teach, evaluate
    "lowres_nav.network.cli",  # route train, select, eval
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay", help="run the navigator over a recorded image folder, video or ROS bag",
        description="Replay a folder of images (png, jpg, pgm, bmp; natural order), a video file, "
                    "an event stream or a ROS bag (ROS 1 .bag, ROS 2 folder, .db3 or .mcap) "
                    "through the navigator. Writes DIR/frames.csv and DIR/summary.json.")
    p.add_argument("path", help="folder of images, a video file, an event stream or a ROS bag")
    p.add_argument("--config", metavar="FILE", help="navigator config (TOML)")
    p.add_argument("--out", metavar="DIR", default="out/replay", help="output folder (default %(default)s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fps", type=float, metavar="N",
                   help="frame rate for timestamps (default: times.txt in the folder, else the "
                        "video's rate, else 30)")
    g.add_argument("--times", metavar="FILE", help="timestamps in seconds, one per frame")
    p.add_argument("--plot", action="store_true",
                   help="also write replay.png and contact_sheet.png (needs matplotlib)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="decode images on N background threads, overlapping the navigator "
                        "(default %(default)s; 0 decodes inline on the main thread)")
    p.add_argument("--topic", metavar="T",
                   help="bag: the sensor_msgs/Image or CompressedImage topic (needed when the "
                        "bag has several)")
    p.add_argument("--odom-topic", metavar="O",
                   help="bag: the nav_msgs/Odometry topic written to odometry.csv (needed when "
                        "the bag has several)")
    e = p.add_argument_group("event recordings (.txt t x y p, .npy, .h5, .aedat4; "
                             "docs/events.md)")
    e.add_argument("--event-frame", metavar="REPR",
                   help="how events become frames: integrated (default), counts, signed, "
                        "onoff, timesurface")
    e.add_argument("--event-binning", choices=("bin", "area"),
                   help="bin straight into the 32x24 cells (default) or draw at the sensor's "
                        "size and area-downsample")
    e.add_argument("--event-window", type=float, metavar="MS",
                   help="window of the window representations, ms (default 50)")
    e.add_argument("--sensor-size", metavar="WxH",
                   help="the sensor's size when the file does not say (text, plain .npy), "
                        "e.g. 346x260; events outside it are bad records")
    e.add_argument("--bad-events", choices=("error", "drop"), default="error",
                   help="unsorted, negative-time or out-of-sensor events: stop with an error "
                        "naming the first (default) or drop and count them")
    add_log_bag_option(p)
    p.set_defaults(func=_cmd_replay)


def replay_event_frames(args):
    """The FrameSpec of the replay command line, or None for the defaults."""
    if args.event_frame is None and args.event_binning is None and args.event_window is None:
        return None
    from dataclasses import replace

    from .events.frames import FrameSpec

    base = FrameSpec()
    if args.event_window is not None and not args.event_window > 0:
        from .errors import UsageError

        raise UsageError(f"--event-window must be > 0 ms, got {args.event_window}")
    return replace(base, representation=args.event_frame or base.representation,
                   binning=args.event_binning or base.binning,
                   window_s=base.window_s if args.event_window is None
                   else args.event_window / 1000.0).check()


def add_log_bag_option(p) -> None:
    """``--log-bag BAG`` (replay, sim, run): also write the run as a ROS 2 MCAP bag."""
    p.add_argument("--log-bag", metavar="BAG",
                   help="also write the run as a ROS 2 bag (MCAP) in the new folder BAG: the "
                        "32x24 image, the command as a Twist, odometry, mode and percepts as "
                        "JSON (needs the [bags] extra)")


def _load_config(path):
    if path is None:
        return None
    from .config import load_config

    return load_config(path)


def _cmd_replay(args) -> int:
    from .replay import replay

    size = None
    if args.sensor_size is not None:
        from .sources import parse_size

        size = parse_size(args.sensor_size, "--sensor-size", "346x260")
    summary = replay(args.path, args.out, config=_load_config(args.config), fps=args.fps,
                     times_file=args.times, plot=args.plot, jobs=args.jobs, topic=args.topic,
                     odom_topic=args.odom_topic, log_bag=args.log_bag,
                     event_frames=replay_event_frames(args), sensor_size=size,
                     bad_events=args.bad_events)
    modes = ", ".join(f"{k} {v:.1f}s" for k, v in summary["time_in_mode_s"].items() if v > 0)
    print(f"replayed {summary['frames_processed']} frames ({summary['frames_skipped']} skipped) "
          f"-> {Path(args.out) / 'frames.csv'}; {modes}; "
          f"{len(summary['end_of_corridor_events'])} end-of-corridor events; "
          f"step median {summary['compute_us']['median']} us")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lowres-nav", description="Low-resolution (32x24) vision navigator for corridor robots.")
    parser.add_argument("--version", action="version", version=f"lowres-nav {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        module = sys.modules[__name__] if name == __name__ else _import_optional(name)
        if module is not None:
            module.register(sub)
    return parser


def _import_optional(name: str):
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:  # the feature module itself is not there (yet)
            return None
        raise


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code (0 ok, 2 usage/input error, others per command)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except LowresNavError as exc:
        if args.debug:
            raise
        print(f"lowres-nav: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("lowres-nav: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
