"""The network map: several route runs through one building merged into one graph.

Each route run (a ``sim --route`` or ``--route-model`` folder: ``frames.csv`` with the
follower's columns and ``trajectory.csv`` with the odometry) gives a path and the places
where the follower acted: junctions (an instruction used), corners and dead ends (its
own turns). The path is the heading-corrected odometry for corridor networks
(:func:`lowres_nav.mapping.odometry.correct_heading_axes`), so all runs that start at the
same place share one frame. Places of all runs closer than ``merge_m`` are one node;
consecutive nodes along a run are joined by an edge with its length (mean over the runs
that drove it), its compass direction at each end (the corrected heading snapped to the
first corridor's axis, 90 degree steps) and the landmarks (doors) of the run's map between
them. A node where a run used an instruction, or seen with three or more directions, is a
junction (``T``/``X``); the planner
gives an instruction at every junction it passes and none at corners.

File: JSON ``{"format": "lowres-nav-network", "version": 1, "nodes": [...], "edges": [...]}``.
"""

from __future__ import annotations

import csv
import json
import math
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..mapping.odometry import Path2D, correct_heading_axes
from ..sim.world import COMPASS, action_between

FORMAT = "lowres-nav-network"
_TURN_EVENTS = ("route_left_done", "route_right_done", "route_back_done")


def _compass(theta: float, axis: float) -> str:
    k = int(round((theta - axis) / (math.pi / 2))) % 4
    return ("east", "north", "west", "south")[k]


def run_places(run_dir: str | Path) -> dict[str, Any]:
    """Path and action places of one route run (frame indices into its path)."""
    d = Path(run_dir)
    try:
        with open(d / "frames.csv", newline="", encoding="utf-8") as fh:
            frames = list(csv.DictReader(fh))
        with open(d / "trajectory.csv", newline="", encoding="utf-8") as fh:
            traj = list(csv.DictReader(fh))
    except OSError as exc:
        raise InputError(f"{d}: not a run folder ({exc.strerror})") from None
    if not frames or "route_state" not in frames[0]:
        raise InputError(f"{d}: frames.csv has no route columns (run it with --route)")
    n = min(len(frames), len(traj))
    t = np.array([float(f["t"]) for f in frames[:n]])
    mode = np.array([f["mode"] for f in frames[:n]], dtype=object)
    raw = Path2D(*(np.array([float(r[k]) for r in traj[:n]]) for k in
                   ("odom_x", "odom_y", "odom_theta")))
    path = correct_heading_axes(t, mode, raw)
    places, junction = [], []
    prev_instr = frames[0]["instruction"]
    for i, f in enumerate(frames[:n]):
        if f["instruction"] != prev_instr:  # the follower used an instruction: a junction
            places.append(i)
            junction.append(True)
        elif f["event"] in _TURN_EVENTS and (not places or places[-1] < i - 120):
            places.append(i)  # its own turn at a corner or dead end
            junction.append(False)
        prev_instr = f["instruction"]
    return {"path": path, "places": places, "junction": junction, "mode": mode,
            "source": str(d)}


def build_network(run_dirs: list[str | Path], merge_m: float = 2.5) -> dict[str, Any]:
    runs = [run_places(d) for d in run_dirs]
    if not runs:
        raise InputError("map merge needs at least one run folder")
    first = runs[0]["path"]
    axis = float(np.median(first.theta[: min(len(first.theta), 60)]))
    nodes: list[dict[str, Any]] = []

    def node_at(x: float, y: float) -> int:
        for k, nd in enumerate(nodes):
            if math.hypot(nd["x"] - x, nd["y"] - y) <= merge_m:
                m = nd["seen"]
                nd["x"], nd["y"] = (nd["x"] * m + x) / (m + 1), (nd["y"] * m + y) / (m + 1)
                nd["seen"] += 1
                return k
        nodes.append({"id": len(nodes), "x": x, "y": y, "seen": 1, "directions": set(),
                      "junction": False})
        return len(nodes) - 1

    edges: dict[tuple[int, int], dict[str, Any]] = {}
    for run in runs:
        p = run["path"]
        s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(p.x), np.diff(p.y)))))
        idx = [0] + run["places"] + [len(p.x) - 1]
        ids = [node_at(float(p.x[i]), float(p.y[i])) for i in idx]
        for k, is_j in zip(ids[1:-1], run["junction"]):
            nodes[k]["junction"] |= is_j
        for (i0, a), (i1, b) in zip(zip(idx[:-1], ids[:-1]), zip(idx[1:], ids[1:])):
            if a == b or i1 - i0 < 2:
                continue
            # leave node a along the heading a little after it, arrive at b along the
            # heading a little before it
            j0 = min(i1, int(np.searchsorted(s, s[i0] + 1.0)))
            j1 = max(i0, int(np.searchsorted(s, s[i1] - 1.0)))
            out_dir = _compass(float(p.theta[j0]), axis)
            in_dir = _compass(float(p.theta[j1]), axis)
            nodes[a]["directions"].add(out_dir)
            nodes[b]["directions"].add(_opposite(in_dir))
            key = (a, b)
            e = edges.setdefault(key, {"from": a, "to": b, "leave": out_dir, "arrive": in_dir,
                                       "lengths": [], "runs": []})
            e["lengths"].append(float(s[i1] - s[i0]))
            e["runs"].append(run["source"])
    out_nodes = []
    for nd in nodes:
        dirs = sorted(nd["directions"], key=list(COMPASS).index)
        kind = "junction" if (len(dirs) >= 3 or nd["junction"]) else ("corner" if len(dirs) == 2 and
                                                  action_between(dirs[0], dirs[1]) != "back"
                                                  else "node")
        out_nodes.append({"id": nd["id"], "x": round(nd["x"], 3), "y": round(nd["y"], 3),
                          "kind": kind, "directions": dirs, "seen": nd["seen"]})
    out_edges = [{"from": e["from"], "to": e["to"], "leave": e["leave"], "arrive": e["arrive"],
                  "length_m": round(float(np.mean(e["lengths"])), 3), "runs": len(e["runs"])}
                 for e in edges.values()]
    return {"format": FORMAT, "version": 1, "axis_rad": round(axis, 5), "nodes": out_nodes,
            "edges": out_edges, "sources": [r["source"] for r in runs]}


def _opposite(d: str) -> str:
    return {"east": "west", "west": "east", "north": "south", "south": "north"}[d]


def load_network(path: str | Path) -> dict[str, Any]:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a network map ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"{path}: not a lowres-nav network map")
    return data


def plan(net: dict[str, Any], start: int, goal: int) -> dict[str, Any]:
    """Shortest route (by length) from node ``start`` to ``goal``: the node sequence and
    the instruction at each junction passed on the way (none at corners)."""
    nodes = {n["id"]: n for n in net["nodes"]}
    for k in (start, goal):
        if k not in nodes:
            raise InputError(f"map plan: no node {k} (nodes: {', '.join(map(str, nodes))})")
    adj: dict[int, list[dict[str, Any]]] = {}
    for e in net["edges"]:
        adj.setdefault(e["from"], []).append(e)
        adj.setdefault(e["to"], []).append({"from": e["to"], "to": e["from"],
                                            "leave": _opposite(e["arrive"]),
                                            "arrive": _opposite(e["leave"]),
                                            "length_m": e["length_m"]})
    best = {start: (0.0, None)}
    queue = deque([start])
    while queue:  # Bellman-Ford style relaxation on a small graph
        a = queue.popleft()
        for e in adj.get(a, []):
            d = best[a][0] + e["length_m"]
            if e["to"] not in best or d < best[e["to"]][0] - 1e-9:
                best[e["to"]] = (d, e)
                queue.append(e["to"])
    if goal not in best:
        raise InputError(f"map plan: node {goal} cannot be reached from node {start}")
    hops = []
    k = goal
    while best[k][1] is not None:
        hops.append(best[k][1])
        k = best[k][1]["from"]
    hops.reverse()
    instructions = []
    for inc, out in zip(hops[:-1], hops[1:]):
        if nodes[inc["to"]]["kind"] == "junction":
            instructions.append(action_between(inc["arrive"], out["leave"]))
    return {"nodes": [start] + [h["to"] for h in hops], "instructions": instructions,
            "length_m": round(best[goal][0], 3)}
