"""Twelfth-session counting rules (rise12) on constructed frames and a scripted navigator:
a later opening before a looked-at centre replaces it (``supersede_look``), and the floor
ahead at a centre is the median of the last approach frames (``centre_ahead_frames``)."""

from __future__ import annotations

import math

from lowres_nav.network.follower import FollowerConfig

from .test_follower_rules import DT, V, Drive, frame

BOX = (6.0, 6.6)  # m along the corridor: a lit box's rise on the left (no branch there)
BRANCH = (7.8, 8.8)  # ... then the branch's own rise, on the left too
BRANCH_SQUARE = (9.3, 11.5)  # where a look to the left finds the branch's floor


def _box_then_branch(d: Drive, metres: float = 16.0) -> None:
    """Along a corridor (x) with the box's and the branch's rises on the left; a look to
    the left finds floor only inside ``BRANCH_SQUARE``, to the right never."""
    for _ in range(int(metres / (V * DT))):
        dth = math.remainder(d.th, 2 * math.pi)
        if abs(dth) < 0.1:
            x = d.x
            left = 4 if BOX[0] <= x < BOX[1] or BRANCH[0] <= x < BRANCH[1] else 2
            img = frame(left=left, right=2)
        elif abs(dth - math.pi / 2) < 0.1 and BRANCH_SQUARE[0] <= d.x < BRANCH_SQUARE[1]:
            img = frame(ahead=6)
        else:
            img = frame(ahead=0)
        d.step(img)


def test_a_later_opening_before_the_looked_at_centre_replaces_it():
    """A lit box by the wall 1.8 m before a T's branch raises the same side's strip; the
    branch's rise comes while the robot drives to the box's centre to look there. Off
    (the old follower), the look at the box finds the wall on both sides, the baselines
    start again after it and the branch's rise, over by then, is never counted: the
    "forward" is used nowhere. On, the box's junction is given up for the branch's and
    the look at the branch's centre uses the "forward" (once)."""
    on = Drive(["forward", "left"])
    _box_then_branch(on)
    assert on.f.taken == ["forward"]
    assert any("a later opening" in e.get("note", "") for e in on.f.events)
    peeks = [e for e in on.f.events if e.get("junction") == "peeked"]
    assert len(peeks) == 1 and peeks[0]["peek"] == "left"
    off = Drive(["forward", "left"], FollowerConfig(supersede_look=False))
    _box_then_branch(off)
    assert off.f.taken == []
    assert any("not a junction" in e.get("note", "") for e in off.f.events)


def test_a_single_opening_is_still_looked_at_its_own_centre():
    """No later rise: the one opening's look is made as before (the rule changes
    nothing), at its centre ``lookahead_m`` beyond its middle."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame())
    d.drive(1.0, frame(left=4))
    x_peek = None
    for _ in range(int(6.0 / (V * DT))):
        dth = math.remainder(d.th, 2 * math.pi)
        if abs(dth) < 0.1:
            img = frame()
        else:
            if x_peek is None:
                x_peek = d.x
            img = frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)
        d.step(img)
    assert d.f.taken == ["forward"]
    assert not any("a later opening" in e.get("note", "") for e in d.f.events)
    assert x_peek is not None and 8.2 < x_peek < 9.0


def _one_frame_dip_at_the_centre(config: FollowerConfig | None = None) -> Drive:
    """A one-sided opening with "forward" next; the floor ahead reads 5 rows on every
    approach frame but the one at the centre, which reads 1 (a wall, one frame)."""
    d = Drive(["forward", "left"], config)
    d.drive(6.0, frame(ahead=5))
    d.drive(1.2, frame(left=4, ahead=5))
    for _ in range(int(6.0 / (V * DT))):
        dth = math.remainder(d.th, 2 * math.pi)
        f = d.f
        if abs(dth) >= 0.1:
            img = frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else frame(ahead=0)
        elif f.state == "approach" and f._s + V * DT >= f._target_s:
            img = frame(ahead=1)  # the centre's frame reads short
        else:
            img = frame(ahead=5)
        d.step(img)
    return d


def test_one_frame_of_short_floor_at_a_centre_is_no_wall_ahead():
    """annex-2 s1 (main bfd1b83): at the T at x = 14, its branch seen, one frame at the
    centre read 1.75 rows ahead among 2.9-4.5: taken for a corner's wall, the junction
    was dropped without a look and went uncounted. The median of the last 5 approach
    frames reads 5 rows: the look is made and uses the "forward"; with the frame alone
    (``centre_ahead_frames`` = 1) nothing is used."""
    d = _one_frame_dip_at_the_centre()
    assert d.f.taken == ["forward"]
    assert any(e.get("junction") == "peeked" for e in d.f.events)
    one = _one_frame_dip_at_the_centre(FollowerConfig(centre_ahead_frames=1))
    assert one.f.taken == [] and not any(e.get("junction") == "peeked" for e in one.f.events)


def test_a_wall_ahead_on_the_last_frames_is_still_a_wall():
    """The median does not hide a real wall: every approach frame reading 1 row ahead
    (a corner's end wall) still means no look and nothing used."""
    d = Drive(["forward", "left"])
    d.drive(6.0, frame(ahead=5))
    d.drive(1.2, frame(left=4, ahead=5))
    d.drive(1.2, frame(ahead=5))
    d.drive(2.0, frame(ahead=1))
    assert d.f.taken == [] and not any(e.get("junction") == "peeked" for e in d.f.events)
