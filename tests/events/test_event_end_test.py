"""The end-of-corridor test on event frames: a scripted approach to the end wall of `night`.

Open loop (the poses are scripted, so the navigator's commands do not move the robot): the
simulated DAVIS346 with the default event frames drives down the axis of `night`'s first
corridor (14 m, the end wall at x = 15 m) at 0.4 m/s, and the navigator with the
event-frame settings steps on every frame. Its first end of corridor must come within the
world's 5 m of the end wall, and no nearer than 0.5 m (room to stop). The measurement that
chose these settings is benchmarks/event_ttc.py (docs/events.md).
"""

from __future__ import annotations

import math

from lowres_nav.events.frames import FrameSpec
from lowres_nav.events.sim import sensor_spec
from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import Navigator
from lowres_nav.sim.robot import Pose
from lowres_nav.sim.sensors import EventSensor
from lowres_nav.sim.world import load_world

FPS, SPEED, WALL_X, START_X = 30.0, 0.4, 15.0, 1.0


def _first_end_distance(frames: FrameSpec, cfg) -> float:
    world = load_world("night")
    sensor = EventSensor(world, sensor_spec("davis346"), frames, seed=0)
    nav = Navigator(cfg)
    n = int((WALL_X - 0.3 - START_X) / SPEED * FPS)
    for i in range(n):
        t = i / FPS
        x = START_X + SPEED * t
        yaw = math.radians(1.0) * math.sin(2 * math.pi * t / 5.0)  # a slow weave
        rec = nav.step(sensor.capture(t, Pose(x, 0.0, yaw)), t)
        if rec.end_of_corridor:
            return WALL_X - x
    return math.nan


def test_night_end_wall_is_found_within_the_goal_distance():
    d = _first_end_distance(FrameSpec(), event_navigator_config())
    assert 0.5 <= d <= 5.0, d
