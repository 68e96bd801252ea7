"""Ground truth for routes: which branch the robot really took at each junction."""

from __future__ import annotations

import math
from typing import Any

from ..sim.world import World, action_between, compass_of


def junction_passages(world: World, poses: list[tuple[float, float, float]],
                      kinds: tuple[str, ...] = ("T", "X")) -> list[dict[str, Any]]:
    """Each visit of the true path to a junction square of one of ``kinds``.

    The branch taken is the turn from the compass direction of the heading on
    entering the square to the one on leaving it (``forward``, ``left``, ``right``,
    ``back``). A visit still inside the square at the end has ``action`` None.
    """
    out: list[dict[str, Any]] = []
    inside = None
    entry = None
    for i, (x, y, th) in enumerate(poses):
        j = world.junction_at(x, y)
        j = j if j is not None and j.kind in kinds else None
        if inside is None and j is not None:
            inside, entry = j, (i, compass_of(th))
        elif inside is not None and (j is None or j.name != inside.name):
            out.append({"junction": inside.name, "kind": inside.kind, "frame_in": entry[0],
                        "frame_out": i, "from": entry[1], "to": compass_of(th),
                        "action": action_between(entry[1], compass_of(th))})
            inside = None
            if j is not None:
                inside, entry = j, (i, compass_of(th))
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
