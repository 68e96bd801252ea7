"""Every route of the network bench can be driven on its world's floor plan.

A route is written by hand beside its world; a typo (an instruction for a branch that is
not there, too few or too many instructions, a route that ends in a wall) would make every
run of it fail and look like the follower's fault. This walks each route on the world's
junction truth: from the start pose along the corridor to the next junction; a corner
(``L``) is followed, a T or X uses the next instruction, which must name one of its
branches, a dead end turns the robot back (the navigator's rule; several routes use it);
after the last instruction the corridor must go on for the scorer's 1 m.
"""

from __future__ import annotations

import math

import pytest

from lowres_nav.network.bench import ROUTES
from lowres_nav.network.follower import parse_route
from lowres_nav.sim.world import COMPASS, action_between, compass_of, load_world

_STEP = {"east": (1.0, 0.0), "north": (0.0, 1.0), "west": (-1.0, 0.0), "south": (0.0, -1.0)}


def _next_junction(world, x: float, y: float, heading: str):
    """The nearest junction ahead on the corridor line through (x, y), None at a dead end."""
    dx, dy = _STEP[heading]
    ahead = []
    for j in world.junctions:
        along = (j.x - x) * dx + (j.y - y) * dy
        across = abs((j.x - x) * dy - (j.y - y) * dx)
        if along > 0.05 and across < 0.3:
            ahead.append((along, j))
    if not ahead:
        return None
    along, j = min(ahead, key=lambda a: a[0])
    # the floor between here and the junction must be free (no wall cuts the line)
    n = max(2, int(along / 0.1))
    if not all(world.inside(x + dx * along * k / n, y + dy * along * k / n) for k in range(n + 1)):
        return None
    return j


def walk_route(world, instructions: list[str]) -> list[tuple[str, str]]:
    """(junction name, action) at each T/X passed; raises AssertionError where the route
    cannot be driven."""
    x, y, th = world.start_pose
    heading = compass_of(th)
    todo = list(instructions)
    passed = []
    dead_ends = 0
    for _ in range(100):
        j = _next_junction(world, x, y, heading)
        back = compass_of(COMPASS[heading] + math.pi)
        if j is None:  # a dead end: drive to its wall and turn back
            dead_ends += 1
            assert dead_ends <= 2, f"dead end heading {heading} with {todo} left"
            dx, dy = _STEP[heading]
            while world.inside(x + 0.1 * dx, y + 0.1 * dy):
                x, y = x + 0.1 * dx, y + 0.1 * dy
            heading = back
            continue
        if j.kind == "L":
            heading = next(b for b in j.branches if b != back)
        else:
            want = todo.pop(0)
            out = [b for b in j.branches if b != back and action_between(heading, b) == want]
            assert out, f"{j.name} ({j.kind}, {j.branches}) has no {want} branch heading {heading}"
            passed.append((j.name, want))
            heading = out[0]
        x, y = j.x, j.y
        if not todo:
            break
    assert not todo, f"instructions left over: {todo}"
    # the scorer wants 1 m (true path) beyond the last junction square
    dx, dy = _STEP[heading]
    half = (j.x1 - j.x0) / 2 if dx else (j.y1 - j.y0) / 2
    for k in range(1, 13):
        d = half + 0.1 * k
        assert world.inside(x + dx * d, y + dy * d), f"the route ends in a wall past {j.name}"
    return passed


@pytest.mark.parametrize("name", sorted(ROUTES))
def test_every_bench_route_can_be_driven_on_its_world(name):
    world_name, text = ROUTES[name]
    world = load_world(world_name)
    instructions = parse_route(text)
    passed = walk_route(world, instructions)
    assert [a for _, a in passed] == instructions
    assert len(passed) >= 4  # the routes have at least 4 junctions


def test_the_walk_rejects_routes_that_cannot_be_driven():
    world = load_world("archive")
    walk_route(world, ["forward", "forward", "left", "right"])  # drivable
    with pytest.raises(AssertionError, match="no left branch"):  # the annex T leaves south
        walk_route(world, ["forward", "left"])
    with pytest.raises(AssertionError, match="no right branch"):  # turned back at the
        walk_route(world, ["right", "forward", "right"])  # dead end, the X from the south
