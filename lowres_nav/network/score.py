"""Ground truth for routes: which branch the robot really took at each junction."""

from __future__ import annotations

import math
from typing import Any

from ..sim.world import World, action_between, compass_of


def _edge(j, x: float, y: float) -> str:
    """The compass side of junction square ``j`` that the point (x, y) lies beyond."""
    dx = max(j.x0 - x, 0.0, x - j.x1) * (1 if x > j.x1 else -1)
    dy = max(j.y0 - y, 0.0, y - j.y1) * (1 if y > j.y1 else -1)
    if abs(dx) >= abs(dy):
        return "east" if dx > 0 else "west"
    return "north" if dy > 0 else "south"


_OPPOSITE = {"east": "west", "west": "east", "north": "south", "south": "north"}


def junction_passages(world: World, poses: list[tuple[float, float, float]],
                      kinds: tuple[str, ...] = ("T", "X")) -> list[dict[str, Any]]:
    """Each visit of the true path to a junction square of one of ``kinds``.

    The robot came ``from`` the direction opposite the square's side it entered by
    and went ``to`` the side it left by; the branch taken is the turn between them
    (``forward``, ``left``, ``right``, ``back``), whatever the heading was inside.
    A visit still inside the square at the end has ``action`` None; one that starts
    inside (the first pose) takes its direction from the heading.
    """
    out: list[dict[str, Any]] = []
    inside = None
    entry = None
    prev = None
    for i, (x, y, th) in enumerate(poses):
        j = world.junction_at(x, y)
        j = j if j is not None and j.kind in kinds else None
        if inside is not None and (j is None or j.name != inside.name):
            to = _edge(inside, x, y)
            out.append({"junction": inside.name, "kind": inside.kind, "frame_in": entry[0],
                        "frame_out": i, "from": entry[1], "to": to,
                        "action": action_between(entry[1], to)})
            inside = None
        if inside is None and j is not None:
            heading = (_OPPOSITE[_edge(j, prev[0], prev[1])] if prev is not None
                       else compass_of(th))
            inside, entry = j, (i, heading)
        prev = (x, y)
    if inside is not None:
        out.append({"junction": inside.name, "kind": inside.kind, "frame_in": entry[0],
                    "frame_out": None, "from": entry[1], "to": None, "action": None})
    return out


def path_lengths(poses: list[tuple[float, float, float]]) -> list[float]:
    """Path length (m) from the first pose to each pose."""
    out, s = [0.0], 0.0
    for (x0, y0, _), (x1, y1, _) in zip(poses, poses[1:]):
        s += math.hypot(x1 - x0, y1 - y0)
        out.append(s)
    return out


def score_route(world: World, poses: list[tuple[float, float, float]],
                instructions: list[str], collided: bool, end_m: float = 1.0,
                ) -> dict[str, Any]:
    """The summary's ``route`` table: ``instructions``, ``taken`` (true branch at each
    T/X junction passed, same words), ``correct`` (how many of the first taken match),
    ``completed``: every instruction taken as instructed, in order, no other T/X
    junction passed, the robot ``end_m`` metres (true path) beyond the last
    junction square, and no collision."""
    passages = junction_passages(world, poses)
    taken = [p["action"] for p in passages if p["action"] is not None]
    correct = 0
    for a, b in zip(taken, instructions):
        if a != b:
            break
        correct += 1
    beyond = 0.0
    if passages and passages[-1]["frame_out"] is not None:
        path = path_lengths(poses)
        beyond = path[-1] - path[passages[-1]["frame_out"]]
    completed = (taken == list(instructions) and not collided and beyond >= end_m
                 and (not passages or passages[-1]["frame_out"] is not None))
    return {"instructions": list(instructions), "taken": taken, "correct": correct,
            "completed": bool(completed), "beyond_last_m": round(beyond, 3),
            "passages": passages}


#: follower events (``junction`` kinds) that used an instruction (``RouteFollower._take``)
USED = ("passed", "peeked", "end", "turned")


def diagnose_route(route: dict[str, Any], events: list[dict[str, Any]], path: list[float],
                   collided: bool, stop_reason: str = "", before_m: float = 2.5,
                   after_m: float = 1.5, end_m: float = 1.0) -> dict[str, Any] | None:
    """Why an instructed route was not completed, by comparing the true junction visits
    (``route["passages"]``, frames into ``path``: path length in m per frame) with the
    follower's own decisions (``events``: its ``follower_events``, at ``s_m``, odometry
    path length, which the simulator's wheels keep within about 0.05 % of the true one).
    None when the route was completed.

    A decision belongs to a visit when it lies from ``before_m`` before the robot entered
    the junction square to ``after_m`` after it left (in the tenth session's completed
    routes, 369 decisions: from 2.1 m before the square, a look's, to 0.8 m after it, a
    `forward` passed, which is counted past the centre). At
    the first visit whose true branch is not the instructed one (index ``k``), the
    instructions the follower had used before it (``used``) tell the cause:

    * ``uncounted forward`` -- fewer than ``k``: an earlier visit (``uncounted``, the
      first with no decision of its own), driven straight through as instructed, was
      not counted, so every later instruction came one junction late;
    * ``extra count`` -- more than ``k``: the follower used an instruction where the
      truth has no T or X junction (a door, a corner's branch, a drift), at ``at_m``;
    * ``missed turn`` -- ``k`` used and no decision at this visit: the follower drove
      through the junction where it should have turned;
    * ``wrong branch`` -- the follower decided the instructed branch here, the robot
      went another way (a turn, a look or the navigator's own turn went wrong).

    With every visit as instructed: ``past the end`` (a junction passed after the last
    instruction), ``collision``, ``extra count`` (fewer visits than instructions used:
    the route ended early), ``short of the end`` (fewer visits: the time limit or a stop;
    or the robot stopped less than ``end_m`` past the last square).
    """
    if route.get("completed"):
        return None
    instructions = list(route.get("instructions", []))
    visits = [p for p in route.get("passages", []) if p.get("action") is not None]
    used = [e for e in events if e.get("junction") in USED]

    def window(p: dict[str, Any]) -> tuple[float, float]:
        out_frame = p["frame_out"] if p["frame_out"] is not None else len(path) - 1
        return path[p["frame_in"]] - before_m, path[min(out_frame, len(path) - 1)] + after_m

    def decided_at(p: dict[str, Any]) -> list[dict[str, Any]]:
        lo, hi = window(p)
        return [e for e in used if lo <= e["s_m"] <= hi]

    def extra(before: float) -> list[float]:
        """Where instructions were used outside every visit's window, before ``before``."""
        return [e["s_m"] for e in used if e["s_m"] < before
                and not any(lo <= e["s_m"] <= hi for lo, hi in map(window, visits))]

    base = {"collision": bool(collided)}
    for k, p in enumerate(visits):
        if k >= len(instructions):
            return {**base, "cause": "past the end", "junction": p["junction"], "index": k,
                    "took": p["action"]}
        if p["action"] == instructions[k]:
            continue
        lo, _ = window(p)
        n_before = sum(e["s_m"] < lo for e in used)
        row = {**base, "junction": p["junction"], "kind": p["kind"], "index": k,
               "instructed": instructions[k], "took": p["action"], "used_before": n_before}
        if n_before < k:
            missed = next((q for q in visits[:k] if not decided_at(q)), None)
            row["cause"] = "uncounted forward"
            if missed is not None:
                row["uncounted"] = missed["junction"]
        elif n_before > k:
            row.update(cause="extra count", at_m=extra(lo))
        else:
            here = decided_at(p)
            if not here:
                row["cause"] = "missed turn"
            else:
                row.update(cause="wrong branch", decided=here[0]["action"],
                           decision=here[0]["junction"], at_m=here[0]["s_m"])
        return row
    if collided:
        return {**base, "cause": "collision", "after_junctions": len(visits)}
    if len(used) > len(visits):
        return {**base, "cause": "extra count", "junction": None, "at_m": extra(math.inf)}
    if len(visits) < len(instructions):
        return {**base, "cause": "short of the end", "junctions": len(visits),
                "stop_reason": stop_reason}
    return {**base, "cause": "short of the end", "beyond_last_m": route.get("beyond_last_m"),
            "needed_m": end_m}


def describe_diagnosis(d: dict[str, Any]) -> str:
    """One line for a :func:`~lowres_nav.network.score.diagnose_route` answer."""
    cause = d["cause"]
    if cause == "uncounted forward":
        text = f"{cause} at {d.get('uncounted', '?')} (then {d['junction']} got the wrong one)"
    elif cause == "extra count":
        text = (f"{cause} at {d.get('at_m')} m"
                + (f" (then {d['junction']} got the wrong one)" if d.get("junction") else
                   " (the route ended early)"))
    elif cause in ("missed turn", "wrong branch", "past the end"):
        text = f"{cause} at {d['junction']}"
        if cause != "past the end":
            text += f" ({d['instructed']} instructed, took {d['took']})"
    elif cause == "collision":
        text = f"collision after {d['after_junctions']} junctions"
    else:
        text = cause + (f" ({d['stop_reason']})" if d.get("stop_reason") else
                        f" ({d.get('beyond_last_m')} m past the last square)")
    return text + (" [collided]" if d.get("collision") and cause != "collision" else "")
