"""The issue-12 measurements on the simulator (``python -m lowres_nav.network.bench``).

Per route of :data:`ROUTES` (campus: the world the follower was tuned on; wards: not
tuned on at first, then used to make the follower robust; clinic: held out at its first
run, later fixes made from its runs; school: held out, written with its routes before
any follower run on it; library: the same, round 4; museum: the same, fifth session;
hotel: the same, sixth; archive: the same, eighth; depot: the same, ninth; terminal: the
same, tenth; lab: the same, eleventh; court: the same, twelfth; see :data:`HELD_OUT`):

1. instructed runs over seeds ``0..K-1`` (seed 0 also records its frames at 32x24: the
   teach sequence) -> completion, collisions, branches taken;
2. a second traversal (seed ``K``, start moved 0.3 m left and turned 5 deg) with the
   instructions, recorded -> it also counts for completion;
3. a model per route trained on the teach run's odometry labels (0.5 m, 15 deg);
   action accuracy on the second traversal against labels from its true poses, and
   with a model trained on the teach run's true-pose labels;
4. route selection: every second traversal against every route's model;
5. classifier alone (no instruction list) on the routes in ``--alone``.

Writes ``OUT/networks.json`` and ``OUT/networks.md``. Slow: each run is 2-5 minutes of
one core; ``--jobs`` runs in parallel.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

#: name -> (world, instructions); every route has at least 4 junctions (T or X)
ROUTES = {
    "campus-1": ("campus", "F,L,L,F"),
    "campus-2": ("campus", "L,R,R,L"),
    "campus-3": ("campus", "F,F,R,L"),
    "wards-1": ("wards", "F,L,F,R,L"),
    "wards-2": ("wards", "F,F,R,L,F"),
    # held out: the world and these routes were written before any tuning on them
    "clinic-1": ("clinic", "F,L,R,L,F"),  # X, T (left), T from its stem twice, X
    "clinic-2": ("clinic", "L,F,R,F,L"),  # X, corner, T, T from its stem, corner, T, X
    # held out (round 3): school (a 2.4 m hall, offset side corridors), written with
    # these routes before any follower run on it
    "school-1": ("school", "F,F,L,R,L"),  # T, T, X, T from its stem, corner, T from its stem
    "school-2": ("school", "L,F,R,F,L"),  # T, corner, T, corner, T from its stem, X, T
    # held out (round 4): library (a 2.2 m spine, 1.9-2.1 m corridors, junctions 4.5 /
    # 9 / 12 m apart), written with these routes before any follower run on it
    "library-1": ("library", "F,L,R,F"),  # X, T, T from its stem, corner, X
    "library-2": ("library", "L,F,R,F,L"),  # X, corner, T, corner, X, T, X
    # tuned, NOT held out (eighth session, follow8): annex, built for the follower's
    # generic weaknesses (corners with a T 3.5-4 m after them, a T's right branch,
    # junctions 4-5 m apart, dim uneven lights) and used to tune it
    "annex-1": ("annex", "F,F,F,R"),  # X, T, T, corner, T (right)
    "annex-2": ("annex", "L,F,F,L"),  # X, corner, T, T, corner, T (left)
    # held out (fifth session): museum (a 2.6 m gallery under an off-centre row of
    # downlights, 1.8-2.3 m corridors), written with these routes by the lead before any
    # run on it; first measured on main a327099 (0/10) and on c72ea8c (0/10); tuned since
    # the tenth session (junction10)
    # tuned, NOT held out (twelfth session, rise12): rise-wide, a 2.5 m hall with a lit box
    # by the wall 2.5 m before each of its two T, a T 3.5 m after a corner, a 2.5 m upper
    # corridor (the wide corridor's weak rise, a look at a box before a T)
    "rise-wide-1": ("rise-wide", "F,F,F,R"),  # T, T, corner, T, corner, T (right)
    # tuned, NOT held out (thirteenth session, count13): count13-xhall, a 2.3 m hall with a
    # light floor (a small floor-wall step), an X and three T (junctions passed forward)
    "count13-1": ("count13-xhall", "F,F,F,L"),  # X, T, T, T (left)
    "museum-1": ("museum", "F,L,R,F"),  # X, T, T from its stem, corner, T
    "museum-2": ("museum", "L,F,R,F,F,L"),  # X, corner, T, corner, T, T, T, X
    # held out (sixth session): hotel (a 2.0 m room corridor with a door every 4-5 m, dim
    # centred downlights, 1.9-2.4 m corridors), written with these routes by the lead
    # before any follower or navigator run on it; tuned since the ninth session (turn9)
    "hotel-1": ("hotel", "F,F,L,F,F"),  # X, T, T from its stem, corner, T, corner, X
    "hotel-2": ("hotel", "L,F,R,F,L"),  # X, corner, T, corner, T, T, X
    # held out (eighth session): archive (a 2.2 m hall with two X, light floor, pale walls,
    # 1.9-2.1 m corridors), written with these routes by the lead before any follower or
    # navigator run on it; tuned since the ninth session (hall9, its opt-in rules)
    "archive-1": ("archive", "F,F,L,R,F"),  # X, T, X, T from its stem, corner, corner, X
    "archive-2": ("archive", "L,F,R,R,F,L"),  # X, corner, T, T, X, T, X
    # held out (ninth session): depot (a 2.3 m corridor under two side rows of panels, a T
    # 4.5 m from the start, 1.9-2.2 m corridors), written with these routes by the lead
    # before any follower or navigator run on it; no tuning
    "depot-1": ("depot", "F,F,F,L,F,L"),  # T, X, T, T from its stem, corner, T, T
    "depot-2": ("depot", "L,F,F,R,L"),  # T, corner, T, T, corner, T, T
    # held out (tenth session): terminal (a 2.5 m concourse under an off-centre panel row,
    # dark floor, 1.9-2.1 m corridors, a T reached from its stem at its end), written with
    # these routes by the lead before any follower or navigator run on it; no tuning
    "terminal-1": ("terminal", "F,F,L,F,F"),  # X, T, T, corner, T, corner, X (from the north)
    "terminal-2": ("terminal", "F,R,L,F,F,F"),  # X, T, corner, corner, T, T, T, X
    # held out (eleventh session): lab (a 2.1 m spine facing north under two rows of
    # recessed lights, 1.9-2.0 m corridors, a lit vending machine), written with these
    # routes by the lead before any follower or navigator run on it; no tuning
    "lab-1": ("lab", "F,F,R,F,F"),  # X, T, X, corner, T, corner, X
    "lab-2": ("lab", "F,L,R,F,F,L"),  # X, T, corner, corner, T from the west, X, T, X
    # held out (twelfth session): court (a 2.3 m hall facing west under a centred downlight
    # row and a dim panel row, 1.9-2.1 m corridors, a glass door, a lit box), written with
    # these routes by the lead before any follower or navigator run on it; no tuning
    "court-1": ("court", "F,F,R,L,F,R"),  # X, T, T, T from its stem, corner, X, corner, corner, T from its stem
    "court-2": ("court", "R,F,L,R,F"),  # X, corner, T, T, T from its stem, X
}
#: worlds held out at their first run (reported separately); clinic, since the ninth
#: session hotel (turn9) and archive (hall9), since the tenth museum (junction10), then had
#: fixes made from their runs (docs/networks.md); depot, lab and court are still untuned,
#: and terminal nearly so (its lit ticket machine rebuilt in a helper's scratch world, eleventh)
HELD_OUT = ("clinic", "school", "library", "museum", "hotel", "archive", "depot", "terminal",
            "lab", "court")
SECONDS = 320.0


def _world(name: str, offset: bool):
    from ..sim.world import load_world

    w = load_world(name)
    if not offset:
        return w
    x, y, th = w.start_pose
    nx, ny = -math.sin(th), math.cos(th)
    return replace(w, start_pose=(x + 0.3 * nx, y + 0.3 * ny, th + math.radians(5.0)),
                   start_jitter_m=0.0, start_jitter_rad=0.0)


def _run(task: dict[str, Any]) -> dict[str, Any]:
    import cv2

    cv2.setNumThreads(1)
    from ..network.follower import parse_route
    from ..sim.runner import run_sim

    model = None
    if task.get("model"):
        from .classifier import load_model

        model = load_model(task["model"])
    world = _world(task["world"], task.get("offset", False))
    route = parse_route(task["route"]) if task.get("route") else None
    t0 = time.time()
    s = run_sim(world, task["out"], seed=task["seed"], seconds=SECONDS, plot=False,
                mapping=False, record=task.get("record", False), record_size=(32, 24),
                route=route, route_model=model, route_junctions=task.get("junctions"))
    r = s["route"]
    return {**{k: v for k, v in task.items() if k != "model"}, "model": bool(task.get("model")),
            "success": s["success"], "completed": r["completed"], "taken": r["taken"],
            "follower_taken": r["follower_taken"], "diagnosis": r.get("diagnosis"),
            "collisions": s["collisions"],
            "stop_reason": s["stop_reason"], "sim_seconds": s["sim_seconds"],
            "drive_start_min_wall_m": s["drive_start_min_wall_m"],
            "wall_seconds": round(time.time() - t0, 1)}


def _pool(tasks: list[dict[str, Any]], jobs: int) -> list[dict[str, Any]]:
    if jobs <= 1:
        return [_run(t) for t in tasks]
    with mp.get_context("spawn").Pool(jobs) as pool:
        return list(pool.imap(_run, tasks))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/networks")
    ap.add_argument("--seeds", type=int, default=2, help="instructed seeds per route (+1 "
                    "second traversal)")
    ap.add_argument("--routes", default=",".join(ROUTES))
    ap.add_argument("--alone", default="campus-1,wards-2",
                    help="routes also driven by the classifier alone")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only-seeds", metavar="A,B",
                    help="just instructed runs with these seeds (completion only), into "
                         "OUT/completion-SEEDS.json")
    ap.add_argument("--percepts", metavar="WORLD[:LIGHTING]",
                    help="only print the side-opening percept along WORLD's first corridor "
                         "(open loop; x, drop left/right, ahead, learned left/right), e.g. "
                         "wards:lights")
    args = ap.parse_args(argv)
    if args.percepts:
        name, _, light = args.percepts.partition(":")
        for row in percept_profile(name, light or None):
            print(" ".join(f"{v:6.2f}" for v in row))
        return 0
    if args.only_seeds:
        return _completion_only(args)
    from .classifier import label_actions, train
    from .data import load_sequence

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [n for n in args.routes.split(",") if n]
    t0 = time.time()
    tasks = []
    for name in names:
        world, route = ROUTES[name]
        for seed in range(args.seeds):
            tasks.append({"name": name, "world": world, "route": route, "seed": seed,
                          "record": seed == 0, "out": str(out / f"{name}-s{seed}")})
        tasks.append({"name": name, "world": world, "route": route, "seed": args.seeds,
                      "offset": True, "record": True, "out": str(out / f"{name}-second")})
    runs = _pool(tasks, args.jobs)

    # classifiers ---------------------------------------------------------
    models: dict[str, Any] = {}
    actions: dict[str, Any] = {}
    seconds: dict[str, Any] = {}
    for name in names:
        teach = load_sequence(out / f"{name}-s0")
        second = load_sequence(out / f"{name}-second")
        seconds[name] = second
        res = {}
        for source in ("odometry", "truth"):
            poses = teach.odom if source == "odometry" else teach.truth
            labels = label_actions(poses[:, 0], poses[:, 1], poses[:, 2])
            m = train(teach.frames, labels, poses)  # the place model needs the path
            if source == "odometry":
                models[name] = m
                size = m.save(out / f"{name}.model")
            truth_labels = label_actions(second.truth[:, 0], second.truth[:, 1],
                                         second.truth[:, 2])
            pred = m.predict_many(second.frames, odom=second.odom)
            pairs = [(p, lab) for p, lab in zip(pred, truth_labels) if lab]
            acc = sum(p == lab for p, lab in pairs) / len(pairs)
            turns = [(p, lab) for p, lab in pairs if lab != "forward"]
            res[source] = {"accuracy": round(acc, 4), "frames": len(pairs),
                           "turn_recall": round(sum(p == lab for p, lab in turns) /
                                                max(1, len(turns)), 4),
                           "turn_frames": len(turns),
                           "always_forward": round(sum(lab == "forward" for _, lab in pairs) /
                                                   len(pairs), 4)}
        actions[name] = {**res, "model_bytes": size}
    selection = {}
    for name, seq in seconds.items():
        scores = {m: float(models[m].frame_distances(seq.frames, seq.odom).mean()) for m in names}
        selection[name] = {"chosen": min(scores, key=scores.get),
                           "scores": {k: round(v, 4) for k, v in scores.items()}}
    # classifier alone ------------------------------------------------------
    alone_tasks = []
    for name in [n for n in args.alone.split(",") if n in names]:
        world, route = ROUTES[name]
        alone_tasks.append({"name": name, "world": world, "route": "", "seed": args.seeds + 1,
                            "model": str(out / f"{name}.model"),
                            "junctions": len(route.split(",")),
                            "out": str(out / f"{name}-alone")})
    alone = _pool(alone_tasks, args.jobs)
    for a in alone:  # scored against the route's own instructions
        from .follower import parse_route

        want = parse_route(ROUTES[a["name"]][1])
        a["instructions"] = want
        a["completed"] = a["taken"][:len(want)] == want and a["collisions"] == 0
    result = {"runs": runs, "actions": actions, "selection": selection, "alone": alone,
              "wall_seconds": round(time.time() - t0, 1)}
    (out / "networks.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    (out / "networks.md").write_text(format_md(result), encoding="utf-8")
    print(format_md(result))
    return 0


def _completion_only(args) -> int:
    from .score import describe_diagnosis

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(v) for v in args.only_seeds.split(",") if v.strip()]
    tasks = [{"name": name, "world": ROUTES[name][0], "route": ROUTES[name][1], "seed": seed,
              "out": str(out / f"{name}-s{seed}")}
             for name in [n for n in args.routes.split(",") if n] for seed in seeds]
    runs = _pool(tasks, args.jobs)
    path = out / f"completion-{'-'.join(map(str, seeds))}.json"
    path.write_text(json.dumps(runs, indent=1), encoding="utf-8")
    for r in runs:
        print(f"{r['name']:10s} seed {r['seed']}: {'completed' if r['completed'] else 'NOT'} "
              f"taken {','.join(a[0].upper() for a in r['taken'])} collisions {r['collisions']}"
              + (f" -- {describe_diagnosis(r['diagnosis'])}" if r.get("diagnosis") else ""))
    causes = Counter(r["diagnosis"]["cause"] for r in runs if r.get("diagnosis"))
    done = sum(r["completed"] for r in runs)
    print(f"{done}/{len(runs)} completed, {sum(r['collisions'] for r in runs)} collisions"
          + ("; not completed: " + ", ".join(f"{k} {v}" for k, v in sorted(causes.items()))
             if causes else ""))
    return 0


def percept_profile(world_name: str, lighting: str | None = None, step_m: float = 0.04,
                    camera: str = "webcam") -> list[tuple[float, ...]]:
    """Open loop, no follower: the side-opening percept along the first segment's
    centre-line of a world (its lighting replaced by ``lighting`` when given), from its
    start to its end: rows of (x along the segment, floor_left, floor_right, floor_ahead,
    learned_left, learned_right): the strongest drop's rows, then the learned boundary's
    (:func:`lowres_nav.network.floor_model.learned_floor_rows`)."""
    from ..navigator import Navigator
    from ..sim.render import Renderer
    from ..sim.world import load_world
    from .floor_model import learned_floor_rows
    from .percepts import floor_ahead, floor_rows

    w = load_world(world_name)
    if lighting:
        w = replace(w, lighting=lighting)
    seg = w.segments[0]
    (x0, y0), (x1, y1) = seg.start, seg.end
    length = math.hypot(x1 - x0, y1 - y0)
    th = math.atan2(y1 - y0, x1 - x0)
    r = Renderer(w, camera=camera, seed=1)
    nav = Navigator()
    out = []
    for i in range(int((length - 2.0) / step_m)):
        s_m = 1.0 + i * step_m
        nav.step(r.render(x0 + s_m * math.cos(th), y0 + s_m * math.sin(th), th, v=0.4), i / 30)
        img = nav.last_image
        out.append((s_m, *floor_rows(img), floor_ahead(img), *learned_floor_rows(img)))
    return out


def format_md(r: dict[str, Any]) -> str:
    lines = ["| route | runs | completed | collisions | taken (per run) |", "|---|---|---|---|---|"]
    by: dict[str, list] = {}
    for run in r["runs"]:
        by.setdefault(run["name"], []).append(run)
    for name, rs in by.items():
        lines.append(f"| {name} ({rs[0]['world']}: {rs[0]['route']}) | {len(rs)} | "
                     f"{sum(x['completed'] for x in rs)} | {sum(x['collisions'] for x in rs)} | "
                     + "; ".join(",".join(a[0].upper() for a in x["taken"]) or "-" for x in rs)
                     + " |")
    n = len(r["runs"])
    done = sum(x["completed"] for x in r["runs"])
    lines.append(f"\nInstructed routes: {done}/{n} completed "
                 f"({100.0 * done / max(1, n):.0f} %), "
                 f"{sum(x['collisions'] for x in r['runs'])} collisions.\n")
    lines += ["| route | accuracy (odometry labels) | turn recall | accuracy (true labels) | "
              "always-forward | model bytes | selected |", "|---|---|---|---|---|---|---|"]
    for name, a in r["actions"].items():
        sel = r["selection"][name]["chosen"]
        lines.append(f"| {name} | {a['odometry']['accuracy']:.3f} | "
                     f"{a['odometry']['turn_recall']:.3f} ({a['odometry']['turn_frames']}) | "
                     f"{a['truth']['accuracy']:.3f} | {a['odometry']['always_forward']:.3f} | "
                     f"{a['model_bytes']} | {sel}{'' if sel == name else ' (WRONG)'} |")
    ok = sum(v["chosen"] == k for k, v in r["selection"].items())
    lines.append(f"\nRoute selection: {ok}/{len(r['selection'])} correct.\n")
    if r["alone"]:
        lines.append("Classifier alone: " + ", ".join(
            f"{a['name']} {'completed' if a['completed'] else 'not completed'} (took "
            f"{','.join(x[0].upper() for x in a['taken']) or '-'})" for a in r["alone"]))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
