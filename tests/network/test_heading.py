"""The follower's walls' axis by consensus (network/heading.py, axis10): constructed
sightings and the scripted navigator of test_follower_hold (every frame a floor-wall
sighting whose vanishing column reads the true heading plus a chosen bias)."""

from __future__ import annotations

import math

from lowres_nav.network.heading import wall_cluster
from lowres_nav.network.junctions import Junction

from .test_follower_hold import _sighting_drive
from .test_follower_rules import frame

#: main's defaults for the ninth session's opt-in rules (test_follower_hold sets them on)
DEFAULTS = {"wall_row_tol_px": 0.0, "wall_axis_min": 20, "hold_axis_frames": 60}
OLD = {"wall_cluster_rad": 0.0}  # the eighth session's walls' axis: the median of all
FRAME_M = 0.4 / 30  # m driven per frame


def _drive_sightings(script, changes=None) -> float:
    """Drive ``script``: (metres, bias) pairs of sightings (bias: rad added to the true
    heading in the vanishing column: the sighting's walls' axis reads ``-bias``; None: no
    sighting), the robot on the axis (0) throughout; then an opening and 2 m of the hold
    through it: the heading (rad) it ends on."""
    d, sight = _sighting_drive({**DEFAULTS, **(changes or {})})
    for metres, bias in script:
        sight["on"] = bias is not None
        sight["bias"] = bias or 0.0
        d.drive(metres, frame())
    assert abs(d.th) < 1e-9  # the robot itself stayed on the axis
    d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
    d.drive(2.0, frame())
    return d.th


def test_wall_cluster_is_the_largest_group_that_agrees_with_the_odometry():
    axes = [0.38] * 14 + [0.16] * 6 + [0.0, 0.01, -0.01] * 4 + [2 * math.pi - 0.02]
    axis, n = wall_cluster(axes, 0.0, 0.05, 0.2)
    assert n == 13 and abs(axis) < 0.011  # the 0.38 group is larger but too far off
    axis, n = wall_cluster(axes, 0.3, 0.05, 0.2)  # the odometry near it: the 0.38 group
    assert n == 14 and abs(axis - 0.38) < 1e-9
    assert wall_cluster(axes, -1.0, 0.05, 0.2) == (math.nan, 0) or \
        math.isnan(wall_cluster(axes, -1.0, 0.05, 0.2)[0])
    # either side of +-pi: one group
    axis, n = wall_cluster([math.pi - 0.01, -math.pi + 0.01], math.pi, 0.05, 0.2)
    assert n == 2 and abs(math.remainder(axis - math.pi, 2 * math.pi)) < 1e-9


def test_a_flood_of_wrong_sightings_does_not_move_the_walls_axis():
    """archive-1 s1 (main fcceff1): 29 sightings made the walls' axis 0.02 rad off the
    true one; past the X, 1.5 m of lines (meeting on the horizon) read 0.13-0.3 rad off,
    filled the last 60 sightings, and the hold through the next T steered 0.18-0.22 rad
    off into the side wall. A sighting far from the walls' axis is a rival's now."""
    script = [(4.0, 0.0), (1.5, -0.25), (0.5, None)]
    assert abs(_drive_sightings(script)) < 0.02
    assert abs(_drive_sightings(script, OLD) - 0.25) < 0.03  # the old rule: the flood's


def test_the_starts_mixed_sightings_give_the_group_that_agrees():
    """archive-1 s2 (main fcceff1): the start's first metre gave 41 sightings, a third
    reading 0.38 rad off (lines meeting 1.9 rows below the horizon), some 0.16 off, a
    third on the axis; their median, 0.15 rad off, was the walls' axis the hold and the
    turn after it steered by. The largest group agreeing with the odometry is the axis."""
    script = [(14 * FRAME_M, -0.38), (6 * FRAME_M, -0.16), (14 * FRAME_M, 0.0), (3.0, None)]
    assert abs(_drive_sightings(script)) < 0.02
    assert abs(_drive_sightings(script, OLD) - 0.16) < 0.03  # the old rule: the median


def test_too_few_agreeing_sightings_leave_the_odometrys_axis():
    """Fewer than ``wall_cluster_min`` sightings in one group: no walls' axis, the hold
    keeps the odometry's (here the axis itself), however many scattered sightings: with
    them all 0.03-0.27 rad off to one side (the median's rule: held 0.15 rad off)."""
    script = [(FRAME_M, b) for b in (-0.27, -0.15, -0.03) * 9] + [(3.0, None)]
    assert abs(_drive_sightings(script)) < 0.01
    assert abs(_drive_sightings(script, OLD) - 0.15) < 0.01


def test_a_wrong_walls_axis_gives_way_to_a_larger_group_nearer_the_odometry():
    """The walls' axis read first from wrong lines (0.15 rad off, the robot on the axis)
    gives way when the sightings that disagree with it form a group at least as large and
    closer to the odometry's axis by ``wall_join_rad``: the hold steers to the true axis."""
    d, sight = _sighting_drive(DEFAULTS)
    sight["bias"] = -0.15
    d.drive(20 * FRAME_M, frame())
    assert abs(d.f._walls_axis() - 0.15) < 1e-6
    sight["bias"] = 0.0
    d.drive(30 * FRAME_M, frame())
    assert abs(d.f._walls_axis()) < 1e-6
    assert any(e.get("note") == "walls' axis replaced" for e in d.f.events)
