"""The network map: runs through one building merged into one graph, and route planning.

**What a run gives.** Any run folder of ``sim``, ``run`` or ``replay`` (``frames.csv`` and
odometry: ``trajectory.csv`` or ``odometry.csv``) gives a path, the heading-corrected
odometry for corridor networks (:func:`lowres_nav.mapping.odometry.correct_heading_axes`,
its first axis seen in the run's recorded frames when it has them:
:func:`lowres_nav.mapping.view_heading.corrected_run_path`), and *places* along it:

* every **turn**: an episode of the navigator's ``turning`` mode (the reactive navigator's
  turn at a corridor end, the route follower's turn at a junction or a dead end) whose
  corrected heading change is a multiple of 90 degrees other than zero; a half turn is a
  turn *back* (a dead end);
* in a route run (``frames.csv`` with the follower's ``instruction`` column), every frame
  where the follower used an instruction: a T or X junction, also when it went straight on
  (no turn).

A turn and a used instruction less than ``same_place_m`` of path apart are one place.
The run's first and last frames are places too.

**Merging.** Places of all runs closer than ``merge_m`` (in the corrected odometry frame:
runs that start from the same pose, as every ``sim`` run of a world does, share it) are one
node, at the mean position. Then every other pass of a run within ``merge_m`` of a node (a
run driving straight through a place where another run, or itself at another time, turned,
used an instruction, started or stopped) is a visit of that node too. Consecutive visits
along a run are joined by a corridor *edge*: its length is the mean corrected path length over the runs that drove it, its
compass direction at each end comes from the corrected heading 1 m after leaving / before
arriving, snapped to the map's axes (``east`` = the first run's first corridor), and its
landmarks are the run's door detections
(:func:`lowres_nav.mapping.landmarks.landmarks_from_frames`) between the two places, as
side and distance from the edge's ``from`` node (detections of several runs within
``landmark_merge_m`` on the same side are one landmark, ``seen`` counting them).

**Node kinds** (from the directions in which edges leave a node): ``junction`` with three
or more directions, or where a route run used an instruction; ``corner`` with two at right
angles; ``end`` with one (a dead end, or a run's start or end facing one way); ``node``
otherwise (two opposite directions: a run started or stopped mid-corridor). Each node has a
``name``: ``J0, J1, ...`` for junctions, ``C..`` corners, ``E..`` ends, ``N..`` others.

A junction that every run drove straight through, none with a route instruction, leaves
no trace (no run turned or used an instruction there): it is not in the map.

**Planning** (:func:`plan`): the shortest path by length between two nodes; at every
junction passed the instruction is the turn from the arriving to the leaving direction
(``forward``, ``left``, ``right``); corners give none (the follower turns there by itself).

File: JSON ``{"format": "lowres-nav-network", "version": 2, "axis_rad", "nodes": [{"id",
"name", "kind", "x", "y", "directions", "seen"}], "edges": [{"from", "to", "leave",
"arrive", "length_m", "traversals", "landmarks": [{"side", "at_m", "seen"}]}], "sources"}``.
"""

from __future__ import annotations

import heapq
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..mapping.evaluate import _read_frames
from ..mapping.landmarks import landmarks_from_frames
from ..mapping.odometry import CORRECTED_MODES, Path2D, load_run_odometry, true_runs
from ..mapping.view_heading import corrected_run_path
from ..sim.world import COMPASS, action_between

FORMAT = "lowres-nav-network"
VERSION = 2
DIRECTIONS = ("east", "north", "west", "south")
_QUARTER = math.pi / 2


def _compass(theta: float, axis: float) -> str:
    return DIRECTIONS[int(round((theta - axis) / _QUARTER)) % 4]


def _opposite(d: str) -> str:
    return DIRECTIONS[(DIRECTIONS.index(d) + 2) % 4]


@dataclass
class RunPlaces:
    """One run: its corrected path, path length per frame, and its places.

    ``places``: frame indices (increasing); ``used``: per place, True where a route run
    used an instruction there; ``landmarks``: (frame index, side) of its door detections.
    """

    source: str
    path: Path2D
    s: np.ndarray
    places: list[int] = field(default_factory=list)
    used: list[bool] = field(default_factory=list)
    landmarks: list[tuple[int, str]] = field(default_factory=list)
    driving: np.ndarray | None = None


def _turn_episodes(mode: np.ndarray, theta: np.ndarray) -> list[tuple[int, int]]:
    """(first frame, quarter turns) of each ``turning`` episode that turned by a
    non-zero multiple of 90 degrees (the corrected heading before and after it)."""
    out = []
    n = len(mode)
    i = 0
    while i < n:
        if mode[i] != "turning":
            i += 1
            continue
        j = i
        while j < n and mode[j] == "turning":
            j += 1
        before, after = theta[max(0, i - 1)], theta[min(n - 1, j)]
        q = int(round((after - before) / _QUARTER))
        if q:
            out.append((i, q))
        i = j
    return out


def run_places(run_dir: str | Path, same_place_m: float = 2.0,
               tilt_deg: float | None = None) -> RunPlaces:
    """Path and places of one run folder (see the module docstring)."""
    d = Path(run_dir)
    if not d.is_dir():
        raise InputError(f"run folder not found: {d}")
    frames = _read_frames(d)
    t, mode = frames["t"], frames["mode"]
    odo = load_run_odometry(d, t)
    path = corrected_run_path(d, t, mode, odo.raw, tilt_deg=tilt_deg)
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(path.x), np.diff(path.y)))))
    cand: list[tuple[int, bool]] = [(i, False) for i, _ in _turn_episodes(mode, path.theta)]
    instr = frames.get("instruction")
    if instr is not None:
        instr = np.asarray(instr, dtype=float)
        for i in np.nonzero(np.diff(np.nan_to_num(instr, nan=-1.0)) > 0)[0]:
            cand.append((int(i) + 1, True))
    cand.sort()
    places: list[int] = []
    used: list[bool] = []
    for i, u in cand:
        if places and s[i] - s[places[-1]] < same_place_m:
            used[-1] = used[-1] or u
            continue
        places.append(i)
        used.append(u)
    run = RunPlaces(str(d), path, s, places, used)
    run.driving = np.array([m in CORRECTED_MODES for m in mode], dtype=bool)
    try:
        run.landmarks = [(lm.index, lm.side) for lm in landmarks_from_frames(frames)]
    except KeyError:
        run.landmarks = []
    return run


def _map_axis(run: RunPlaces) -> float:
    """The map's east: the dominant corridor axis of a run's corrected driving headings
    (their mean on the circle of 4 theta), in (-pi/4, pi/4]."""
    th = run.path.theta[run.driving] if run.driving is not None and run.driving.any() \
        else run.path.theta
    z = np.exp(4j * th).mean()
    return float(np.angle(z) / 4.0) if abs(z) > 1e-9 else 0.0


def build_network(run_dirs: list[str | Path], merge_m: float = 2.5,
                  landmark_merge_m: float = 1.0, tilt_deg: float | None = None) -> dict[str, Any]:
    """Merge the runs into one network graph (the dict written as the map's JSON).
    ``tilt_deg``: the camera's upward tilt, for runs with recorded frames (default: each
    run's summary.json)."""
    if not run_dirs:
        raise InputError("the network map needs at least one run folder")
    if not (merge_m > 0 and landmark_merge_m > 0):
        raise InputError("merge distances must be > 0 m")
    runs = [run_places(d, tilt_deg=tilt_deg) for d in run_dirs]
    axis = _map_axis(runs[0])
    nodes: list[dict[str, Any]] = []

    def node_at(x: float, y: float) -> int:
        best = min(range(len(nodes)), default=None,
                   key=lambda k: math.hypot(nodes[k]["x"] - x, nodes[k]["y"] - y))
        if best is not None and math.hypot(nodes[best]["x"] - x, nodes[best]["y"] - y) <= merge_m:
            nd = nodes[best]
            m = nd["seen"]
            nd["x"], nd["y"] = (nd["x"] * m + x) / (m + 1), (nd["y"] * m + y) / (m + 1)
            nd["seen"] += 1
            return best
        nodes.append({"x": x, "y": y, "seen": 1, "directions": set(), "used": False})
        return len(nodes) - 1

    # pass 1: the places of every run become nodes
    visits = []
    for run in runs:
        idx = [0] + run.places + [len(run.path.x) - 1]
        used = [False] + run.used + [False]
        ids = [node_at(float(run.path.x[i]), float(run.path.y[i])) for i in idx]
        for k, u in zip(ids, used):
            nodes[k]["used"] |= u
        visits.append(list(zip(idx, ids)))
    # pass 2: each other pass of a run through a node's place (a place of another run,
    # or of its own earlier or later) splits its edge there: a straight pass through a
    # junction, with the direction it came and left by
    for run, run_visits in zip(runs, visits):
        own = list(run_visits)
        for k in range(len(nodes)):
            for i in _passes(run.path, nodes[k]["x"], nodes[k]["y"], merge_m):
                if not any(k2 == k and abs(run.s[i] - run.s[i2]) <= 2 * merge_m
                           for i2, k2 in own):
                    run_visits.append((i, k))
        run_visits.sort()
    edges: dict[tuple[int, int], dict[str, Any]] = {}
    for run, run_visits in zip(runs, visits):
        p, s = run.path, run.s
        lm_s = [(float(s[i]), side, i) for i, side in run.landmarks]
        for (i0, a), (i1, b) in zip(run_visits[:-1], run_visits[1:]):
            if a == b or s[i1] - s[i0] < 0.5:
                continue
            j0 = min(i1, int(np.searchsorted(s, s[i0] + 1.0)))
            j1 = max(i0, int(np.searchsorted(s, s[i1] - 1.0)))
            leave, arrive = _compass(float(p.theta[j0]), axis), _compass(float(p.theta[j1]), axis)
            nodes[a]["directions"].add(leave)
            nodes[b]["directions"].add(_opposite(arrive))
            length = float(s[i1] - s[i0])
            seen = [(q - s[i0], side) for q, side, i in lm_s if i0 <= i < i1]
            forward = (b, a) not in edges
            e = edges.setdefault((a, b) if forward else (b, a),
                                 {"from": a, "to": b, "leave": leave, "arrive": arrive,
                                  "lengths": [], "traversals": 0, "landmarks": []})
            e["lengths"].append(length)
            e["traversals"] += 1
            for at, side in seen:
                if not forward:  # driven the other way: measured from the other end, mirrored
                    at, side = length - at, ("right" if side == "left" else "left")
                _add_landmark(e["landmarks"], at, side, landmark_merge_m)
    counters = {"J": 0, "C": 0, "E": 0, "N": 0}
    out_nodes = []
    for k, nd in enumerate(nodes):
        dirs = sorted(nd["directions"], key=DIRECTIONS.index)
        if len(dirs) >= 3 or nd["used"]:
            kind = "junction"
        elif len(dirs) == 2 and action_between(dirs[0], dirs[1]) != "back":
            kind = "corner"
        elif len(dirs) <= 1:
            kind = "end"
        else:
            kind = "node"
        letter = {"junction": "J", "corner": "C", "end": "E", "node": "N"}[kind]
        name = f"{letter}{counters[letter]}"
        counters[letter] += 1
        out_nodes.append({"id": k, "name": name, "kind": kind, "x": round(nd["x"], 3),
                          "y": round(nd["y"], 3), "directions": dirs, "seen": nd["seen"]})
    out_edges = []
    for e in edges.values():
        length = float(np.mean(e["lengths"]))
        out_edges.append({"from": e["from"], "to": e["to"], "leave": e["leave"],
                          "arrive": e["arrive"], "length_m": round(length, 3),
                          "traversals": e["traversals"],
                          "landmarks": [{"side": lm["side"], "at_m": round(lm["at_m"], 2),
                                         "seen": lm["seen"]}
                                        for lm in sorted(e["landmarks"], key=lambda m: m["at_m"])]})
    return {"format": FORMAT, "version": VERSION, "axis_rad": round(axis, 5),
            "nodes": out_nodes, "edges": out_edges, "sources": [r.source for r in runs]}


def _passes(path: Path2D, x: float, y: float, radius: float) -> list[int]:
    """Frames where ``path`` passes nearest to (x, y), one per visit within ``radius``."""
    d = np.hypot(path.x - x, path.y - y)
    near = d <= radius
    # entered and left again: a pass (not the run's own start/end)
    return [i + int(np.argmin(d[i:j])) for i, j in true_runs(near) if 0 < i and j < len(d)]


def _add_landmark(lms: list[dict[str, Any]], at: float, side: str, tol: float) -> None:
    for lm in lms:
        if lm["side"] == side and abs(lm["at_m"] - at) <= tol:
            lm["at_m"] = (lm["at_m"] * lm["seen"] + at) / (lm["seen"] + 1)
            lm["seen"] += 1
            return
    lms.append({"side": side, "at_m": at, "seen": 1})


# ---------------------------------------------------------------------------
# the file
# ---------------------------------------------------------------------------
def save_network(net: dict[str, Any], path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(net, indent=1), encoding="utf-8")
    return path


def load_network(path: str | Path) -> dict[str, Any]:
    """Read and check a network map file; one-line :class:`InputError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"network map not found: {path}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a network map (corrupt JSON: {exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"{path}: not a lowres-nav network map (no \"format\": \"{FORMAT}\")")
    if data.get("version") != VERSION:
        raise InputError(f"{path}: network map version {data.get('version')!r}, this "
                         f"lowres-nav reads version {VERSION} (rebuild it with lowres-nav map)")
    try:
        ids = set()
        for n in data["nodes"]:
            ids.add(int(n["id"]))
            float(n["x"]), float(n["y"]), str(n["name"]), str(n["kind"])
        for e in data["edges"]:
            if int(e["from"]) not in ids or int(e["to"]) not in ids:
                raise ValueError("an edge names a node that is not in the map")
            if e["leave"] not in COMPASS or e["arrive"] not in COMPASS:
                raise ValueError("an edge direction is not a compass direction")
            if not float(e["length_m"]) >= 0:
                raise ValueError("an edge length is negative")
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: broken network map ({exc.__class__.__name__}: {exc})") from None
    return data


# ---------------------------------------------------------------------------
# planning
# ---------------------------------------------------------------------------
def find_node(net: dict[str, Any], ref: str | int) -> int:
    """The id of the node named or numbered ``ref`` (a name like ``J2`` is matched
    case-insensitively; a plain number is an id)."""
    nodes = net["nodes"]
    text = str(ref).strip()
    for n in nodes:
        if n["name"].lower() == text.lower():
            return int(n["id"])
    if text.lstrip("-").isdigit() and any(int(n["id"]) == int(text) for n in nodes):
        return int(text)
    names = ", ".join(f"{n['id']}={n['name']}" for n in nodes)
    raise InputError(f"map plan: no node {text!r} in the map (nodes: {names})")


def plan(net: dict[str, Any], start: str | int, goal: str | int) -> dict[str, Any]:
    """Shortest route (by length) from node ``start`` to ``goal`` (ids or names): the
    node sequence, the instruction at each junction passed, the length in metres."""
    a, b = find_node(net, start), find_node(net, goal)
    nodes = {int(n["id"]): n for n in net["nodes"]}
    adj: dict[int, list[dict[str, Any]]] = {}
    for e in net["edges"]:
        f, t = int(e["from"]), int(e["to"])
        adj.setdefault(f, []).append({"from": f, "to": t, "leave": e["leave"],
                                      "arrive": e["arrive"], "length_m": float(e["length_m"])})
        adj.setdefault(t, []).append({"from": t, "to": f, "leave": _opposite(e["arrive"]),
                                      "arrive": _opposite(e["leave"]),
                                      "length_m": float(e["length_m"])})
    best: dict[int, tuple[float, dict[str, Any] | None]] = {a: (0.0, None)}
    heap = [(0.0, a)]
    done = set()
    while heap:
        d, k = heapq.heappop(heap)
        if k in done:
            continue
        done.add(k)
        for e in adj.get(k, []):
            nd = d + e["length_m"]
            if e["to"] not in best or nd < best[e["to"]][0] - 1e-9:
                best[e["to"]] = (nd, e)
                heapq.heappush(heap, (nd, e["to"]))
    if b not in best:
        raise InputError(f"map plan: no path from {nodes[a]['name']} to {nodes[b]['name']} "
                         "in this map (no run drove between them)")
    hops = []
    k = b
    while best[k][1] is not None:
        hops.append(best[k][1])
        k = best[k][1]["from"]
    hops.reverse()
    instructions, at = [], []
    for inc, out in zip(hops[:-1], hops[1:]):
        if nodes[inc["to"]]["kind"] == "junction":
            instructions.append(action_between(inc["arrive"], out["leave"]))
            at.append(nodes[inc["to"]]["name"])
    return {"from": nodes[a]["name"], "to": nodes[b]["name"], "nodes": [a] + [h["to"] for h in hops],
            "names": [nodes[a]["name"]] + [nodes[h["to"]]["name"] for h in hops],
            "instructions": instructions, "at": at, "length_m": round(best[b][0], 3)}


def route_string(instructions: list[str]) -> str:
    """``L,F,R`` as ``--route`` takes it (``back`` as ``B``)."""
    return ",".join(a[0].upper() for a in instructions)


# ---------------------------------------------------------------------------
# scoring against the simulator's truth
# ---------------------------------------------------------------------------
def score_against_truth(net: dict[str, Any], truth: dict[str, Any]) -> list[dict[str, Any]]:
    """For each map junction/corner node: the nearest true junction square of a sim
    ``truth.json`` and the distance to its centre (m). Only measures the map; the map is
    not built from it."""
    tj = truth.get("junctions") or []
    out = []
    for n in net["nodes"]:
        if n["kind"] not in ("junction", "corner") or not tj:
            continue
        j = min(tj, key=lambda q: math.hypot(q["x"] - n["x"], q["y"] - n["y"]))
        out.append({"node": n["name"], "kind": n["kind"], "true": j["name"],
                    "true_kind": j["kind"], "error_m": round(math.hypot(j["x"] - n["x"],
                                                                         j["y"] - n["y"]), 3)})
    return out
