"""The scenario suite: every world over K seeds, two worker processes, one table.

``run_suite`` writes ``DIR/runs/<world>-s<seed>/`` (a full sim run each),
``DIR/suite.csv`` (one row per world), ``DIR/suite.md`` (the same as a
markdown table) and ``DIR/suite.json`` (rows plus every run's key figures).
Worlds marked ``expected = "known-failure"`` may fail; the table says so
instead of hiding them.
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
from .world import builtin_worlds, load_world, with_illuminance

SUITE_COLUMNS = ("world", "camera", "runs", "successes", "lateral_rms_m", "lateral_max_m", "collisions",
                 "end_detections", "end_wall_distance_m", "false_ends", "mean_sim_s",
                 "landmarks_left", "landmarks_right", "odometry_error_raw_m",
                 "odometry_error_corrected_m", "expected", "verdict", "note")


def _run_one(task: dict[str, Any]) -> dict[str, Any]:
    """Worker: one sim run; returns the figures the table needs (small, picklable)."""
    import cv2

    cv2.setNumThreads(1)
    from ..config import load_config
    from .runner import run_sim

    cfg = load_config(task["config"]) if task["config"] else None
    t0 = time.perf_counter()
    world = load_world(task["world"])
    if task.get("illuminance_lux"):
        world = with_illuminance(world, task["illuminance_lux"])
    s = run_sim(world, task["out"], seed=task["seed"], seconds=task["seconds"],
                config=cfg, plot=task["plot"], camera=task.get("camera"),
                sensor=task.get("sensor", "frames"), events=task.get("events"),
                record=task.get("record", False), record_size=task.get("record_size"))
    max_wall = load_world(task["world"]).goal.end_max_wall_m
    ends = s["end_detections"]
    return {
        "world": s["world"], "camera": s["camera"]["profile"], "seed": task["seed"],
        "success": s["success"],
        "stop_reason": s["stop_reason"], "collisions": s["collisions"],
        "distance_m": s["distance_m"], "lateral_rms_m": s["lateral_rms_m"],
        "lateral_max_m": s["lateral_max_m"], "heading_rms_rad": s["heading_rms_rad"],
        "end_walls": [e["wall_distance_m"] for e in ends if e["wall_distance_m"] is not None],
        "false_ends": sum(1 for e in ends if e["wall_distance_axis_m"] is None
                          or e["wall_distance_axis_m"] > max_wall),
        "turns_taken": s["turns_taken"], "sim_seconds": s["sim_seconds"],
        "landmarks": {side: s.get("landmarks", {}).get(side) for side in ("left", "right")},
        "odometry": s.get("odometry"),
        "wall_seconds": round(time.perf_counter() - t0, 2), "out": str(task["out"]),
    }


def _mean(values: list[float]) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return round(sum(vals) / len(vals), 3) if vals else None


def aggregate(world_name: str, expected: str, note: str, runs: list[dict]) -> dict[str, Any]:
    """One table row from a world's runs."""
    succ = sum(1 for r in runs if r["success"])
    walls = [w for r in runs for w in r["end_walls"]]
    if expected == "ok":
        verdict = "ok" if succ == len(runs) else "FAIL"
    else:
        verdict = ("known failure: passed" if succ == len(runs) else
                   "known failure: failed as expected" if succ == 0 else
                   "known failure: partly passed")
    lat_max = [r["lateral_max_m"] for r in runs if r["lateral_max_m"] is not None]
    return {
        "world": world_name, "camera": ",".join(sorted({r.get("camera", "?") for r in runs})),
        "runs": len(runs), "successes": succ,
        "lateral_rms_m": _mean([r["lateral_rms_m"] for r in runs]),
        "lateral_max_m": round(max(lat_max), 3) if lat_max else None,
        "collisions": sum(r["collisions"] for r in runs),
        "end_detections": len(walls),
        "end_wall_distance_m": _mean(walls),
        "false_ends": sum(r["false_ends"] for r in runs),
        "mean_sim_s": _mean([r["sim_seconds"] for r in runs]),
        "landmarks_left": _landmark_cell(runs, "left"),
        "landmarks_right": _landmark_cell(runs, "right"),
        "odometry_error_raw_m": _mean([(r.get("odometry") or {}).get("raw_final_error_m")
                                       for r in runs]),
        "odometry_error_corrected_m": _mean([(r.get("odometry") or {}).get(
            "corrected_final_error_m") for r in runs]),
        "expected": expected, "verdict": verdict, "note": note,
    }


def landmark_totals(runs: list[dict], side: str) -> dict[str, int] | None:
    """Sum present / detected / false over the runs' landmark scores for one side."""
    scores = [(r.get("landmarks") or {}).get(side) for r in runs]
    scores = [sc for sc in scores if sc]
    if not scores:
        return None
    return {k: sum(int(sc[k]) for sc in scores) for k in ("present", "detected", "false")}


def _landmark_cell(runs: list[dict], side: str) -> str | None:
    """'detected/present (+false)' summed over the runs, e.g. '9/9 (+1)'."""
    t = landmark_totals(runs, side)
    if t is None or t["present"] == 0 and t["false"] == 0:
        return None
    return f"{t['detected']}/{t['present']} (+{t['false']})"


def format_table(rows: list[dict[str, Any]]) -> str:
    """The suite rows as a markdown table."""
    head = ("world", "camera", "runs", "successes", "lateral RMS (m)", "lateral max (m)", "collisions",
            "end detections", "mean wall dist. at end (m)", "false ends", "mean sim s",
            "landmarks L det/present (+false)", "landmarks R", "odometry error raw (m)",
            "corrected (m)", "expected", "verdict", "note")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = []
        for k in SUITE_COLUMNS:
            v = r[k]
            cells.append("-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v)))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_suite(out_dir: str | Path, *, worlds: list[str] | None = None, seeds: int = 3,
              jobs: int = 2, config: str | Path | None = None, seconds: float | None = None,
              plot: bool = True, stream: TextIO | None = None,
              camera: str | None = None, sensor: str = "frames",
              events: dict[str, Any] | None = None,
              illuminance_lux: float | None = None, record: bool = False,
              record_size: tuple[int, int] | None = None) -> dict[str, Any]:
    """Run every world (or ``worlds``) over seeds 0..K-1 with ``jobs`` processes,
    through camera profile ``camera`` (default: each world's own, else ``webcam``).

    ``sensor``/``events`` choose the robot's sensor (see :func:`.runner.run_sim`),
    ``illuminance_lux`` relights every world (see :func:`.world.with_illuminance`),
    ``record``/``record_size`` record every run's frames into its folder as ``sim --record``
    does (``sequence/``, what the seen-heading map correction reads).

    Returns ``{"rows": [...], "runs": [...], "wall_seconds": s, "ok": bool}``
    where ``ok`` is False when a world expected to pass did not.
    """
    stream = stream if stream is not None else sys.stderr
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(worlds) if worlds else list(builtin_worlds())
    meta = {}
    for n in names:
        w = load_world(n, camera=camera)  # fail early, in the parent, on a bad name or file
        meta[n] = (w.name, w.expected, w.note)
    tasks = [{"world": n, "seed": s, "out": str(out / "runs" / f"{meta[n][0]}-s{s}"),
              "config": str(config) if config else None, "seconds": seconds, "plot": plot,
              "camera": camera, "sensor": sensor, "events": events,
              "illuminance_lux": illuminance_lux, "record": record,
              "record_size": record_size}
             for n in names for s in range(seeds)]
    t0 = time.perf_counter()
    results: list[dict] = []
    if jobs <= 1:
        it = map(_run_one, tasks)
        pool = None
    else:
        pool = mp.get_context("spawn").Pool(jobs)
        it = pool.imap_unordered(_run_one, tasks)
    try:
        for r in it:
            results.append(r)
            stream.write(f"[{len(results)}/{len(tasks)}] {r['world']} ({r['camera']}) "
                         f"seed {r['seed']}: "
                         f"{'success' if r['success'] else 'FAIL'} ({r['stop_reason']}), "
                         f"{r['distance_m']} m, {r['wall_seconds']} s\n")
            stream.flush()
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    rows = []
    for n in names:
        name, expected, note = meta[n]
        runs = sorted((r for r in results if r["world"] == name), key=lambda r: r["seed"])
        rows.append(aggregate(name, expected, note, runs))
    wall = round(time.perf_counter() - t0, 1)
    with open(out / "suite.csv", "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(SUITE_COLUMNS)
        for r in rows:
            wr.writerow(["" if r[k] is None else r[k] for k in SUITE_COLUMNS])
    table = format_table(rows)
    totals = {side: landmark_totals(results, side) for side in ("left", "right")}
    lm_lines = []
    for side, t in totals.items():
        if t and t["present"]:
            lm_lines.append(f"{side}: {t['detected']} of {t['present']} landmarks detected "
                            f"({100.0 * t['detected'] / t['present']:.1f} %), {t['false']} false")
    cfg_note = f"navigator config: {config}" if config else "navigator config: defaults"
    cam_note = (f"camera: {camera}" if camera else
                "camera: each world's own (default webcam)")
    (out / "suite.md").write_text(
        f"# lowres-nav sim suite\n\n{len(names)} worlds x {seeds} seeds, {cam_note}, "
        f"{cfg_note}, {wall} s wall time with {jobs} worker(s).\n\n{table}\n"
        "lateral RMS: mean over runs of the RMS distance from the corridor centre-line in "
        "centering/homing mode; mean wall dist.: true distance to the wall straight ahead when "
        "end-of-corridor was declared; false ends: declarations more than the goal's "
        "end_max_wall_m from the corridor end; landmarks: doors detected / doors passed "
        "(+ false detections), summed over the runs (see the mapping section of the README).\n"
        + ("\nLandmarks over all runs: " + "; ".join(lm_lines) + ".\n" if lm_lines else ""),
        encoding="utf-8")
    ok = all(r["verdict"] != "FAIL" for r in rows)
    summary = {"rows": rows, "runs": sorted(results, key=lambda r: (r["world"], r["seed"])),
               "wall_seconds": wall, "seeds": seeds, "jobs": jobs, "landmarks": totals,
               "config": str(config) if config else None, "camera": camera, "ok": ok}
    write_json(out / "suite.json", summary)
    return summary
