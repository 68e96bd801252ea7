"""The split-out parts of the follower on their own: the opening detector
(:mod:`lowres_nav.network.junctions`) fed constructed rows, and the peek verdicts
(:mod:`lowres_nav.network.peeks`)."""

from __future__ import annotations

import math

from lowres_nav.network.follower import FollowerConfig
from lowres_nav.network.junctions import Junction, OpeningDetector, other_side
from lowres_nav.network.peeks import (BRANCH, CORNER, DEAD_END, LOOK_SEEN, NO_BRANCH, STEM_T,
                                      Peek, verdict)

STEP = 0.4 / 30  # m of path per frame


def _feed(det: OpeningDetector, rows, metres: float, s: float) -> tuple[float, list]:
    events = []
    for _ in range(int(metres / STEP)):
        s += STEP
        events += det.update(rows, True, True, s, STEP)
    return s, events


def test_a_one_sided_rise_opens_and_closes_that_side():
    det = OpeningDetector(FollowerConfig())
    s, ev = _feed(det, (2.0, 2.0), 4.0, 0.0)
    assert ev == []
    s, ev = _feed(det, (2.0, 4.0), 1.2, s)
    assert [(e.kind, e.side) for e in ev] == [("open", "right")]
    assert det.is_open("right") and not det.is_open("left")
    onset = ev[0].at_s
    assert 4.0 - 0.2 < onset < 4.0 + 0.2  # the rise began at 4 m (confirm frames back)
    s, ev = _feed(det, (2.0, 2.0), 0.5, s)
    assert [(e.kind, e.side) for e in ev] == [("close", "right")]
    assert 5.2 - 0.05 < ev[0].at_s < 5.2 + 0.1


def test_moving_across_the_corridor_opens_nothing():
    det = OpeningDetector(FollowerConfig())
    s, _ = _feed(det, (2.0, 2.0), 4.0, 0.0)
    _, ev = _feed(det, (1.0, 3.0), 3.0, s)  # one side up, the other down as much
    assert ev == []


def test_a_rise_longer_than_max_open_is_dropped_and_becomes_the_baseline():
    cfg = FollowerConfig()
    det = OpeningDetector(cfg)
    s, _ = _feed(det, (2.0, 2.0), 4.0, 0.0)
    s, ev = _feed(det, (3.5, 2.0), cfg.max_open_m + 0.5, s)
    assert [(e.kind, e.side) for e in ev] == [("open", "left"), ("drop", "left")]
    _, ev = _feed(det, (3.5, 2.0), 2.0, s)  # the new level is the baseline at once
    assert ev == [] and not det.is_open("left")


def test_not_counting_feeds_the_baseline_but_opens_nothing():
    det = OpeningDetector(FollowerConfig())
    for i in range(300):
        assert det.update((2.0, 4.0 if i > 200 else 2.0), False, True, i * STEP, STEP) == []
    assert not det.is_open("right")
    det.forget()
    assert all(len(sd.base) == 0 for sd in det.sides.values())


def test_junction_centre_and_short_sides():
    j = Junction(1.0, {"left": (1.0, 2.4), "right": (1.2, 1.4)})
    assert j.closed() and j.last_offset() == 2.4
    j.drop_short(0.35)
    assert list(j.sides) == ["left"]
    assert math.isclose(j.centre(2.0), 1.7 + 2.0)
    assert other_side("left") == "right" and other_side("right") == "left"


def test_peek_verdicts():
    def peek(rows, **kw):
        return Peek(other="left", ahead=[math.nan] + [rows] * 6, **kw)

    assert verdict(peek(5.0, at_centre=True), 4.0) == BRANCH
    assert verdict(peek(2.9, at_centre=True), 4.0) == NO_BRANCH
    assert verdict(peek(5.0, seen="right"), 4.0) == STEM_T
    assert verdict(peek(0.0, seen="right"), 4.0) == LOOK_SEEN
    second = peek(5.0, seen="right", stage="seen")
    assert second.looked == "right" and verdict(second, 4.0) == CORNER
    assert verdict(peek(0.0, seen="right", stage="seen"), 4.0) == DEAD_END
    assert math.isnan(Peek(other="left", ahead=[math.nan]).median_ahead())


def test_a_rise_beside_a_blind_side_that_had_fallen_is_drift_not_an_opening():
    """Moving across the corridor lowers one side's rows and raises the other's; when a
    door then blinds the lowered side (NaN), its last fall still cancels the rise. With
    the blind side not fallen before (centred, a door opposite a side corridor), the
    rise is an opening."""
    nan = math.nan
    drift = OpeningDetector(FollowerConfig())
    s, _ = _feed(drift, (2.0, 2.0), 4.0, 0.0)
    s, ev = _feed(drift, (1.0, 3.0), 0.3, s)
    s, ev2 = _feed(drift, (nan, 3.0), 1.5, s)
    assert ev + ev2 == []
    door = OpeningDetector(FollowerConfig())
    s, _ = _feed(door, (2.0, 2.0), 4.0, 0.0)
    s, ev = _feed(door, (nan, 3.0), 1.2, s)
    assert [(e.kind, e.side) for e in ev] == [("open", "right")]
    # a fall seen long ago is not held: past fall_hold_m the blind side cancels nothing
    old = OpeningDetector(FollowerConfig())
    s, _ = _feed(old, (2.0, 2.0), 4.0, 0.0)
    s, _ = _feed(old, (1.0, 2.0), 0.3, s)
    s, _ = _feed(old, (nan, 2.0), FollowerConfig().fall_hold_m + 0.2, s)
    _, ev = _feed(old, (nan, 3.0), 1.2, s)
    assert [(e.kind, e.side) for e in ev] == [("open", "right")]


def test_floor_ahead_far_floor_counts_a_long_corridor_not_a_wall():
    """Down a long corridor the far wall's foot is at or above the middle row: no step in
    the lower half. Without ``far_rows`` those columns read as wall; with it, a column
    floor-dark below and brighter above counts as ``far_rows``. A wall filling the view
    (no step anywhere, one grey) stays NaN, and a column of wall to the bottom beside
    far-floor columns stays 0."""
    import numpy as np

    from lowres_nav.network.percepts import floor_ahead

    long = np.full((24, 32), 150, np.uint8)
    long[10:, :] = 60  # floor from row 10 down: the foot above the middle row (12)
    assert math.isnan(floor_ahead(long))
    assert floor_ahead(long, far_rows=6.0) == 6.0
    wall = np.full((24, 32), 150, np.uint8)
    assert math.isnan(floor_ahead(wall)) and math.isnan(floor_ahead(wall, far_rows=6.0))
    half = long.copy()
    half[:, 16:20] = 150  # half the central columns (12-19) on a wall to the bottom row
    assert floor_ahead(half, far_rows=6.0) == 3.0


def test_a_side_corridor_at_the_end_of_a_rise_too_long_opens_again():
    """wards-2 seeds 2 and 4: a re-centring raised the right side by a row for 2.5 m and
    the annex T's rise joined it; the drop made the T's level the baseline and the T was
    never counted. The new baseline is the level of the stretch's first half, and the
    T's rise over it opens the side again from where it began."""
    cfg = FollowerConfig()
    det = OpeningDetector(cfg)
    s, _ = _feed(det, (2.0, 2.0), 4.0, 0.0)
    s, ev = _feed(det, (2.0, 3.2), 2.5, s)  # the re-centring: one row up
    assert [(e.kind, e.side) for e in ev] == [("open", "right")]
    rise_at = s
    s, ev = _feed(det, (2.0, 4.6), 1.5, s)  # the side corridor
    assert [(e.kind, e.side) for e in ev] == [("drop", "right"), ("open", "right")]
    assert rise_at - 0.05 < ev[1].at_s < rise_at + 0.1
    s, ev = _feed(det, (2.0, 3.2), 0.5, s)  # past it: back to the re-centred level
    assert [(e.kind, e.side) for e in ev] == [("close", "right")]
    assert 1.2 < ev[0].at_s - rise_at < 1.6


def test_a_shallow_rise_at_the_end_of_a_rise_too_long_is_not_dated_back():
    """The same stretch ending in a rise that does not reach a side corridor's depth
    (``reopen_rows``): no opening from where it began; over the new baseline it opens as
    any rise does, counted from the drop on."""
    cfg = FollowerConfig()
    det = OpeningDetector(cfg)
    s, _ = _feed(det, (2.0, 1.5), 4.0, 0.0)
    s, ev = _feed(det, (2.0, 2.6), 2.5, s)
    rise_at = s
    s, ev2 = _feed(det, (2.0, 3.8), 1.5, s)  # 1.2 rows over the stretch, under 4 rows
    kinds = [(e.kind, e.side) for e in ev + ev2]
    assert kinds == [("open", "right"), ("drop", "right"), ("open", "right")]
    drop_at = ev[0].at_s + cfg.max_open_m
    assert ev2[-1].at_s > drop_at - 0.05 > rise_at + 0.5


def test_a_side_corridor_inside_a_rise_too_long_is_that_opening():
    """wards-1 s1 (main c07841b): back from a look 0.31 m off-centre, the baselines learnt
    the re-centring; the X's left read 4.2-4.6 rows for 1.4 m, then 3.0, still a rise
    over that baseline, and the side stayed open past ``max_open_m``: dropped, the X
    never counted. The far wall's hump (``reopen_rows`` or more, then a fall of
    ``rise_min``) inside the stretch is the opening, dated to the hump."""
    cfg = FollowerConfig()
    det = OpeningDetector(cfg)
    s, _ = _feed(det, (1.8, 3.0), 4.0, 0.0)
    s, ev = _feed(det, (3.0, 3.0), 0.6, s)  # the re-centred level: a row over the base
    assert [(e.kind, e.side) for e in ev] == [("open", "left")]
    hump_on = s
    s, ev = _feed(det, (4.5, 3.0), 1.4, s)  # the side corridor's far wall
    hump_off = s
    s, ev2 = _feed(det, (3.0, 3.0), 2.0, s)  # past it, open too long by now
    kinds = [(e.kind, e.side) for e in ev + ev2]
    assert kinds == [("drop", "left"), ("open", "left"), ("close", "left")]
    opened, closed = ev2[1], ev2[2]
    assert abs(opened.at_s - hump_on) < 0.05 and abs(closed.at_s - hump_off) < 0.05
    assert closed.peak == 4.5
    _, ev = _feed(det, (3.0, 3.0), 2.0, s)  # the level after it is the new baseline
    assert ev == [] and not det.is_open("left")


def test_a_high_level_that_stays_inside_a_rise_too_long_is_no_opening():
    """The robot moving across its corridor to a side's far-wall depth and staying
    there: no fall after the high rows, so the drop counts nothing (as before)."""
    cfg = FollowerConfig()
    det = OpeningDetector(cfg)
    s, _ = _feed(det, (2.0, 2.0), 4.0, 0.0)
    s, ev = _feed(det, (4.5, 2.0), cfg.max_open_m + 0.5, s)
    assert [(e.kind, e.side) for e in ev] == [("open", "left"), ("drop", "left")]
