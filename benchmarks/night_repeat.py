"""The night table of issue 11: event-based against frame-based teach and repeat, night and day.

Per (world, sensor, seed): the reactive navigator teaches the route through that sensor
(``sim --world W --teach`` with ``--sensor events`` or ``--camera webcam``) and the route
is repeated from the teach start through the same sensor; the repeat is scored against the
true teach path (ATE RMSE, completion: ``lowres_nav.repeat.sim``). Worlds: ``night`` (the
L-turn at 3 lux, every other light off) and ``l-turn`` (the same building at 300 lux, all
lights on). The frame camera is the ``webcam`` profile (auto-exposure, shot noise); the
event camera the default DAVIS346 with integrated event frames.

Run: ``python benchmarks/night_repeat.py [--seeds 5] [--jobs 2] [--out out/night-repeat]
[--scenarios "from start;..."]``; prints the table of docs/events.md and writes each
configuration's ``repeat_suite.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lowres_nav.repeat.suite import SCENARIOS, run_repeat_suite

#: (label, suite options)
SENSORS = {
    "frame camera (webcam)": {"camera": "webcam", "sensor": "frames"},
    "event camera (DAVIS346)": {"camera": None, "sensor": "events"},
}
WORLDS = {"day (l-turn, 300 lux)": "l-turn", "night (night, 3 lux, every other light off)": "night"}


def _cell(row) -> str:
    if row is None:
        return "-"
    ate = "-" if row["ate_rmse_m"] is None else f"{row['ate_rmse_m']:.3f}"
    worst = "-" if row["ate_rmse_max_m"] is None else f"{row['ate_rmse_max_m']:.3f}"
    return f"{row['completed']}/{row['runs']}, {ate} (worst {worst})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="out/night-repeat")
    ap.add_argument("--scenarios", default="from start",
                    help="semicolon-separated scenario names of lowres_nav.repeat.suite.SCENARIOS")
    args = ap.parse_args(argv)
    scen = [s.strip() for s in args.scenarios.split(";") if s.strip()]
    for s in scen:
        if s not in SCENARIOS:
            ap.error(f"unknown scenario {s!r}; known: {'; '.join(SCENARIOS)}")
    out = Path(args.out)
    results = {}
    for slabel, opts in SENSORS.items():
        tag = opts["sensor"] if opts["sensor"] == "events" else opts["camera"]
        res = run_repeat_suite(out / tag, worlds=list(WORLDS.values()), seeds=args.seeds,
                               jobs=args.jobs, scenarios=scen, camera=opts["camera"],
                               sensor=opts["sensor"])
        results[slabel] = res
    for sc in scen:
        print(f"\nscenario: {sc}; cells: completed/runs, ATE RMSE mean (worst) m, "
              f"{args.seeds} seeds\n")
        print("| light | " + " | ".join(SENSORS) + " |")
        print("|---|" + "---|" * len(SENSORS))
        for wlabel, world in WORLDS.items():
            cells = []
            for slabel in SENSORS:
                rows = [r for r in results[slabel]["rows"]
                        if r["world"] == world and r["scenario"] == sc]
                cells.append(_cell(rows[0] if rows else None))
            print(f"| {wlabel} | " + " | ".join(cells) + " |")
    summary = {k: {"rows": v["rows"], "wall_seconds": v["wall_seconds"],
                   "runs": [{kk: r.get(kk) for kk in ("world", "seed", "scenario", "completed",
                                                       "ate_rmse_m", "stop_reason", "success",
                                                       "collisions", "lost_frames")}
                            for r in v["runs"]]}
               for k, v in results.items()}
    (out / "night_repeat.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    print(f"\n-> {out / 'night_repeat.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
