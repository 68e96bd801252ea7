"""The per-route classifier measurements, offline (``python -m lowres_nav.network.learnbench
REC_DIR``).

``REC_DIR`` holds, per route NAME, the recorded runs ``NAME-s0`` (the teach run) and
``NAME-second`` (the second traversal: another seed, start moved 0.3 m and turned 5 deg),
as ``lowres-nav sim --route ... --record --record-size 32x24`` writes them, and optionally
classifier-alone runs ``NAME-alone-s*`` (``sim --route-model NAME.model --route-junctions
N``, no instruction list). For every route:

* a model trained on the teach run's *odometry* labels (0.5 m, 15 deg), scored on the
  second traversal against labels made by the same rule from its *true* poses: accuracy,
  balanced accuracy (mean per-class recall), turn recall and the accuracy of always
  answering ``forward`` on the same frames; from the current image alone (what the follower
  uses) and with the temporal prior; and a model trained on true-pose labels;
* the ceiling of any place -> action model: each second-traversal frame given the teach
  label of the teach frame nearest in true pose;
* route selection among all the routes' models: per window of N consecutive frames of
  every second traversal (N = 1: the reference's per-frame style), the model whose
  prototypes are nearest on average (by image over the whole route, or by image among
  the prototypes near the frame's odometry progress); and at every frame, the model
  chosen from all frames since the traversal's start ("from start"). Windows (frames)
  where the true place is also on another route's teach path (within 0.5 m and 30 deg
  of it) are counted apart (shared), since nothing tells those routes apart there;
* classifier-alone runs: completed when the branches taken (simulator truth) begin with
  the teach run's and nothing was hit.

``--record`` first drives and records the runs that are missing (teach: seed 0; second
traversal: seed 1, start moved 0.3 m left and turned 5 deg, no jitter; one at a time),
``--alone SEEDS`` then drives each route by its model alone with those seeds (after
``--teach``'s run). ``--turn-limit-off`` runs them with ``corridor_max_turn_rad = 0``:
with main's 0.35 rad the follower's routes fail (campus-1 seed 0 missed its left turn and
collided; the offset second traversals collided in the first 30 s).

Writes ``REC_DIR/learnbench.json`` and prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .classifier import action_scores, label_actions, train
from .data import load_sequence

WINDOWS = (1, 30, 150)
#: the bench's routes and two more on campus (4 junctions each)
ROUTES = {"campus-4": ("campus", "R,F,L,F"), "campus-5": ("campus", "L,L,L,F")}
SECONDS = 320.0


def _drive(name: str, out: Path, seed: int, *, offset: bool, record: bool,
           model_path: Path | None, turn_limit_off: bool) -> None:
    from dataclasses import replace

    from ..config import NavigatorConfig
    from ..sim.runner import run_sim
    from .bench import ROUTES as BENCH, _world
    from .classifier import load_model
    from .follower import parse_route

    world, route = {**BENCH, **ROUTES}[name]
    cfg = NavigatorConfig()
    if turn_limit_off:
        cfg = replace(cfg, corridor_max_turn_rad=0.0)
    kw: dict[str, Any] = {"route": parse_route(route)}
    if model_path is not None:  # no instruction list: the model chooses
        kw = {"route": None, "route_model": load_model(model_path),
              "route_junctions": len(parse_route(route))}
    run_sim(_world(world, offset), out, seed=seed, seconds=SECONDS, plot=False,
            mapping=False, record=record, record_size=(32, 24), config=cfg, **kw)


def _labels(poses: np.ndarray) -> list[str]:
    return label_actions(poses[:, 0], poses[:, 1], poses[:, 2])


def ceiling(teach_truth: np.ndarray, teach_labels: list[str],
            second_truth: np.ndarray) -> list[str]:
    """Per second-traversal frame, the teach label of the teach frame nearest in true pose
    (position + 0.5 m per rad of heading), searched forward from the last match."""
    j, out = 0, []
    for x, y, th in second_truth:
        lo, hi = max(0, j - 50), min(len(teach_truth), j + 400)
        seg = teach_truth[lo:hi]
        dth = np.abs(np.remainder(seg[:, 2] - th + math.pi, 2 * math.pi) - math.pi)
        j = lo + int(np.argmin(np.hypot(seg[:, 0] - x, seg[:, 1] - y) + 0.5 * dth))
        out.append(teach_labels[j] or "forward")
    return out


def shared_frames(truth: np.ndarray, others: list[np.ndarray], radius: float = 0.5,
                  max_dth: float = math.radians(30)) -> np.ndarray:
    """Per frame: is the pose also on one of the ``others`` teach paths (same place,
    same heading)?"""
    out = np.zeros(len(truth), bool)
    for o in others:
        for i, (x, y, th) in enumerate(truth):
            if out[i]:
                continue
            near = np.hypot(o[:, 0] - x, o[:, 1] - y) <= radius
            if near.any():
                dth = np.abs(np.remainder(o[near, 2] - th + math.pi, 2 * math.pi) - math.pi)
                out[i] = bool((dth <= max_dth).any())
    return out


def selection(models: dict[str, Any], seconds: dict[str, Any],
              shared: dict[str, np.ndarray], odometry: bool) -> dict[str, Any]:
    """Per window size: correct / windows, over all windows and over the windows whose
    frames are mostly on this route alone. ``odometry``: each frame compared with the
    prototypes near its odometry progress from the traversal's start."""
    names = list(models)
    res: dict[str, Any] = {}
    dist = {n: np.stack([models[m].frame_distances(
        seconds[n].frames, seconds[n].odom if odometry else None) for m in names])
        for n in seconds}
    for w in WINDOWS:
        tot = ok = tot_x = ok_x = 0
        for n, d in dist.items():
            steps = range(0, d.shape[1] - w + 1, max(1, w // 2))
            for a in steps:
                pick = names[int(np.argmin(d[:, a:a + w].mean(axis=1)))]
                right = pick == n
                tot += 1
                ok += right
                if shared[n][a:a + w].mean() < 0.5:
                    tot_x += 1
                    ok_x += right
        res[str(w)] = {"windows": tot, "correct": ok, "accuracy": ok / max(1, tot),
                       "exclusive_windows": tot_x, "exclusive_correct": ok_x,
                       "exclusive_accuracy": ok_x / max(1, tot_x)}
    res["whole"] = {n: names[int(np.argmin(d.mean(axis=1)))] for n, d in dist.items()}
    # at every frame, the route chosen from all the evidence since the traversal's start
    tot = ok = tot_x = ok_x = 0
    per: dict[str, Any] = {}
    for n, d in dist.items():
        cum = np.cumsum(d, axis=1) / np.arange(1, d.shape[1] + 1)
        right = np.array([names[k] == n for k in np.argmin(cum, axis=0)])
        own = ~shared[n]
        per[n] = {"frames": int(len(right)), "correct": int(right.sum()),
                  "own_frames": int(own.sum()), "own_correct": int(right[own].sum())}
        tot += len(right)
        ok += int(right.sum())
        tot_x += int(own.sum())
        ok_x += int(right[own].sum())
    res["from_start"] = {"windows": tot, "correct": ok, "accuracy": ok / max(1, tot),
                         "exclusive_windows": tot_x, "exclusive_correct": ok_x,
                         "exclusive_accuracy": ok_x / max(1, tot_x), "per_route": per}
    return res


def alone_runs(rec: Path, name: str, taught: list[str],
               junctions: int | None = None) -> list[dict[str, Any]]:
    """Classifier-alone runs of a route: completed when the branches taken (truth) begin
    with the taught ones (the first ``junctions``, as many as the run was told to pass)
    and nothing was hit."""
    if junctions is not None:
        taught = taught[:junctions]
    out = []
    for d in sorted(rec.glob(f"{name}-alone-s*")):
        try:
            s = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        taken = s.get("route", {}).get("taken", [])
        out.append({"run": d.name, "taken": taken, "collisions": s.get("collisions", 0),
                    "completed": taken[:len(taught)] == taught and s.get("collisions", 0) == 0})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rec", metavar="REC_DIR")
    ap.add_argument("--routes", default="campus-1,campus-2,campus-3,campus-4,campus-5,"
                    "wards-1,wards-2")
    ap.add_argument("--select", default="", metavar="NAME,...",
                    help="route selection tested on these routes' second traversals only "
                         "(default: all; one that left its taught route is no test), "
                         "among all the routes' models")
    ap.add_argument("--teach", default="", metavar="NAME=SUFFIX,...",
                    help="teach run folder NAME-SUFFIX for these routes (default NAME-s0)")
    ap.add_argument("--record", action="store_true",
                    help="first drive and record the teach and second runs that are missing")
    ap.add_argument("--alone", default="", metavar="S,S",
                    help="drive each route by its model alone with these seeds")
    ap.add_argument("--turn-limit-off", action="store_true",
                    help="drive with corridor_max_turn_rad = 0 (see above)")
    args = ap.parse_args(argv)
    rec = Path(args.rec)
    if args.record:
        for n in args.routes.split(","):
            for kind, seed, offset in (("s0", 0, False), ("second", 1, True)):
                if not (rec / f"{n}-{kind}" / "summary.json").is_file():
                    _drive(n, rec / f"{n}-{kind}", seed, offset=offset, record=True,
                           model_path=None, turn_limit_off=args.turn_limit_off)
    teach_of = {n: "s0" for n in args.routes.split(",")}
    teach_of.update(dict(kv.split("=", 1) for kv in args.teach.split(",") if "=" in kv))
    names = [n for n in args.routes.split(",")
             if (rec / f"{n}-{teach_of[n]}").is_dir() and (rec / f"{n}-second").is_dir()]
    models, seconds, teach_truth, rows = {}, {}, {}, {}
    for n in names:
        teach = load_sequence(rec / f"{n}-{teach_of[n]}")
        second = load_sequence(rec / f"{n}-second")
        odom_labels = _labels(teach.odom)
        m = train(teach.frames, odom_labels, teach.odom)
        size = m.save(rec / f"{n}.model")
        mt = train(teach.frames, _labels(teach.truth), teach.truth)
        truth_labels = _labels(second.truth)
        summ = json.loads((rec / f"{n}-{teach_of[n]}" / "summary.json").read_text())
        taught = summ["route"]["taken"]
        sec = json.loads((rec / f"{n}-second" / "summary.json").read_text())["route"]
        rows[n] = {
            "teach": f"{n}-{teach_of[n]}", "model_bytes": size, "prototypes": len(m.prototypes),
            "teach_taken": taught, "teach_completed": summ["route"]["completed"],
            "second_taken": sec["taken"], "second_completed": sec["completed"],
            "odometry": action_scores(m.predict_many(second.frames, odom=second.odom),
                                      truth_labels),
            "image": action_scores(m.predict_many(second.frames, prior=False), truth_labels),
            "prior": action_scores(m.predict_many(second.frames, prior=True), truth_labels),
            "truth_trained": action_scores(mt.predict_many(second.frames, odom=second.odom),
                                           truth_labels),
            "ceiling": action_scores(ceiling(teach.truth, odom_labels, second.truth),
                                     truth_labels)}
        for seed in [int(v) for v in args.alone.split(",") if v.strip()]:
            _drive(n, rec / f"{n}-alone-s{seed}", seed, offset=False, record=False,
                   model_path=rec / f"{n}.model", turn_limit_off=args.turn_limit_off)
        from .bench import ROUTES as BENCH

        instructions = {**BENCH, **ROUTES}.get(n, ("", ""))[1].split(",")
        rows[n]["alone"] = alone_runs(rec, n, taught, len(instructions))
        models[n], seconds[n], teach_truth[n] = m, second, teach.truth
    chosen = [n for n in (args.select.split(",") if args.select else names) if n in names]
    shared = {n: shared_frames(seconds[n].truth, [teach_truth[o] for o in names if o != n])
              for n in chosen}
    tested = {n: seconds[n] for n in chosen}
    sel = {"routes": names, "tested": chosen,
           "image": selection(models, tested, shared, False),
           "odometry": selection(models, tested, shared, True)}
    for n in chosen:
        rows[n]["shared_frames"] = float(shared[n].mean())
    result = {"routes": rows, "selection": sel}
    (rec / "learnbench.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    print(format_md(result))
    return 0


def format_md(r: dict[str, Any]) -> str:
    f = "{:.3f}".format
    lines = ["| route | teach / second taken | accuracy | balanced | turn recall (frames) | "
             "always forward | image alone: acc / turn | image search, no odometry: acc / "
             "turn | truth-label model: acc / turn | ceiling: acc / turn | model | "
             "classifier alone |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, a in r["routes"].items():
        od, im, pr, tt, ce = (a["odometry"], a["image"], a["prior"], a["truth_trained"],
                              a["ceiling"])
        al = a["alone"]
        alone = (f"{sum(x['completed'] for x in al)} / {len(al)}" if al else "-")
        lines.append(
            f"| {n} | {','.join(x[0].upper() for x in a['teach_taken'])} / "
            f"{','.join(x[0].upper() for x in a['second_taken'])} | {f(od['accuracy'])} | "
            f"{f(od['balanced'])} | {f(od['turn_recall'])} ({od['turn_frames']}) | "
            f"{f(od['always_forward'])} | {f(im['accuracy'])} / {f(im['turn_recall'])} | "
            f"{f(pr['accuracy'])} / {f(pr['turn_recall'])} | "
            f"{f(tt['accuracy'])} / {f(tt['turn_recall'])} | {f(ce['accuracy'])} / "
            f"{f(ce['turn_recall'])} | {a['model_bytes']} B | {alone} |")
    lines += ["", f"Route selection among {len(r['selection']['routes'])} route models "
              f"({', '.join(r['selection']['routes'])}), tested on the second traversals of "
              f"{', '.join(r['selection']['tested'])}:", "",
              "| selection by | window (frames) | all windows | windows on one route only |",
              "|---|---|---|---|"]
    for how in ("image", "odometry"):
        for w in WINDOWS:
            s = r["selection"][how][str(w)]
            lines.append(f"| {how} | {w} | {f(s['accuracy'])} ({s['correct']} / "
                         f"{s['windows']}) | {f(s['exclusive_accuracy'])} "
                         f"({s['exclusive_correct']} / {s['exclusive_windows']}) |")
        fs = r["selection"][how]["from_start"]
        lines.append(f"| {how} | every frame, evidence from the start | "
                     f"{f(fs['accuracy'])} ({fs['correct']} / {fs['windows']}) | "
                     f"{f(fs['exclusive_accuracy'])} ({fs['exclusive_correct']} / "
                     f"{fs['exclusive_windows']}) |")
        whole = r["selection"][how]["whole"]
        lines.append(f"| {how} | whole traversal | {sum(k == v for k, v in whole.items())} / "
                     f"{len(whole)} | |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
