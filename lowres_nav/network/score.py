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
        k = passages[-1]["frame_out"]
        beyond = sum(math.hypot(poses[i + 1][0] - poses[i][0], poses[i + 1][1] - poses[i][1])
                     for i in range(k, len(poses) - 1))
    completed = (taken == list(instructions) and not collided and beyond >= end_m
                 and (not passages or passages[-1]["frame_out"] is not None))
    return {"instructions": list(instructions), "taken": taken, "correct": correct,
            "completed": bool(completed), "beyond_last_m": round(beyond, 3),
            "passages": passages}
