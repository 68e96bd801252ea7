"""The walls' axis under the wheels' drift (network/heading.py, hold11): the odometry's
heading drifts from the true one in proportion to the path driven (a wheel radius
mismatch), the floor-wall sightings read the true heading. Scripted navigator of
test_follower_hold; the true axis is 0, the odometry's reads it as ``k * s``."""

from __future__ import annotations

import math

from lowres_nav.network.junctions import Junction

from .test_follower_rules import DT, frame
from .test_heading import DEFAULTS, _sighting_drive
from .test_follower_hold import HORIZON

K = 0.015  # rad per metre: the odometry's heading minus the true one (archive s2: ~0.015)
OLD = {"fresh_rad": 0.0}  # main e09b188: no fresh sightings, all kept ones alike


def _drifting(changes=None):
    """A sighting drive whose odometry heading reads the true one plus ``K`` per metre."""
    d, sight = _sighting_drive({**DEFAULTS, **(changes or {})})
    d.s_true = 0.0

    def step(img, d=d):
        rec = d.f.step(img, d.t, (d.x, d.y, d.th + K * d.s_true))
        d.recs.append(rec)
        d.t += DT
        d.th += rec.omega * DT
        d.x += rec.v * DT * math.cos(d.th)
        d.y += rec.v * DT * math.sin(d.th)
        d.s_true += abs(rec.v) * DT
        return rec

    d.step = step
    return d, sight


def _hold_after_drift(changes=None, row=HORIZON) -> float:
    """4 m of sightings, 3 m without (the odometry drifts 0.045 rad from the walls kept),
    then a junction held for 3 m with sightings whose lines meet at ``row``: the true
    heading (rad, the axis at 0) at its end."""
    d, sight = _drifting(changes)
    d.drive(4.0, frame())
    sight["on"] = False
    d.drive(3.0, frame())
    assert abs(d.th) < 1e-9  # the navigator's centring kept the robot on the axis
    sight.update(on=True, row=row)
    d.f._junction = Junction(d.f._s, {"left": (d.f._s, None)})  # an opening
    d.drive(3.0, frame())
    return d.th


def test_fresh_sightings_in_a_junction_correct_the_held_axis():
    """archive-1 s2 (main c07841b): through its X the hold steered by the walls seen
    before it, 0.063 rad off by then (0.05 of it the wheels' drift since), while 80
    sightings inside the X read the true axis within 0.03. Agreeing fresh sightings on
    the horizon correct the held axis: the robot ends on the true axis."""
    assert abs(_hold_after_drift()) < 0.015
    # the old rule: the stale axis held, 0.045 rad at the junction's start, 0.09 at its end
    assert _hold_after_drift(OLD) < -0.07


def test_fresh_lines_meeting_below_the_horizon_do_not_correct_it():
    """Lines meeting 1 px below the horizon inside a junction (an X's far corners met
    17.3-18.0 px down, 0.1-0.17 rad off, on archive) are not fresh sightings: the hold
    keeps the walls' axis it had (the newest kept ones'), as the old rule did."""
    held = _hold_after_drift(row=HORIZON + 1.0)
    assert held < -0.07 and abs(held - _hold_after_drift(OLD)) < 0.01


def test_the_walls_axis_is_the_newest_agreeing_sightings():
    """Two stretches of 30 sightings 3 m apart under the drift: the consensus of all 60
    lies between them (0.025 rad off the walls' axis in today's odometry); the newest 30,
    agreeing, give it within 0.005 (archive-1 s2 entered its T with the axis 0.035 off,
    its last 30 sightings reading the true one within 0.02)."""
    errs = {}
    for name, changes in (("new", None), ("old", OLD)):
        d, sight = _drifting(changes)
        d.drive(0.4, frame())
        sight["on"] = False
        d.drive(3.0, frame())
        sight["on"] = True
        d.drive(0.4, frame())
        errs[name] = d.f._walls_axis() - K * d.s_true  # the true axis in the odometry
    assert abs(errs["new"]) < 0.005
    assert errs["old"] < -0.02
