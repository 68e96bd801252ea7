"""The teach-and-repeat suite: per world and seed, one teach and the repeat scenarios.

``lowres-nav sim --repeat-suite [--worlds a,b] [--seeds K] [--jobs N] [--out DIR]``. Per
(world, seed): the reactive navigator drives the world (``sim --teach``) and the route is
repeated in each scenario of :data:`SCENARIOS`. Writes ``DIR/runs/WORLD-sSEED/<scenario>/``
(full repeat run folders), ``DIR/repeat_suite.md`` / ``.csv`` / ``.json``.
"""

from __future__ import annotations

import csv
import math
import multiprocessing as mp
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from ..runlog import write_json

#: name -> (start offset (along m, lateral m, yaw deg), odometry scale, corrections, lights-off)
SCENARIOS: dict[str, tuple[tuple[float, float, float], float, str, int | None]] = {
    "from start": ((0.0, 0.0, 0.0), 1.0, "full", None),
    "1.5 m along, 0.3 m aside, odometry x1.05": ((1.5, 0.3, 0.0), 1.05, "full", None),
    "same, heading only (no along, no lateral)": ((1.5, 0.3, 0.0), 1.05, "heading", None),
    "same, replay only": ((1.5, 0.3, 0.0), 1.05, "replay", None),
    "from start, every 2nd light off": ((0.0, 0.0, 0.0), 1.0, "full", 2),
}
#: short names for ``sim --repeat-suite --scenarios``
SCENARIO_KEYS = {"start": "from start", "offset": "1.5 m along, 0.3 m aside, odometry x1.05",
                 "heading": "same, heading only (no along, no lateral)",
                 "replay": "same, replay only", "lights-off": "from start, every 2nd light off"}
#: every built-in world: in each the reactive navigator drives a route to teach
REPEAT_WORLDS = ("straight", "side-lights", "dim", "no-lights", "textureless", "l-turn",
                 "t-junction", "loop", "distractor", "glass-door", "facing-wall", "near-wall")
COLUMNS = ("world", "scenario", "runs", "completed", "collisions", "ate_rmse_m", "ate_rmse_max_m",
           "ate_median_m", "rpe_rmse_deg", "lateral_rms_m", "lateral_max_m",
           "final_along_error_m", "lost_frames")


def _one(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Worker: teach one (world, seed), repeat every scenario; small result rows."""
    import cv2

    cv2.setNumThreads(1)
    from ..sim.runner import run_sim
    from ..sim.world import load_world, with_illuminance
    from .repeat import RepeatConfig
    from .sim import run_repeat_sim

    base = Path(task["out"])
    route = base / "route"
    t0 = time.perf_counter()
    world = load_world(task["world"])
    if task.get("illuminance_lux") is not None:
        world = with_illuminance(world, task["illuminance_lux"])
    sensor, events = task.get("sensor", "frames"), task.get("events")
    nav_cfg = None
    if task.get("config"):  # the teach drive's navigator (the repeat has its own controller)
        from ..config import load_config

        nav_cfg = load_config(task["config"])
    s = run_sim(world, base / "teach", seed=task["seed"], plot=False, mapping=False,
                teach=route, camera=task["camera"], sensor=sensor, events=events,
                config=nav_cfg)
    rows = [{"world": task["world"], "seed": task["seed"], "scenario": "teach",
             "success": s["success"], "teach": s.get("teach"),
             "wall_s": round(time.perf_counter() - t0, 1)}]
    for j, name in enumerate(task["scenarios"]):
        offset, scale, corr, lights = SCENARIOS[name]
        t0 = time.perf_counter()
        r = run_repeat_sim(world, route, base / f"repeat{j}", seed=task["seed"],
                           start_offset=offset, odometry_scale=scale,
                           # "full" as None: the sensor's own defaults (events/tuning.py)
                           config=None if corr == "full" else RepeatConfig.named(corr),
                           lights_off_every=lights,
                           camera=task["camera"], plot=task["plot"], sensor=sensor,
                           events=events)
        rows.append({"world": task["world"], "seed": task["seed"], "scenario": name,
                     "stop_reason": r["stop_reason"], "collisions": r["collisions"],
                     **r["repeat"], "step_us_median": r["compute_us"]["median"],
                     "out": str(base / f"repeat{j}"), "wall_s": round(time.perf_counter() - t0, 1)})
    return rows


def _mean(vals):
    vals = [v for v in vals if v is not None and math.isfinite(v)]
    return round(sum(vals) / len(vals), 4) if vals else None


def aggregate(rows: list[dict[str, Any]], worlds: list[str], scenarios: list[str]
              ) -> list[dict[str, Any]]:
    """One row per (world, scenario) plus an 'all' row per scenario."""
    out = []
    for w in list(worlds) + ["all"]:
        for sc in scenarios:
            rs = [r for r in rows if r["scenario"] == sc and (w == "all" or r["world"] == w)]
            if not rs:
                continue
            ates = [r["ate_rmse_m"] for r in rs if r["ate_rmse_m"] is not None]
            out.append({
                "world": w, "scenario": sc, "runs": len(rs),
                "completed": sum(1 for r in rs if r["completed"]),
                "collisions": sum(r["collisions"] for r in rs),
                "ate_rmse_m": _mean(ates), "ate_rmse_max_m": round(max(ates), 4) if ates else None,
                "ate_median_m": _mean([r["ate_median_m"] for r in rs]),
                "rpe_rmse_deg": _mean([r["rpe_rmse_deg"] for r in rs]),
                "lateral_rms_m": _mean([r["lateral_rms_m"] for r in rs]),
                "lateral_max_m": max((r["lateral_max_m"] for r in rs
                                      if r["lateral_max_m"] is not None), default=None),
                "final_along_error_m": _mean([r["final_along_error_m"] for r in rs]),
                "lost_frames": sum(r["lost_frames"] for r in rs),
            })
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    head = ("world", "scenario", "runs", "completed", "collisions", "ATE RMSE (m, mean)",
            "ATE RMSE (m, worst)", "ATE median (m)", "RPE RMSE (deg)", "lateral RMS (m)",
            "lateral max (m)", "final along error (m)", "lost frames")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = ["-" if r[k] is None else (f"{r[k]:.3f}" if isinstance(r[k], float) else str(r[k]))
                 for k in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_repeat_suite(out_dir: str | Path, *, worlds: list[str] | None = None, seeds: int = 5,
                     jobs: int = 2, scenarios: list[str] | None = None, plot: bool = False,
                     camera: str | None = None, stream: TextIO | None = None,
                     sensor: str = "frames", events: dict[str, Any] | None = None,
                     illuminance_lux: float | None = None,
                     config: str | Path | None = None) -> dict[str, Any]:
    """Teach and repeat every world x seed through ``camera`` (a profile name; default each
    world's own) or, with ``sensor="events"``, an event camera (``events``: its options);
    ``illuminance_lux`` relights every world; ``config`` (a navigator TOML file) drives the
    teach runs instead of the sensor's defaults (the repeats use the repeat controller's
    own settings); returns rows, per-run results and timing."""
    stream = stream if stream is not None else sys.stderr
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(worlds) if worlds else list(REPEAT_WORLDS)
    scen = list(scenarios) if scenarios else list(SCENARIOS)
    tasks = [{"world": w, "seed": s, "out": str(out / "runs" / f"{w}-s{s}"), "scenarios": scen,
              "plot": plot, "camera": camera, "sensor": sensor, "events": events,
              "illuminance_lux": illuminance_lux,
              "config": str(config) if config is not None else None}
             for w in names for s in range(seeds)]
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    pool = mp.get_context("spawn").Pool(jobs) if jobs > 1 else None
    it = pool.imap_unordered(_one, tasks) if pool else map(_one, tasks)
    try:
        for k, rows in enumerate(it, 1):
            results.extend(rows)
            first = rows[1] if len(rows) > 1 else rows[0]
            stream.write(f"[{k}/{len(tasks)}] {rows[0]['world']} seed {rows[0]['seed']}: teach "
                         f"{'ok' if rows[0]['success'] else 'FAIL'}, from start ATE "
                         f"{first.get('ate_rmse_m')} m\n")
            stream.flush()
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    repeats = [r for r in results if r["scenario"] != "teach"]
    table_rows = aggregate(repeats, names, scen)
    wall = round(time.perf_counter() - t0, 1)
    with open(out / "repeat_suite.csv", "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(COLUMNS)
        for r in table_rows:
            wr.writerow(["" if r[k] is None else r[k] for k in COLUMNS])
    teaches = [r for r in results if r["scenario"] == "teach"]
    kbpm = [r["teach"]["kb_per_m"] for r in teaches if r.get("teach")]
    table = format_table(table_rows)
    camera_note = camera or "each world's own"
    if sensor == "events":
        camera_note = f"event camera ({(events or {}).get('sensor') or 'davis346'})"
    if illuminance_lux is not None:
        camera_note += f", {illuminance_lux:g} lux"
    (out / "repeat_suite.md").write_text(
        f"# lowres-nav teach-and-repeat suite\n\n{len(names)} worlds x {seeds} seeds, camera: "
        f"{camera_note}, "
        f"{wall} s wall time with {jobs} worker(s). Teach: the reactive navigator "
        f"({sum(1 for r in teaches if r['success'])}/{len(teaches)} teach drives reached "
        f"their goal); routes {min(kbpm, default=0):.1f}-{max(kbpm, default=0):.1f} KB per m.\n\n"
        f"{table}", encoding="utf-8")
    summary = {"rows": table_rows, "runs": results, "wall_seconds": wall, "seeds": seeds,
               "worlds": names, "scenarios": scen, "camera": camera, "sensor": sensor,
               "events": events, "illuminance_lux": illuminance_lux}
    write_json(out / "repeat_suite.json", summary)
    return summary
