"""``lowres-nav teach`` and ``lowres-nav evaluate`` (the ``--teach`` / ``--repeat`` options of
``sim``, ``run`` and ``profile`` live with those commands and call into this package)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..errors import UsageError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "teach", help="make a teach-and-repeat route from a recorded folder with odometry",
        description="Record a route (keyframes + odometry + commands) from a folder of images "
                    "with odometry.csv (t,x,y,theta,...) and optionally times.txt and "
                    "frames.csv, or from an event recording (a .txt/.npy/.h5/.aedat4 file or "
                    "a folder holding one, e.g. sim --sensor events --record's sequence/) "
                    "with odometry.csv beside it or --odometry FILE: an events route. Routes "
                    "are also taught live (run --teach DIR) and in the simulator (sim "
                    "--world W --teach DIR [--sensor events]).")
    p.add_argument("folder", metavar="PATH",
                   help="folder of images with odometry.csv, or an event recording")
    p.add_argument("--odometry", metavar="FILE",
                   help="event recording: the drive's odometry (CSV t,x,y,theta on the "
                        "events' clock; default odometry.csv beside the recording)")
    p.add_argument("--out", required=True, metavar="ROUTE_DIR", help="route folder to write")
    p.add_argument("--spacing", type=float, default=0.10, metavar="M",
                   help="keyframe every M metres of odometry (default %(default)s)")
    p.add_argument("--spacing-deg", type=float, default=10.0, metavar="DEG",
                   help="... or every DEG degrees of rotation (default %(default)s)")
    p.add_argument("--hfov", type=float, default=None, metavar="DEG",
                   help="camera horizontal field of view (default 64; an event recording's "
                        "events.json sidecar when it has one)")
    p.add_argument("--fps", type=float, metavar="N",
                   help="frame rate when the folder has no times.txt (default 30)")
    p.set_defaults(func=_cmd_teach)

    e = subparsers.add_parser(
        "evaluate", help="ATE / RPE / lateral error of a repeat against its teach (TUM files)",
        description="Compare two trajectories in TUM format (t x y z qx qy qz qw). Same "
                    "timestamps: pairs by timestamp (as evo does); otherwise each repeat pose "
                    "is paired with the nearest point of the taught path. Prints ATE (m), RPE "
                    "(deg, 1 m pairs), lateral and along-route errors.")
    e.add_argument("teach", metavar="TEACH_TUM")
    e.add_argument("repeat", metavar="REPEAT_TUM")
    e.add_argument("--associate", default="auto", choices=("auto", "timestamps", "nearest"),
                   help="pair poses by timestamp, by the nearest point of the taught path, or "
                        "(auto, default) by timestamp when both files have the same ones")
    e.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    e.set_defaults(func=_cmd_evaluate)


def _is_event_recording(path: Path) -> bool:
    """A file of events, or a folder holding one and no images."""
    from ..sources import list_images, looks_like_events

    if path.is_file():
        return looks_like_events(path)
    if path.is_dir():
        skip = ("times.txt", "odometry.csv", "frames.csv", "trajectory.csv")
        has_events = any(p.is_file() and p.name not in skip and looks_like_events(p)
                         for p in sorted(path.iterdir()))
        return has_events and not list_images(path)
    return False


def _cmd_teach(args) -> int:
    from .route import KeyframeRule
    from .teach import teach_from_folder

    args.hfov_given = args.hfov is not None
    if args.hfov is None:
        args.hfov = 64.0
    for name, v in (("--spacing", args.spacing), ("--spacing-deg", args.spacing_deg),
                    ("--hfov", args.hfov)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} must be a positive number, got {v!r}")
    rule = KeyframeRule(spacing_m=args.spacing, spacing_rad=math.radians(args.spacing_deg))
    if args.fps is not None and not (math.isfinite(args.fps) and args.fps > 0):
        raise UsageError(f"--fps must be a positive number, got {args.fps!r}")
    if _is_event_recording(Path(args.folder)):
        from .teach import teach_from_events

        hfov = args.hfov if args.hfov_given else None
        route = teach_from_events(args.folder, args.out, rule, odometry=args.odometry,
                                  hfov_deg=hfov, fps=args.fps)
    else:
        if args.odometry is not None:
            raise UsageError("--odometry is for event recordings; a folder of images reads "
                             "its odometry.csv")
        route = teach_from_folder(args.folder, args.out, rule, hfov_deg=args.hfov,
                                  fps=args.fps)
    kb = route.size_bytes() / 1024.0
    per_m = f", {kb / route.length_m:.1f} KB/m" if route.length_m > 0 else ""
    print(f"taught {len(route.keyframes)} keyframes over {route.length_m:.2f} m "
          f"({kb:.1f} KB{per_m}) -> {Path(args.out) / 'manifest.json'}")
    return 0


def _cmd_evaluate(args) -> int:
    from .evaluate import evaluate, format_result, read_tum

    res = evaluate(read_tum(args.teach), read_tum(args.repeat), association=args.associate)
    print(format_result(res))
    if args.json:
        from ..runlog import write_json

        write_json(Path(args.json), res)
    return 0


# ---------------------------------------------------------------------------
# helpers shared by the sim / run / profile options
# ---------------------------------------------------------------------------
def parse_start_offset(text: str | None) -> tuple[float, float, float]:
    """``ALONG_M,LATERAL_M[,YAW_DEG]`` -> floats; UsageError names the option."""
    if not text:
        return (0.0, 0.0, 0.0)
    parts = [p.strip() for p in text.split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"--start-offset must be ALONG_M,LATERAL_M[,YAW_DEG], got {text!r}") from None
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise UsageError(f"--start-offset must be ALONG_M,LATERAL_M[,YAW_DEG], got {text!r}")
    return (vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)


def print_repeat_summary(s: dict, out: Path, stream=None) -> None:
    stream = stream or sys.stdout
    r = s["repeat"]

    def f(k, nd=3):
        v = r.get(k)
        return "-" if v is None else f"{v:.{nd}f}"
    stream.write(f"repeat {s['world']} seed {s['seed']}: {'COMPLETED' if r['completed'] else 'NOT COMPLETED'} "
                 f"({s['stop_reason']}); ATE RMSE {f('ate_rmse_m')} m (mean {f('ate_mean_m')}, "
                 f"median {f('ate_median_m')}), RPE RMSE {f('rpe_rmse_deg', 2)} deg, lateral RMS "
                 f"{f('lateral_rms_m')} m (max {f('lateral_max_m')}), final along error "
                 f"{f('final_along_error_m')} m, {r['lost_frames']} lost frames, "
                 f"{s['collisions']} collision(s) -> {out / 'summary.json'}\n")
