"""The opening detector's weaker rise in a wide corridor (``rise_min_wide``, rise12) on
constructed rows: per frame (left, right) floor rows fed to :class:`OpeningDetector`."""

from __future__ import annotations

from lowres_nav.network.follower import FollowerConfig
from lowres_nav.network.junctions import OpeningDetector

STEP = 0.4 / 30  # m of path per frame at 0.4 m/s


def _feed(rows: list[tuple[float, float]], cfg: FollowerConfig) -> list:
    det = OpeningDetector(cfg)
    events = []
    for k, r in enumerate(rows):
        events += det.update(r, True, True, k * STEP, STEP)
    return events


def _corridor(base: tuple[float, float], stretch: tuple[float, float], metres: float = 0.6):
    """3 m at ``base`` rows, ``metres`` at ``stretch``, 2 m at ``base`` again."""
    n = round(3.0 / STEP)
    return [base] * n + [stretch] * round(metres / STEP) + [base] * round(2.0 / STEP)


def test_a_branch_off_a_wide_corridor_opens_on_its_weaker_rise():
    """A 2.5 m corridor's strips read 3.6 rows; its T's branch raises one to 4.5 for
    0.6 m (rise12's hall: 4.1-4.5): an opening on that side, opened and closed. With
    ``rise_min_wide`` = 0 (the old detector: 1 row over the baseline) nothing opens."""
    rows = _corridor((3.6, 3.6), (4.5, 3.6))
    ev = _feed(rows, FollowerConfig())
    assert [(e.kind, e.side) for e in ev] == [("open", "left"), ("close", "left")]
    assert 2.9 <= ev[0].at_s <= 3.2 and 0.35 <= ev[1].at_s - ev[0].at_s <= 0.9
    assert _feed(rows, FollowerConfig(rise_min_wide=0.0)) == []


def test_the_weaker_rise_needs_a_wide_baseline_and_a_far_wall_level():
    """Down a 2 m corridor (2.6 rows) a rise of 0.9 is no opening; nor in a wide one a
    rise of 0.9 to below ``reopen_rows`` (3.0 -> 3.9 rows: a wall nearer than a branch's
    far wall); nor moving across a wide corridor (one side up 0.9, the other down)."""
    cfg = FollowerConfig()
    assert _feed(_corridor((2.6, 2.6), (3.5, 2.6)), cfg) == []
    assert _feed(_corridor((3.3, 3.0), (3.3, 3.9)), FollowerConfig(wide_rows=2.9)) == []
    assert _feed(_corridor((3.6, 3.6), (4.5, 2.8), metres=1.0), cfg) == []
    # a branch's full rise opens as before, wide corridor or not
    assert [e.kind for e in _feed(_corridor((2.6, 2.6), (4.2, 2.6)), cfg)] == ["open", "close"]
