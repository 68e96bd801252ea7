"""The last-resort wall guard (network/guard.py): constructed frames, rendered frames of a
small corridor world, and the follower's stop and turn away (scripted navigator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav import metrics
from lowres_nav.network.follower import FollowerConfig
from lowres_nav.network.guard import WallGuard, floor_profile, wall_sides
from lowres_nav.sim.robot import Pose
from lowres_nav.sim.sensors import FrameSensor
from lowres_nav.sim.world import parse_world

from .test_follower_rules import Drive, frame

CFG = FollowerConfig()


def beside_wall(side: str = "right", cols: int = 14, other_rows: int = 5) -> np.ndarray:
    """24x32: a wall down to the bottom row in ``cols`` columns from ``side``'s edge, the
    other columns ``other_rows`` rows of floor (a corridor seen down its length)."""
    img = np.full((24, 32), 150, np.uint8)
    img[24 - other_rows:, :] = 60
    if side == "right":
        img[:, 32 - cols:] = 150
    else:
        img[:, :cols] = 150
    return img


def test_wall_sides_counts_wall_columns_from_each_edge():
    left, right, lrows, rrows = wall_sides(beside_wall("right", 14, 5))
    assert (left, right) == (0, 14) and lrows == 5.0 and rrows == pytest.approx(0.0)
    left, right, _, _ = wall_sides(beside_wall("left", 9, 4))
    assert (left, right) == (9, 0)
    flat = np.full((24, 32), 120, np.uint8)  # no boundary anywhere: wall everywhere
    assert wall_sides(flat)[:2] == (32, 32)
    assert floor_profile(frame(2, 2, 6)).tolist() == [2] * 5 + [6] * 22 + [2] * 5


def test_the_guard_needs_a_wall_on_one_side_and_floor_on_the_other():
    g = WallGuard(CFG.guard_cols, CFG.guard_open_rows, CFG.guard_frames)
    assert g.side(beside_wall("right", 14, 5)) == "right"
    assert g.side(beside_wall("left", 12, 4)) == "left"
    assert g.side(beside_wall("right", 9, 5)) is None  # close beside a wall, driving along
    # a wall straight ahead (an end wall ~1.1 m off): 15 columns of wall from one edge,
    # one row of floor in the other half: the navigator's end, not the guard's
    head_on = beside_wall("left", 15, 1)
    assert g.side(head_on) is None
    # three frames in a row before it fires; a clear frame starts the count again
    img = beside_wall("right", 14, 5)
    assert [g.update(img, True) for _ in range(3)] == [None, None, "right"]
    g.clear()
    assert g.update(img, True) is None and g.update(frame(), True) is None
    assert g.update(img, True) is None and g.update(img, False) is None


# -------------------------------------------------------------- rendered frames
def _corridor_world(lighting: str):
    data = {"name": "guard-test", "seconds": 10, "texture_seed": 7,
            "appearance": {"lighting": lighting, "ambient": 0.34,
                           "wall": {"style": "textured", "albedo": 172.0, "contrast": 16.0},
                           "floor": {"style": "textured", "albedo": 118.0, "contrast": 24.0}},
            "segments": [{"name": "c", "start": [0.0, 0.0], "end": [14.0, 0.0], "width": 2.0,
                          "lights": [{"kind": "recessed", "first_m": 1.0, "spacing_m": 3.0}]}],
            "goal": {"distance_m": 5.0}}
    return parse_world(data, "guard-test.toml")


def _seen(world, x: float, y: float, th: float) -> np.ndarray:
    """The working image at a pose (the camera's exposure settled on a few frames)."""
    cam = FrameSensor(world.with_camera("webcam"), 0)
    for k in range(8):
        fr = cam.capture(k / 30.0, Pose(x, y, th), (0.3, 0.0))
    return metrics.downsample(fr)


@pytest.mark.parametrize("lighting", ["lights", "flat"])
def test_rendered_a_side_wall_ahead_fires_and_driving_along_does_not(lighting):
    """A 2 m corridor (walls at y = +-1): 0.5 m off-centre heading 0.4 rad into the near
    wall (archive-2 s1's last 3 s: 0.44 rad, 0.4-0.8 m off-centre) fires on that side;
    centred, 0.45 m off-centre along the wall, and 1.1 m before the end wall do not."""
    w = _corridor_world(lighting)
    g = WallGuard(CFG.guard_cols, CFG.guard_open_rows, CFG.guard_frames)
    assert g.side(_seen(w, 5.0, -0.5, -0.4)) == "right"
    assert g.side(_seen(w, 5.0, 0.5, 0.4)) == "left"
    for pose in ((5.0, 0.0, 0.0), (5.0, -0.45, 0.0), (5.0, 0.45, 0.0), (12.9, 0.0, 0.0),
                 (6.0, 0.2, 0.1)):
        assert g.side(_seen(w, *pose)) is None, pose


# -------------------------------------------------------------- the follower
def _drive_into(config: FollowerConfig, side: str = "right"):
    d = Drive(["left"], config)
    d.drive(3.0, frame())
    recs = [d.step(beside_wall(side, 14, 5)) for _ in range(10)]
    return d, recs


def test_the_follower_stops_and_turns_away_from_the_wall():
    """The navigator drives on (v > 0) toward a wall close beside and ahead: with the
    guard the follower stands and turns away from it; once the view clears it hands
    back (the navigator resumed) and drives on, with no hold through the junction."""
    d, recs = _drive_into(CFG, "right")
    assert d.f.state == "guard" and recs[-1].v == 0.0 and recs[-1].omega > 0.0  # left
    assert any(e.get("note", "").startswith("wall guard") for e in d.f.events)
    resumed = d.nav.resumed
    rec = d.step(frame())
    assert d.f.state == "follow" and d.nav.resumed == resumed + 1 and rec.v == 0.0
    assert d.step(frame()).v > 0.0
    assert d.f._hold_off_until > d.f._s
    d, recs = _drive_into(CFG, "left")
    assert recs[-1].v == 0.0 and recs[-1].omega < 0.0  # turned right, away from it


def test_without_the_guard_the_robot_drives_on_into_it():
    d, recs = _drive_into(FollowerConfig(guard=False))
    assert d.f.state == "follow" and all(r.v > 0.0 for r in recs)


def test_a_wall_all_round_is_a_corridor_end():
    """Turned guard_turn_max_rad away without the view clearing: the corridor's end
    decides (as after a creep to the end wall): a turn or a look, not a drive on."""
    d, _ = _drive_into(CFG, "right")
    for _ in range(int(CFG.guard_turn_max_rad / (CFG.guard_omega / 30.0)) + 5):
        d.step(beside_wall("right", 14, 5))
    assert d.f.state in ("turn", "peek", "align")
    assert any(e.get("note") == "wall guard: no way on that side, a corridor end"
               for e in d.f.events)
    assert math.isfinite(d.th)


def _into_the_instructed_branch(config: FollowerConfig, first: str = "left"):
    """``first`` next: an X whose right side opens first and stays open, whose left side
    opens and closes; near the left one's centre a wall close on the left and ahead (the
    left branch's far corner, the robot come in turned toward it)."""
    d = Drive([first, "forward"], config)
    d.drive(6.0, frame())                        # baseline
    d.drive(0.6, frame(left=2, right=6))         # the right side opens ...
    d.drive(1.2, frame(left=6, right=6))         # ... the left one too ...
    d.drive(1.0, frame(left=2, right=6))         # ... and closes: the X undecided
    j = d.f._junction
    assert j is not None and not j.decided and j.sides["left"][1] is not None
    assert j.sides["right"][1] is None
    recs = [d.step(beside_wall("left", 14, 5)) for _ in range(4)]
    return d, recs


def test_a_wall_on_the_instructed_side_at_its_junction_is_turned_into():
    """hotel-2 s4 (main 30d5662): the guard turned away from the instructed branch's far
    corner, the X was never decided and its "left" driven past. With guard_branch_turn
    the junction is decided there and the turn taken at once."""
    d, recs = _into_the_instructed_branch(CFG)
    assert d.f.taken == ["left"] and d.f.state == "turn"
    assert recs[-1].v == 0.0 and recs[-1].omega > 0.0  # turning left, into the branch
    assert any(e.get("note", "").startswith("wall guard on the instructed side")
               for e in d.f.events)
    d, recs = _into_the_instructed_branch(FollowerConfig(guard_branch_turn=False))
    assert d.f.taken == [] and d.f.state == "guard" and recs[-1].omega < 0.0  # away


def test_a_wall_on_the_other_side_is_still_the_guards():
    """"right" next: a wall on the left there is the guard's (a scrape), as before."""
    d, recs = _into_the_instructed_branch(CFG, first="right")
    assert d.f.taken == [] and d.f.state == "guard" and recs[-1].omega < 0.0
