"""Closed-loop corridor simulator: worlds, renderer, robot, SimBase, runner, suite.

Quick use::

    from lowres_nav.sim import load_world, Renderer, run_sim
    world = load_world("straight")
    img = Renderer(world).render(1.0, 0.0, 0.0)   # 240x320 uint8
    summary = run_sim(world, "out/sim/straight", seed=0)
"""

from .base import SimBase
from .render import Renderer, benchmark
from .robot import DiffDriveRobot, Pose
from .runner import run_sim
from .world import World, builtin_worlds, load_world

__all__ = ["DiffDriveRobot", "Pose", "Renderer", "SimBase", "World", "benchmark",
           "builtin_worlds", "load_world", "run_sim"]
