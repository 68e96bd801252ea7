"""The per-route classifier measurements (``python -m lowres_nav.network.learnbench
REC_DIR [--record] [--alone 1,2,3]``).

``REC_DIR`` holds, per route NAME (of :data:`lowres_nav.network.bench.ROUTES` and
:data:`ROUTES`), the teach run ``NAME-sS`` (instructed, seed S, recorded at 32x24, as
``lowres-nav sim --route ... --record --record-size 32x24`` writes it: the first of seeds
0, 1, ... ``--teach-tries`` whose run completed its route, :func:`teach_run`; a route
without one is left out, since its model would repeat a wrong route) and the second
traversals ``NAME-alone-sK``: driven by the route's model *alone* (no instruction list;
``sim --route-model NAME.model``: the model chooses at every junction and its stored
route end stops the drive), seed K, start moved 0.3 m left and turned 5 deg, no jitter,
recorded. For every route:

* the model, trained on the teach run's *odometry* labels (0.5 m, 15 deg), scored on
  each second traversal up to where it left the taught route (:func:`on_route_frames`;
  beyond, its frames are not the route's) against labels made by the same rule from its
  *true* poses: accuracy, balanced accuracy (mean per-class recall), turn recall and the
  accuracy of always answering ``forward`` on the same frames; also from the image
  alone and with a model trained on true-pose labels;
* the ceiling of any place -> action model: each frame given the teach label of the
  teach frame nearest in true pose;
* route selection among all the routes' models (:func:`selection`): at every frame from
  all frames since the start, and per window of N frames alone; over all frames, and
  over the frames that can be told apart at all (:func:`shared_along`: not where another
  route's teach run was at the same place, heading and path length);
* classifier-alone completion (:func:`alone_runs`): the taught branches, no more, the
  drive ended by the model's route end, nothing hit.

``--record`` first drives the teach runs that are missing (the next seed after each
incomplete one, up to ``--teach-tries``), ``--alone SEEDS`` the
second traversals that are missing (one at a time; each 2-5 minutes of one core).
``--turn-limit-off`` drives with ``corridor_max_turn_rad = 0`` (the earlier rounds').

Writes ``REC_DIR/learnbench.json`` and prints Markdown tables.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..navigator import TURNING
from .classifier import (SELECT_DEADBAND, SELECT_SURE, action_scores, faded_cumsum, label_actions,
                         route_evidence, route_progress, selection_trace, train)
from .data import load_sequence, teach_incomplete

WINDOWS = (1, 30, 150)
#: forgetting factors of the fading route evidence (time constants 100, 300, 1000 frames)
FORGET = (0.99, 0.9967, 0.999)
#: the bench's routes and two more on campus (4 junctions each)
ROUTES = {"campus-4": ("campus", "R,F,L,F"), "campus-5": ("campus", "L,L,L,F")}
SECONDS = 320.0
#: teach runs tried per route (seeds 0, 1, ...) before it is left out
TEACH_TRIES = 4


def _drive(name: str, out: Path, seed: int, *, offset: bool, record: bool,
           model_path: Path | None, turn_limit_off: bool) -> None:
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
    if model_path is not None:  # no instruction list: the model chooses, and its route's
        # end (stored in it) ends the drive
        kw = {"route": None, "route_model": load_model(model_path)}
    run_sim(_world(world, offset), out, seed=seed, seconds=SECONDS, plot=False,
            mapping=False, record=record, record_size=(32, 24), config=cfg, **kw)


def teach_run(rec: Path, name: str, drive: Callable[[Path, int], None] | None = None,
              tries: int = TEACH_TRIES) -> dict[str, Any]:
    """The teach run of route ``name``: the first of ``NAME-s0``, ``NAME-s1``, ... (seed
    0, 1, ...) that completed its route (:func:`..data.teach_incomplete`), at most
    ``tries`` seeds. A seed whose run folder is missing is driven by ``drive(folder,
    seed)`` when given, else the search stops there. Returns ``{"seed": the seed taught
    or None, "dir": its folder name or None, "tried": [{"seed", "completed", "why"}]}``
    (every seed looked at, in order)."""
    tried: list[dict[str, Any]] = []
    for seed in range(tries):
        d = rec / f"{name}-s{seed}"
        if not (d / "summary.json").is_file():
            if drive is None:
                break
            drive(d, seed)
            if not (d / "summary.json").is_file():
                tried.append({"seed": seed, "completed": False, "why": "no summary.json"})
                continue
        why = teach_incomplete(d)
        tried.append({"seed": seed, "completed": why is None, "why": why})
        if why is None:
            return {"seed": seed, "dir": d.name, "tried": tried}
    return {"seed": None, "dir": None, "tried": tried}


def _world_of(name: str) -> str:
    """The world of a route: only routes in the same world can share a corridor (other
    worlds' routes start at the same coordinates, in another building)."""
    from .bench import ROUTES as BENCH

    return {**BENCH, **ROUTES}[name][0]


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


def shared_along(truth: np.ndarray, other: np.ndarray, radius: float = 0.5,
                 max_dth: float = math.radians(30), path_m: float = 2.0) -> np.ndarray:
    """Per frame of a traversal (true poses from its start): was the ``other`` route's
    teach run (true poses from its start) at the same place (``radius``), heading
    (``max_dth``) *and* path length from the start (within ``path_m``)? There the two
    routes are the same route (e.g. the start corridor they share): nothing that reads
    the image at the path's place can tell them apart."""
    p, q = route_progress(truth, 0.0), route_progress(other, 0.0)
    out = np.zeros(len(truth), bool)
    for i, (x, y, th) in enumerate(truth):
        o = other[np.abs(q - p[i]) <= path_m]
        ok = np.hypot(o[:, 0] - x, o[:, 1] - y) <= radius
        if ok.any():
            dth = np.abs(np.remainder(o[ok, 2] - th + math.pi, 2 * math.pi) - math.pi)
            out[i] = bool((dth <= max_dth).any())
    return out


def _shared_weight(sh: np.ndarray, forget: float) -> np.ndarray:
    """(others, frames) -> per frame, the largest share of the evidence (weighted as
    :func:`route_evidence` weighs it) that lies on one other route's same path."""
    if not len(sh):
        return np.zeros(sh.shape[1] if sh.ndim == 2 else 0)
    num = faded_cumsum(sh, forget)
    den = faded_cumsum(np.ones((1, sh.shape[1])), forget)[0]
    return (num / den).max(axis=0)


def _tally(right: np.ndarray, amb: np.ndarray, sure: np.ndarray | None = None
           ) -> dict[str, int]:
    out = {"windows": len(right), "correct": int(right.sum()),
           "exclusive_windows": int((~amb).sum()), "exclusive_correct": int(right[~amb].sum())}
    if sure is not None:
        out.update({"sure": int(sure.sum()), "sure_correct": int(right[sure].sum()),
                    "exclusive_sure": int((sure & ~amb).sum())})
    return out


def _rates(t: dict[str, int]) -> dict[str, Any]:
    out: dict[str, Any] = dict(t)
    out["accuracy"] = t["correct"] / max(1, t["windows"])
    out["exclusive_accuracy"] = t["exclusive_correct"] / max(1, t["exclusive_windows"])
    if "sure" in t:
        out["sure_precision"] = t["sure_correct"] / max(1, t["sure"])
        out["sure_coverage"] = t["exclusive_sure"] / max(1, t["exclusive_windows"])
    return out


def _add(acc: dict[str, int], t: dict[str, int]) -> None:
    for k, v in t.items():
        acc[k] = acc.get(k, 0) + v


def selection(models: dict[str, Any], seconds: dict[str, list[Any]],
              shared: dict[str, list[np.ndarray]], odometry: bool,
              sure_margin: float = SELECT_SURE,
              deadband: float = SELECT_DEADBAND) -> dict[str, Any]:
    """Route selection over the traversals ``seconds[name]`` (of route ``name``) among
    all ``models``. ``odometry``: each frame costs :meth:`RouteModel.route_costs` (the
    image at the frame's path and heading along the route); else the image alone (its
    nearest prototype anywhere on the route). ``shared[name][k]`` (other routes, frames):
    :func:`shared_along` for traversal k. What is selected, and counted:

    * ``from_start``: at every frame, the model with the least cost summed over all
      frames since the start (:func:`selection_trace`, forgetting 1); counted over all
      frames, and over the *distinguishable* frames: those where the path so far is not,
      all of it, another route's too; ``sure``: the frames where the margin over the
      runner-up is at least ``sure_margin``, their precision and the share of the
      distinguishable frames they cover; ``became_sure``: per traversal, the frames from
      where it became distinguishable to where it became sure for good;
    * ``forget_F``: the same with evidence that fades (:func:`route_evidence`, factor F);
      a frame counts as indistinguishable when half or more of its weighted evidence is
      on one other route's same path;
    * per window of N frames alone (N = 1: the reference's per-frame style): counted
      over all windows and over the windows not half or more on one other route;
    * ``whole``: one choice per traversal (what ``lowres-nav route select`` prints)."""
    names = list(models)
    res: dict[str, Any] = {"sure_margin": sure_margin, "deadband": deadband}
    costs = {}
    for n, runs in seconds.items():
        costs[n] = [np.stack([models[m].route_costs(r.frames, r.odom) if odometry else
                              models[m].frame_distances(r.frames) for m in names])
                    for r in runs]
    for w in WINDOWS:
        tot: dict[str, int] = {}
        for n, runs in costs.items():
            for d, sh in zip(runs, shared[n]):
                if d.shape[1] < w:
                    continue
                # a window alone: the plain sum (no dead band: over a few frames the
                # small differences are most of the evidence)
                c = np.pad(route_evidence(d, 1.0, 0.0), ((0, 0), (1, 0)))
                right = np.array(names)[np.argmin(c[:, w:] - c[:, :-w], axis=0)] == n
                if len(sh):
                    cs = np.cumsum(np.pad(sh.astype(float), ((0, 0), (1, 0))), axis=1)
                    amb = ((cs[:, w:] - cs[:, :-w]) / w >= 0.5).any(axis=0)
                else:
                    amb = np.zeros(len(right), bool)
                _add(tot, _tally(right, amb))
        res[str(w)] = _rates(tot)
    for forget in FORGET:
        tot = {}
        for n, runs in costs.items():
            for d, sh in zip(runs, shared[n]):
                tr = selection_trace(d, forget, sure_margin, deadband)
                right = np.array(names)[tr.chosen] == n
                _add(tot, _tally(right, _shared_weight(sh, forget) >= 0.5, tr.sure))
        res[f"forget_{forget:g}"] = _rates(tot)
    tot = {}
    for n, runs in costs.items():  # the plain sum of costs (no dead band): the old rule
        for d, sh in zip(runs, shared[n]):
            tr = selection_trace(d, 1.0, sure_margin, 0.0)
            prefix = (np.logical_and.accumulate(sh, axis=1).any(axis=0) if len(sh)
                      else np.zeros(d.shape[1], bool))
            _add(tot, _tally(np.array(names)[tr.chosen] == n, prefix, tr.sure))
    res["from_start_plain"] = _rates(tot)
    tot = {}
    per: dict[str, Any] = {}
    whole: dict[str, list[str]] = {}
    became: list[dict[str, Any]] = []
    for n, runs in costs.items():
        p = per[n] = {"frames": 0, "correct": 0, "own_frames": 0, "own_correct": 0}
        for k, (d, sh) in enumerate(zip(runs, shared[n])):
            tr = selection_trace(d, 1.0, sure_margin, deadband)
            right = np.array(names)[tr.chosen] == n
            prefix = (np.logical_and.accumulate(sh, axis=1).any(axis=0) if len(sh)
                      else np.zeros(len(right), bool))
            own = ~prefix
            t = _tally(right, prefix, tr.sure)
            _add(tot, t)
            p["frames"] += t["windows"]
            p["correct"] += t["correct"]
            p["own_frames"] += t["exclusive_windows"]
            p["own_correct"] += t["exclusive_correct"]
            whole.setdefault(n, []).append(names[int(tr.chosen[-1])])
            apart = int(np.argmax(own)) if own.any() else None
            path = route_progress(seconds[n][k].odom, 0.0)
            row: dict[str, Any] = {"route": n, "run": k, "frames": len(right),
                                   "apart_frame": apart, "sure_frame": tr.sure_from,
                                   "sure_right": (None if tr.sure_from is None else
                                                  bool(right[-1]))}
            if apart is not None and tr.sure_from is not None:
                row["delay_frames"] = tr.sure_from - apart
                row["delay_m"] = round(float(path[tr.sure_from] - path[apart]), 2)
            became.append(row)
    res["from_start"] = {**_rates(tot), "per_route": per}
    res["became_sure"] = became
    res["whole"] = whole
    return res


def alone_runs(rec: Path, name: str, taught: list[str],
               teach_end: tuple[float, float] | None = None) -> list[dict[str, Any]]:
    """Classifier-alone runs ``NAME-alone-s*`` of a route: completed when the branches
    taken (truth) are the taught ones, no more, no fewer, the drive ended by the model
    (the taught route's end, ``stop_reason`` "route done") and nothing was hit.
    ``teach_end``: the teach run's last true position; each run's distance from it."""
    out = []
    for d in sorted(rec.glob(f"{name}-alone-s*")):
        try:
            s = json.loads((d / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        taken = s.get("route", {}).get("taken", [])
        hits = s.get("collisions", 0)
        row = {"run": d.name, "taken": taken, "collisions": hits,
               "stop_reason": s.get("stop_reason", ""),
               "completed": taken == list(taught) and hits == 0 and
               s.get("stop_reason") == "route done"}
        if teach_end is not None and s.get("final_pose"):
            x, y = s["final_pose"][:2]
            row["end_error_m"] = round(math.hypot(x - teach_end[0], y - teach_end[1]), 2)
        out.append(row)
    return out


def model_at(model, frames: np.ndarray, odom: np.ndarray, at: list[int]) -> list[str]:
    """The model's ``junction_action`` at frames ``at`` (indices), replayed on the run's
    recorded frames and odometry: what it would have said had the follower asked there
    (e.g. the centre of a junction the follower drove through without a decision)."""
    want = set(int(i) for i in at)
    last = max(want, default=-1)
    got: dict[int, str] = {}
    model.reset()
    for i, (f, o) in enumerate(zip(frames[:last + 1], odom[:last + 1])):
        model.predict(f, o)
        if i in want:
            got[i] = model.junction_action()
    model.reset()
    return [got.get(int(i), "") for i in at]


def on_route_frames(route: dict[str, Any], taught: list[str],
                    frames: int) -> tuple[int, int]:
    """(frames, junctions): how many of a traversal's first frames were on the taught
    route, up to the entry into the first junction square where it took another branch
    than the teach run (or any junction past the taught ones; all frames when none), and
    how many taught junctions it had passed by then. ``route``: the summary's route
    table (``passages``: the true path's junction visits)."""
    done = [p for p in route.get("passages", []) if p.get("action") is not None]
    for k, p in enumerate(done):
        if k >= len(taught) or p["action"] != taught[k]:
            return int(p["frame_in"]), k
    return frames, len(done)


#: follower events that decide a junction (``_take``), and those that read a stop as none
DECISIONS = ("turned", "passed", "peeked", "end")
NOT_A_JUNCTION = ("corner", "dead end")


def navigator_turns(run: Path, min_frames: int = 4) -> list[int]:
    """Frames (indices into the run's frames.csv) where the navigator began a turn of
    its own while the follower was following (mode ``turning``, route state
    ``follow``, for at least ``min_frames`` frames): its turning search after a wall
    stop, which the follower does not steer. [] without frames.csv."""
    import csv

    try:
        with open(run / "frames.csv", newline="", encoding="utf-8") as fh:
            own = [r["mode"] == TURNING and r["route_state"] == "follow"
                   for r in csv.DictReader(fh)]
    except (OSError, KeyError):
        return []
    starts, k = [], 0
    while k < len(own):
        if not own[k]:
            k += 1
            continue
        j = k
        while j < len(own) and own[j]:
            j += 1
        if j - k >= min_frames:
            starts.append(k)
        k = j
    return starts


def failure_cause(taught: list[str], route: dict[str, Any], answers: list[dict[str, Any]],
                  frame_of: Callable[[float], int], collision: dict[str, Any] | None,
                  stop_reason: str, lead_frames: int = 30,
                  own_turns: Sequence[int] = ()) -> dict[str, Any] | None:
    """Why a classifier-alone run did not complete its taught route, or None if nothing
    is wrong with its branches, ending or collisions.

    At the first true junction visit (``route["passages"]``) whose branch is not the
    taught one, the follower's decisions there (``answers``: :func:`model_answers`, at
    frames ``frame_of(s_m)`` from ``lead_frames`` before the visit to its end) tell:

    * ``follower: no decision`` -- it drove through without deciding (missed the junction);
    * ``follower: not a junction`` -- it read the junction as a corner or a dead end;
    * ``follower: other branch`` -- the model's answer was the taught branch, the robot took
      another (the turn or the centring went wrong);
    * ``navigator: own turn`` -- the model's answer and the follower's decision were the
      taught branch, and the navigator turned on its own (``own_turns``: the frames where
      such turns began, :func:`navigator_turns`) after the decision, within the visit
      (a wall stop in the branch, its turning search chose another way);
    * ``model`` -- the model's answer was not the taught branch.

    A run whose branches were all the taught ones: ``collision`` (where), ``past the end``
    (a junction beyond the taught ones: the model's route end came too late), ``stopped
    early`` (fewer: too soon, or the time ran out; ``stop_reason``)."""
    done = [p for p in route.get("passages", []) if p.get("action") is not None]
    for k, p in enumerate(done):
        if k >= len(taught):
            return {"cause": "past the end", "junction": p["junction"], "index": k,
                    "took": p["action"]}
        if p["action"] == taught[k]:
            continue
        hi = math.inf if p["frame_out"] is None else p["frame_out"]
        there = [a for a in answers if p["frame_in"] - lead_frames <= frame_of(a["s_m"]) <= hi]
        row = {"junction": p["junction"], "kind": p.get("kind"), "index": k,
               "taught": taught[k], "took": p["action"]}
        decided = [a for a in there if a["junction"] in DECISIONS]
        if decided:
            a = decided[0]
            row.update(follower=a["action"], model=a["model"], decision=a["junction"])
            row["cause"] = ("follower: other branch" if a["model"] == taught[k] else "model")
            own = [f for f in own_turns if frame_of(a["s_m"]) <= f <= hi]
            if a["model"] == taught[k] and a["action"] == taught[k] and own:
                row.update(cause="navigator: own turn", turn_frame=own[0])
        elif any(a["junction"] in NOT_A_JUNCTION for a in there):
            a = next(a for a in there if a["junction"] in NOT_A_JUNCTION)
            row.update(follower=a["action"], model=a["model"], decision=a["junction"],
                       cause="follower: not a junction")
        else:
            row["cause"] = "follower: no decision"
        return row
    if collision:
        return {"cause": "collision", "at": [collision.get("x"), collision.get("y")],
                "t": collision.get("t")}
    if len(done) < len(taught):
        return {"cause": "stopped early", "junctions": len(done), "stop_reason": stop_reason}
    return None


def model_answers(model, frames: np.ndarray, odom: np.ndarray,
                  events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """What the model's ``junction_action`` says at each of the follower's junction
    decisions (``events`` with ``s_m``, the odometry path length), the model replayed on
    the run's recorded frames and odometry up to there (the recorded 32x24 frames, not
    the navigator's own downsampling: a diagnosis, close to what the follower was told).
    After each turn into a side the model's place is re-anchored to the taught turn's,
    as the follower does (:meth:`RouteModel.anchor_turn`)."""
    path = route_progress(np.asarray(odom, dtype=float), 0.0)
    todo = [e for e in events if "junction" in e]
    out, k = [], 0
    model.reset()
    for i, (f, o) in enumerate(zip(frames, odom)):
        model.predict(f, o)
        while k < len(todo) and path[i] >= todo[k]["s_m"]:
            e = todo[k]
            out.append({"s_m": e["s_m"], "junction": e["junction"], "action": e["action"],
                        "sides": e.get("sides"), "model": model.junction_action()})
            if e["action"] in ("left", "right") and hasattr(model, "anchor_turn"):
                model.anchor_turn(e["action"])
            k += 1
    model.reset()
    return out


def approach_frames(labels: list[str], truth: np.ndarray, passages: list[dict] | None = None,
                    max_turn_deg: float = 15.0) -> np.ndarray:
    """Per frame: is it on the approach to a turn? Labelled ``left`` or ``right`` (from
    0.5 m before the turn) while the true heading is still within ``max_turn_deg`` of
    the heading at the first frame of its label run (not yet turning): the frames where
    a model driving alone must say the turn before the robot is at the junction.
    ``passages`` (the summary's junction visits, :func:`..score.junction_passages`): only
    label runs that end inside a junction visit that took that turn (not the swings of
    the navigator's centring, which the rule labels too)."""
    n = len(labels)
    out = np.zeros(n, bool)
    lim = math.radians(max_turn_deg)
    i = 0
    while i < n:
        lab = labels[i]
        if lab not in ("left", "right"):
            i += 1
            continue
        k = i
        while k < n and labels[k] == lab:
            k += 1
        if passages is not None and not any(
                p.get("action") == lab and p["frame_in"] <= k - 1 and
                (p["frame_out"] is None or k - 1 <= p["frame_out"]) for p in passages):
            i = k
            continue
        for q in range(i, k):
            d = abs(math.remainder(float(truth[q, 2] - truth[i, 2]), 2 * math.pi))
            out[q] = d <= lim
        i = k
    return out


def turn_scores(pred: list[str], labels: list[str], approach: np.ndarray) -> dict[str, Any]:
    """Per turn class: recall on the approach frames (:func:`approach_frames`), recall
    over all its frames, and precision (of the frames the model called it, the share
    labelled it) over all labelled frames."""
    out: dict[str, Any] = {}
    p, lab, ap = np.array(pred), np.array(labels), np.asarray(approach, bool)
    scored = lab != ""
    for c in ("left", "right"):
        on = (lab == c) & ap
        said = (p == c) & scored
        out[c] = {"approach_frames": int(on.sum()),
                  "approach_recall": float((p[on] == c).mean()) if on.any() else math.nan,
                  "recall": float((p[lab == c] == c).mean()) if (lab == c).any() else math.nan,
                  "called": int(said.sum()),
                  "precision": float((lab[said] == c).mean()) if said.any() else math.nan}
    both = ap & np.isin(lab, ("left", "right"))
    out["approach_frames"] = int(both.sum())
    out["approach_recall"] = float((p[both] == lab[both]).mean()) if both.any() else math.nan
    said = np.isin(p, ("left", "right")) & scored
    out["precision"] = float((p[said] == lab[said]).mean()) if said.any() else math.nan
    return out


def _predict(model, runs: list[Any], **how) -> list[str]:
    """Predicted actions pooled over several traversals (each from its start)."""
    pred: list[str] = []
    for r in runs:
        kw = dict(how)
        if kw.pop("odometry", False):
            kw["odom"] = r.odom
        pred += model.predict_many(r.frames, **kw)
    return pred


def _scores(model, runs: list[Any], labels: list[list[str]], **how) -> dict[str, Any]:
    """Action scores pooled over several traversals (each from its start)."""
    return action_scores(_predict(model, runs, **how), [lab for ls in labels for lab in ls])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rec", metavar="REC_DIR")
    ap.add_argument("--routes", default="campus-1,campus-2,campus-3,campus-4,campus-5,"
                    "wards-1,wards-2,clinic-1,clinic-2")
    ap.add_argument("--record", action="store_true",
                    help="first drive and record the teach runs that are missing (seed 0)")
    ap.add_argument("--alone", default="", metavar="S,S",
                    help="drive and record each route by its model alone with these seeds "
                         "(start 0.3 m aside, turned 5 deg), those missing")
    ap.add_argument("--teach-tries", type=int, default=TEACH_TRIES, metavar="N",
                    help="teach seeds 0..N-1 tried per route until one completes its route "
                         f"(default {TEACH_TRIES}); a route without one is left out")
    ap.add_argument("--turn-limit-off", action="store_true",
                    help="drive with corridor_max_turn_rad = 0 (the earlier rounds)")
    args = ap.parse_args(argv)
    rec = Path(args.rec)
    routes = [n for n in args.routes.split(",") if n]
    if args.teach_tries < 1:
        ap.error("--teach-tries must be >= 1")
    taught_by: dict[str, dict[str, Any]] = {}
    for n in routes:  # a model must be taught by a run that did its route
        drive = ((lambda d, seed, n=n: _drive(n, d, seed, offset=False, record=True,
                                              model_path=None,
                                              turn_limit_off=args.turn_limit_off))
                 if args.record else None)
        taught_by[n] = teach_run(rec, n, drive, args.teach_tries)
        t = taught_by[n]
        seeds = ", ".join(f"s{x['seed']} " + ("completed" if x["completed"] else "incomplete")
                          for x in t["tried"]) or "none recorded"
        print(f"{n}: teach seeds tried: {seeds}" + (
            f"; taught by {t['dir']}" if t["dir"] else "; left out (no complete teach run)"))
    names = [n for n in routes if taught_by[n]["dir"]]
    models, teach = {}, {}
    for n in names:
        teach[n] = load_sequence(rec / taught_by[n]["dir"])
        models[n] = train(teach[n].frames, _labels(teach[n].odom), teach[n].odom)
        models[n].save(rec / f"{n}.model")
    for seed in [int(v) for v in args.alone.split(",") if v.strip()]:
        for n in names:
            if not (rec / f"{n}-alone-s{seed}" / "summary.json").is_file():
                _drive(n, rec / f"{n}-alone-s{seed}", seed, offset=True, record=True,
                       model_path=rec / f"{n}.model", turn_limit_off=args.turn_limit_off)
    rows: dict[str, Any] = {}
    scored: dict[str, list[Any]] = {}
    for n in names:
        summ = json.loads((rec / taught_by[n]["dir"] / "summary.json").read_text(
            encoding="utf-8"))
        taught = summ["route"]["taken"]
        alone = alone_runs(rec, n, taught, tuple(summ["final_pose"][:2]))
        # scored: each recorded second traversal up to where it left the taught route
        on, cuts, on_passages = [], {}, []
        for a in alone:
            if not (rec / a["run"] / "sequence").is_dir():
                continue
            seq = load_sequence(rec / a["run"])
            route = json.loads((rec / a["run"] / "summary.json").read_text(
                encoding="utf-8"))["route"]
            cut, junctions = on_route_frames(route, taught, len(seq.frames))
            cuts[a["run"]] = cut
            if not a["completed"]:  # the model's answers at the follower's decisions
                a["model_answers"] = model_answers(models[n], seq.frames, seq.odom,
                                                   route.get("follower_events", []))
                path = route_progress(seq.odom, 0.0)
                s_run = json.loads((rec / a["run"] / "summary.json").read_text(
                    encoding="utf-8"))
                a["failure"] = failure_cause(
                    taught, route, a["model_answers"],
                    lambda s_m, path=path: int(np.searchsorted(path, s_m)),
                    s_run.get("collision"), a["stop_reason"],
                    own_turns=navigator_turns(rec / a["run"]))
                fl = a["failure"]
                if fl and fl["cause"] == "follower: no decision":  # would the model have?
                    p = [q for q in route["passages"] if q.get("action")][fl["index"]]
                    mid = (p["frame_in"] + (p["frame_out"] or len(seq.frames) - 1)) // 2
                    fl["model"] = model_at(models[n], seq.frames, seq.odom, [mid])[0]
            if junctions >= 1:  # scored once it passed a taught junction on route
                on.append(replace(seq, frames=seq.frames[:cut], odom=seq.odom[:cut],
                                  truth=seq.truth[:cut]))
                on_passages.append(route.get("passages", []))
        m, t = models[n], teach[n]
        mt = train(t.frames, _labels(t.truth), t.truth)
        labels = [_labels(r.truth) for r in on]
        odo_labels = _labels(t.odom)
        rows[n] = {"teach": taught_by[n]["dir"], "teach_tried": taught_by[n]["tried"],
                   "model_bytes": len(m.to_bytes()),
                   "prototypes": len(m.prototypes), "route_end_m": round(m.end_m, 2),
                   "teach_taken": taught, "teach_completed": summ["route"]["completed"],
                   "alone": alone, "on_route_frames": cuts}
        if on:
            flat = [lab for ls in labels for lab in ls]
            ap = np.concatenate([approach_frames(ls, r.truth, ps) for ls, r, ps in
                                 zip(labels, on, on_passages)])
            alt = train(t.frames, odo_labels, t.odom, turn_weight=4.0)  # tried, not kept
            pp = _predict(alt, on, odometry=True)
            rows[n]["turn_weight_4"] = {"accuracy": action_scores(pp, flat)["accuracy"],
                                        "turns": turn_scores(pp, flat, ap)}
            rows[n].update({
                "odometry": _scores(m, on, labels, odometry=True),
                "image": _scores(m, on, labels, prior=False),
                "prior": _scores(m, on, labels, prior=True),
                "truth_trained": _scores(mt, on, labels, odometry=True),
                "turns": turn_scores(_predict(m, on, odometry=True), flat, ap),
                "ceiling": action_scores(
                    [a for r in on for a in ceiling(t.truth, odo_labels, r.truth)],
                    [lab for ls in labels for lab in ls])})
        scored[n] = on
    tested = {n: runs for n, runs in scored.items() if runs}
    sel = _select_among(models, names, tested, teach) if len(names) >= 2 else None
    for n in tested if sel else ():
        p = sel["odometry"]["from_start"]["per_route"][n]
        rows[n]["selection"] = p["own_correct"] / max(1, p["own_frames"])
        rows[n]["selection_frames"] = p["own_frames"]
        rows[n]["selection_all"] = p["correct"] / max(1, p["frames"])
    result = {"routes": rows, "selection": sel,
              "left_out": {n: taught_by[n]["tried"] for n in routes if n not in names}}
    (rec / "learnbench.json").write_text(json.dumps(result, indent=1), encoding="utf-8")
    print(format_md(result))
    return 0


def _select_among(models: dict[str, Any], names: list[str], tested: dict[str, list[Any]],
                  teach: dict[str, Any]) -> dict[str, Any]:
    """Route selection among the models of ``names`` (two or more) on the tested second
    traversals; frames on a corridor another route of the same world shares are marked so
    the 'distinguishable' scores leave them out."""
    shared = {n: [np.stack([shared_along(r.truth, teach[o].truth) if _world_of(o) ==
                            _world_of(n) else np.zeros(len(r.truth), bool)
                            for o in names if o != n])
                  for r in runs] for n, runs in tested.items()}
    return {"routes": names, "tested": list(tested),
            "image": selection(models, tested, shared, False),
            "odometry": selection(models, tested, shared, True)}


def _short(taken: list[str]) -> str:
    return ",".join(x[0].upper() for x in taken) or "-"


def format_md(r: dict[str, Any]) -> str:
    f = "{:.3f}".format
    lines = ["| route | taught | accuracy | balanced | turn recall (frames) | always forward | "
             "image alone: acc / turn | truth-label model: acc / turn | ceiling: acc / turn | "
             "selection | model | classifier alone (taken per run) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, a in r["routes"].items():
        al = a["alone"]
        alone = (f"{sum(x['completed'] for x in al)} / {len(al)} (" + "; ".join(
            _short(x["taken"]) + (" hit" if x["collisions"] else "") for x in al) + ")"
            if al else "-")
        if "odometry" in a:
            od, im, tt, ce = a["odometry"], a["image"], a["truth_trained"], a["ceiling"]
            sel = f(a["selection"]) if a.get("selection_frames") else "-"
            acc = (f"{f(od['accuracy'])} | {f(od['balanced'])} | {f(od['turn_recall'])} "
                   f"({od['turn_frames']}) | {f(od['always_forward'])} | "
                   f"{f(im['accuracy'])} / {f(im['turn_recall'])} | "
                   f"{f(tt['accuracy'])} / {f(tt['turn_recall'])} | "
                   f"{f(ce['accuracy'])} / {f(ce['turn_recall'])} | {sel}")
        else:
            acc = "no run past its first junction on route | | | | | | | -"
        lines.append(f"| {n} | {_short(a['teach_taken'])} | {acc} | {a['model_bytes']} B | "
                     f"{alone} |")
    fails = [(x["run"], x["failure"]) for a in r["routes"].values() for x in a["alone"]
             if not x["completed"] and x.get("failure")]
    if fails:
        lines += ["", "Classifier-alone runs not completed, the first cause "
                  "(:func:`failure_cause`):", "", "| run | cause | where | detail |",
                  "|---|---|---|---|"]
        for run, fl in fails:
            where = (f"{fl['junction']} ({fl.get('kind') or ''}, junction {fl['index'] + 1})"
                     if "junction" in fl else
                     f"x {fl['at'][0]}, y {fl['at'][1]}, t {fl['t']} s" if "at" in fl else "")
            detail = ", ".join(f"{k} {fl[k]}" for k in ("taught", "took", "model", "follower",
                                                        "decision", "turn_frame",
                                                        "stop_reason")
                               if fl.get(k) is not None)
            lines.append(f"| {run} | {fl['cause']} | {where} | {detail} |")
    left = r.get("left_out") or {}
    if left:
        lines += ["", "Left out (no teach run completed its route): " + "; ".join(
            f"{n} (seeds {', '.join(str(x['seed']) for x in t)})" for n, t in left.items())]
    teach = {n: a.get("teach_tried", []) for n, a in r["routes"].items()}
    if any(len(t) > 1 for t in teach.values()):
        lines += ["", "Teach runs re-taught with the next seed: " + "; ".join(
            f"{n}: seeds {', '.join(str(x['seed']) for x in t)} -> {r['routes'][n]['teach']}"
            for n, t in teach.items() if len(t) > 1)]
    lines += ["", "Junction turns on their approach (labelled a turn that the robot took at "
              "a junction, not yet turning: the 0.5 m before it; approach frames / frames "
              "called so) and the turn calls' precision over all scored frames:", "",
              "| route | approach frames | approach recall | left: approach / all recall, "
              "precision | right: approach / all recall, precision | turn precision | "
              "turn weight 4 (tried): accuracy, approach recall, turn precision |",
              "|---|---|---|---|---|---|---|"]
    for n, a in r["routes"].items():
        if "turns" not in a:
            continue
        t = a["turns"]
        cells = []
        for c in ("left", "right"):
            x = t[c]
            cells.append(f"{f(x['approach_recall'])} / {f(x['recall'])}, "
                         f"{f(x['precision'])} ({x['approach_frames']} / {x['called']})"
                         if x["approach_frames"] or x["called"] else "-")
        b2 = a.get("turn_weight_4")
        before = (f"{f(b2['accuracy'])}, {f(b2['turns']['approach_recall'])}, "
                  f"{f(b2['turns']['precision'])}" if b2 else "-")
        lines.append(f"| {n} | {t['approach_frames']} | {f(t['approach_recall'])} | "
                     f"{cells[0]} | {cells[1]} | {f(t['precision'])} | {before} |")
    sel = r["selection"]
    if sel is None:
        return "\n".join(lines + ["", "Route selection: needs at least two route models."]) + "\n"
    lines += ["", f"Route selection among {len(sel['routes'])} route models "
              f"({', '.join(sel['routes'])}), tested on the on-route second traversals of "
              f"{', '.join(sel['tested'])}:", "",
              "| selection by | unit | all | distinguishable |", "|---|---|---|---|"]
    for how in ("odometry", "image"):
        fs = sel[how]["from_start"]
        lines.append(f"| {how} | every frame, from all frames since the start | "
                     f"{f(fs['accuracy'])} ({fs['correct']} / {fs['windows']}) | "
                     f"{f(fs['exclusive_accuracy'])} ({fs['exclusive_correct']} / "
                     f"{fs['exclusive_windows']}) |")
        lines.append(f"| {how} | ... and sure (margin >= {sel[how]['sure_margin']:g}) | "
                     f"precision {f(fs['sure_precision'])} ({fs['sure_correct']} / "
                     f"{fs['sure']}) | covers {f(fs['sure_coverage'])} |")
        p_ = sel[how]["from_start_plain"]
        lines.append(f"| {how} | ... the plain sum (no dead band) | "
                     f"{f(p_['accuracy'])}; sure: precision {f(p_['sure_precision'])} "
                     f"({p_['sure_correct']} / {p_['sure']}) | {f(p_['exclusive_accuracy'])}; "
                     f"sure covers {f(p_['sure_coverage'])} |")
        for key in [k for k in sel[how] if k.startswith("forget_")]:
            s_ = sel[how][key]
            lines.append(f"| {how} | fading evidence, factor {key[7:]} | "
                         f"{f(s_['accuracy'])} ({s_['correct']} / {s_['windows']}) | "
                         f"{f(s_['exclusive_accuracy'])} ({s_['exclusive_correct']} / "
                         f"{s_['exclusive_windows']}); sure: precision "
                         f"{f(s_['sure_precision'])}, covers {f(s_['sure_coverage'])} |")
        for w in WINDOWS:
            s_ = sel[how][str(w)]
            lines.append(f"| {how} | window of {w} frames alone | {f(s_['accuracy'])} "
                         f"({s_['correct']} / {s_['windows']}) | "
                         f"{f(s_['exclusive_accuracy'])} ({s_['exclusive_correct']} / "
                         f"{s_['exclusive_windows']}) |")
        whole = sel[how]["whole"]
        lines.append(f"| {how} | whole traversal | "
                     f"{sum(v == k for k, vs in whole.items() for v in vs)} / "
                     f"{sum(len(vs) for vs in whole.values())} | |")
        b = sel[how]["became_sure"]
        delays = [x["delay_m"] for x in b if "delay_m" in x]
        lines.append(f"| {how} | sure for good from the start's evidence | "
                     f"{sum(x['sure_frame'] is not None for x in b)} / {len(b)} traversals, "
                     f"{sum(x['sure_right'] is False for x in b)} wrong | "
                     + (f"{np.median(delays):.2f} m median after apart (max "
                        f"{max(delays):.2f})" if delays else "-") + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
