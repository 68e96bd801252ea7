"""``lowres-nav map``: the map of one run, the network map of several, and ``map plan``.

``lowres-nav map RUN_DIR [RUN_DIR ...]`` builds, from one run folder, its landmark map
(map.json, map.png) and its network graph (network.json); from several, the one network
graph they merge into. ``lowres-nav map plan MAP FROM TO`` plans a route on a network map.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import UsageError

NETWORK_JSON = "network.json"
NETWORK_PNG = "network.png"

USAGE = ("lowres-nav map [options] RUN_DIR [RUN_DIR ...]\n"
         "       lowres-nav map plan MAP FROM TO [--plot] [--figure OUT.png] [--json]")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "map", usage=USAGE,
        help="the landmark map of a run; the network map of several runs; map plan",
        description="With one RUN_DIR (a replay, sim or run folder): find landmark peaks in the "
                    "left/right saliency of frames.csv, correct the odometry (trajectory.csv or "
                    "odometry.csv) for a corridor network, and write map.json and map.png (path, "
                    "landmarks, junctions, Voronoi cells) and network.json (its junction/corridor "
                    "graph). When the folder holds the simulator's truth.json, also score the "
                    "landmarks and the odometry against it. With several RUN_DIRs (runs through "
                    "one building from the same start): merge them into one network graph, "
                    "DIR/network.json (--out DIR). 'map plan MAP FROM TO' prints the instruction "
                    "list from node FROM to node TO (ids or names such as J2) of a network map. "
                    "See docs/mapping.md.")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR",
                   help="output folder(s) of replay, sim or run (or: plan MAP FROM TO)")
    p.add_argument("--out", metavar="DIR",
                   help="where to write the maps (default: RUN_DIR; needed with several runs)")
    p.add_argument("--half-width", type=float, default=1.0, metavar="M",
                   help="corridor half width: landmarks are placed this far beside the path, m "
                        "(default %(default)s)")
    p.add_argument("--lookahead", type=float, metavar="M",
                   help="how far ahead of the robot the side strips see the wall, m (default: "
                        "from --half-width and --hfov)")
    p.add_argument("--hfov", type=float, default=64.0, metavar="DEG",
                   help="camera horizontal field of view, degrees (default %(default)s)")
    p.add_argument("--tilt", type=float, metavar="DEG",
                   help="camera's upward tilt, degrees, for the first corridor's axis seen in "
                        "a run's recorded frames (RUN_DIR/sequence/; default: the run's "
                        "summary.json camera)")
    p.add_argument("--truth", metavar="FILE",
                   help="ground truth (a sim truth.json; default RUN_DIR/truth.json if present)")
    p.add_argument("--odometry", choices=("corridors", "commands"), default="corridors",
                   help="heading correction: corridor axes (default) or the navigator's "
                        "commanded rotation (the 2008 method)")
    p.add_argument("--merge", type=float, default=2.5, metavar="M",
                   help="network: places of the runs closer than this are one node, m "
                        "(default %(default)s)")
    p.add_argument("--plot", action="store_true",
                   help="also draw the network map (needs matplotlib): DIR/network.png; with "
                        "'map plan', the map with the planned route beside MAP")
    p.add_argument("--figure", metavar="OUT.png", help="draw the figure here (implies --plot)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_map)


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be a positive number, got {value!r}")


def _cmd_map(args) -> int:
    if args.run_dirs[0] == "plan" and not Path("plan").is_dir():
        return _cmd_plan(args)
    _positive("--half-width", args.half_width)
    _positive("--lookahead", args.lookahead)
    _positive("--hfov", args.hfov)
    _positive("--merge", args.merge)
    if args.tilt is not None and not (math.isfinite(args.tilt) and abs(args.tilt) < 60):
        raise UsageError(f"--tilt must be a number of degrees between -60 and 60, got {args.tilt!r}")
    if args.hfov >= 170:
        raise UsageError(f"--hfov must be below 170 degrees, got {args.hfov!r}")
    for d in args.run_dirs:
        if not Path(d).is_dir():
            raise UsageError(f"run folder not found: {d}")
    if len(args.run_dirs) > 1:
        return _cmd_network(args)
    from .evaluate import make_map

    run_dir = Path(args.run_dirs[0])
    out = Path(args.out) if args.out else run_dir
    result = make_map(run_dir, out, ground_truth=args.truth, corridor_half_width=args.half_width,
                      lookahead_m=args.lookahead, hfov_deg=args.hfov,
                      fill_trajectory=args.out is None, odometry=args.odometry,
                      tilt_deg=args.tilt)
    net_line = _write_network(args, [run_dir], out, result)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    m = result["map"]
    print(f"map: {m['landmarks_left']} left and {m['landmarks_right']} right landmarks, "
          f"{m['junctions']} junctions, {m['cells']} cells, path {m['path_length_m']:.1f} m "
          f"-> {out / m['json']}, {out / m['png']}")
    print(net_line)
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
        print(f"odometry final / mean error: raw {od['raw_final_error_m']:.3f} / "
              f"{od['raw_mean_error_m']:.3f} m, corrected ({args.odometry}) "
              f"{od['corrected_final_error_m']:.3f} / {od['corrected_mean_error_m']:.3f} m "
              f"(true path {od['true_path_length_m']:.1f} m)")
    return 0


def _cmd_network(args) -> int:
    if not args.out:
        raise UsageError("with several run folders, --out DIR says where the network map "
                         "(DIR/network.json) goes")
    if args.odometry != "corridors":
        raise UsageError("the network map uses the corridor-axis odometry (--odometry corridors)")
    result: dict = {}
    line = _write_network(args, [Path(d) for d in args.run_dirs], Path(args.out), result)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(line)
        for r in result["network"].get("truth", []):
            print(f"  {r['node']} ({r['kind']}) -> true {r['true']} ({r['true_kind']}): "
                  f"{r['error_m']:.2f} m")
    return 0


def _write_network(args, run_dirs: list[Path], out: Path, result: dict) -> str:
    """Build, save (and draw) the network map of ``run_dirs`` into ``out``; fill
    ``result['network']``; return the line to print."""
    from ..network.netmap import build_network, save_network, score_against_truth
    from ..runlog import read_json

    net = build_network(run_dirs, args.merge, tilt_deg=args.tilt)
    path = save_network(net, out / NETWORK_JSON)
    kinds = [n["kind"] for n in net["nodes"]]
    info = {"json": str(path), "nodes": len(kinds), "junctions": kinds.count("junction"),
            "corners": kinds.count("corner"), "ends": kinds.count("end"),
            "edges": len(net["edges"]), "runs": len(run_dirs)}
    truth = Path(args.truth) if args.truth else run_dirs[0] / "truth.json"
    if truth.is_file():
        info["truth"] = score_against_truth(net, read_json(truth, "ground truth file"))
    line = (f"network: {info['nodes']} nodes ({info['junctions']} junctions, {info['corners']} "
            f"corners, {info['ends']} ends), {info['edges']} edges from {len(run_dirs)} "
            f"run{'s' if len(run_dirs) > 1 else ''} -> {path}")
    if args.plot or args.figure:
        from ..network.plot import draw_network

        png = Path(args.figure) if args.figure else out / NETWORK_PNG
        draw_network(net, png, title=f"network map of {len(run_dirs)} run(s)")
        info["png"] = str(png)
        line += f", {png}"
    result["network"] = info
    return line


def _cmd_plan(args) -> int:
    from ..network.netmap import load_network, plan, route_string

    rest = args.run_dirs[1:]
    if len(rest) != 3:
        raise UsageError("map plan needs MAP FROM TO (a network.json or its folder, two node "
                         f"ids or names), got {len(rest)} argument(s)")
    path = Path(rest[0])
    if path.is_dir():
        path = path / NETWORK_JSON
    net = load_network(path)
    r = plan(net, rest[1], rest[2])
    png = None
    if args.plot or args.figure:
        from ..network.plot import draw_network

        png = Path(args.figure) if args.figure else path.with_name(
            f"plan-{r['from']}-{r['to']}.png")
        draw_network(net, png, route=r["nodes"],
                     title=f"{r['from']} -> {r['to']}: {route_string(r['instructions']) or '-'}")
        r["png"] = str(png)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    steps = ", ".join(f"{a} at {n}" for a, n in zip(r["instructions"], r["at"])) or "no junction"
    print(f"route {r['from']} -> {r['to']}: {route_string(r['instructions']) or '(none)'}  "
          f"({steps}; via {' '.join(r['names'])}, {r['length_m']} m)")
    if png is not None:
        print(f"figure -> {png}")
    return 0
