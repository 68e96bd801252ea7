"""A far wall's weak floor step (count13): the floor ahead at a one-sided centre and in a
look counts a column whose step is under the usual 0.2 (log grey) but high in the image,
on constructed frames and a scripted navigator, and on rendered looks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav import metrics
from lowres_nav.network.follower import FollowerConfig
from lowres_nav.network.percepts import floor_ahead
from lowres_nav.sim.render import Renderer
from lowres_nav.sim.world import load_world

from .test_follower_rules import Drive, _approach_with_left_opening, frame


def weak_frame(rows: int = 5, step: float = 0.15, wall: float = 150.0) -> np.ndarray:
    """The corridor frame with a weak floor step in the centre: ``rows`` rows of floor
    under a far wall whose foot steps by ``step`` (log grey); the side strips as usual."""
    img = frame(ahead=0, wall=wall).astype(np.float32)
    img[24 - rows:, 5:27] = wall * math.exp(-step)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_floor_ahead_counts_a_weak_step_high_up_only_with_weak_step():
    far = weak_frame(rows=5, step=0.15)
    assert not floor_ahead(far) > 2.5  # the usual reading: no step, a wall
    assert floor_ahead(far, weak_step=0.14) == 5.0
    near = weak_frame(rows=2, step=0.15)  # low in the image: a near wall's foot
    assert math.isnan(floor_ahead(near, weak_step=0.14))
    faint = weak_frame(rows=5, step=0.1)  # under weak_step: not a step
    assert math.isnan(floor_ahead(faint, weak_step=0.14))
    strong = frame(ahead=5)  # a usual step is read as before
    assert floor_ahead(strong, weak_step=0.14) == floor_ahead(strong) == 5.0


def _forward_at_one_sided_centre(cfg: FollowerConfig) -> Drive:
    """A "forward" at a one-sided opening whose corridor goes on behind a weak far step
    (annex-2 s0's T J5: 2.5 rows ahead at its centre); the look finds the branch."""
    d = Drive(["forward", "left"], cfg)
    _approach_with_left_opening(d)
    d.drive(3.5, weak_frame())  # past the opening to its centre and beyond
    if d.f.state in ("turn", "peek", "align"):
        th0 = d.th
        for _ in range(1500):
            dth = math.remainder(d.th - th0, 2 * math.pi)
            d.step(frame(ahead=6) if abs(dth - math.pi / 2) < 0.1 else weak_frame())
            if d.nav.resumed:
                break
    return d


def test_a_one_sided_centre_with_a_weak_far_step_ahead_is_looked_at():
    """Off (centre_weak_step = 0, the old reading) the centre's floor ahead reads no floor
    and the junction is dropped as a corner, the "forward" unused; on, it is looked at
    and the branch uses it."""
    old = _forward_at_one_sided_centre(FollowerConfig(centre_weak_step=0.0))
    assert old.f.taken == [] and not any(e.get("junction") == "peeked"
                                         for e in old.f.events)
    new = _forward_at_one_sided_centre(FollowerConfig())
    assert new.f.taken == ["forward"]
    assert any(e.get("junction") == "peeked" and e.get("peek") == "left"
               for e in new.f.events)


@pytest.fixture(scope="module")
def xhall_looks():
    """Working images of count13-xhall (a 2.3 m hall, light floor): standing at the X's
    and the first T's centre (and 0.25 m off it) facing each branch, and facing the T's
    wall (south at x = 12)."""
    r = Renderer(load_world("count13-xhall"), camera="webcam", seed=0)

    def view(x: float, y: float, th: float) -> np.ndarray:
        for _ in range(6):  # a look stands 6 frames: the exposure settles
            f = r.render(x, y, th)
        return metrics.downsample(f)

    branches = [view(x, y, th) for x, y, th in
                [(6.0, 0.0, math.pi / 2), (6.0, 0.0, -math.pi / 2), (6.0, 0.25, -math.pi / 2),
                 (12.0, 0.0, math.pi / 2), (12.0, -0.25, math.pi / 2),
                 (11.6, -0.25, math.pi / 2)]]
    walls = [view(x, y, -math.pi / 2) for x, y in [(12.0, 0.0), (12.0, 0.25), (11.6, 0.0)]]
    return branches, walls


def _look(img: np.ndarray, cfg: FollowerConfig) -> float:
    """floor_ahead as the follower's look reads it (step: state "peek")."""
    return floor_ahead(img, **cfg.look_reading())


def test_a_look_into_a_branch_off_a_light_floor_counts_its_weak_far_step(xhall_looks):
    """count13-xhall s1 (30d5662): the look into the T's branch read 3.75 rows, under the
    4.5 a "forward" needs, and the T went uncounted. With peek_weak_step every branch
    view reads a corridor for a "forward"; off, some do not; a wall is a wall either way."""
    branches, walls = xhall_looks
    on, off = FollowerConfig(), FollowerConfig(peek_weak_step=0.0)
    assert all(_look(img, on) > on.peek_forward_rows for img in branches)
    assert any(not _look(img, off) > off.peek_forward_rows for img in branches)
    for img in walls:
        assert not _look(img, on) > on.peek_open_rows
        assert not _look(img, off) > off.peek_open_rows
