"""``lowres-nav map RUN_DIR``: landmarks, corrected odometry and the map of a run."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UsageError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "map", help="build the landmark map (map.json, map.png) of a replay, sim or run folder",
        description="Find landmark peaks in the left/right saliency of RUN_DIR/frames.csv, correct "
                    "the odometry heading (trajectory.csv or odometry.csv), and write map.json and "
                    "map.png (path, landmarks, junctions, Voronoi cells). When the folder holds "
                    "the simulator's truth.json, also score the landmarks and the odometry against "
                    "it (landmark_matches.csv) and print the table.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of replay, sim or run")
    p.add_argument("--out", metavar="DIR", help="where to write the map (default: RUN_DIR)")
    p.add_argument("--half-width", type=float, default=1.0, metavar="M",
                   help="corridor half width: landmarks are placed this far beside the path, m "
                        "(default %(default)s)")
    p.add_argument("--lookahead", type=float, metavar="M",
                   help="how far ahead of the robot the side strips see the wall, m (default: "
                        "from --half-width and --hfov)")
    p.add_argument("--hfov", type=float, default=64.0, metavar="DEG",
                   help="camera horizontal field of view, degrees (default %(default)s)")
    p.add_argument("--truth", metavar="FILE",
                   help="ground truth (a sim truth.json; default RUN_DIR/truth.json if present)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_map)


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be a positive number, got {value!r}")


def _cmd_map(args) -> int:
    from .evaluate import make_map

    _positive("--half-width", args.half_width)
    _positive("--lookahead", args.lookahead)
    _positive("--hfov", args.hfov)
    if args.hfov >= 170:
        raise UsageError(f"--hfov must be below 170 degrees, got {args.hfov!r}")
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise UsageError(f"run folder not found: {run_dir}")
    out = Path(args.out) if args.out else run_dir
    result = make_map(run_dir, out, ground_truth=args.truth, corridor_half_width=args.half_width,
                      lookahead_m=args.lookahead, hfov_deg=args.hfov,
                      fill_trajectory=args.out is None)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    m = result["map"]
    print(f"map: {m['landmarks_left']} left and {m['landmarks_right']} right landmarks, "
          f"{m['junctions']} junctions, {m['cells']} cells, path {m['path_length_m']:.1f} m "
          f"-> {out / m['json']}, {out / m['png']}")
    lt = result.get("landmarks")
    if lt:
        print("side    present  detected  false  missed  success")
        for side in ("left", "right", "total"):
            r = lt[side]
            rate = "-" if r["success_rate"] is None else f"{100 * r['success_rate']:.0f} %"
            print(f"{side:6s} {r['present']:8d} {r['detected']:9d} {r['false']:6d} {r['missed']:7d}"
                  f"  {rate:>7s}")
    od = result.get("odometry")
    if od:
        print(f"odometry final error: raw {od['raw_final_error_m']:.3f} m, corrected "
              f"{od['corrected_final_error_m']:.3f} m (true path {od['true_path_length_m']:.1f} m)")
    return 0
