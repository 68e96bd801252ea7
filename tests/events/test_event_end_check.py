"""Phase 9: an end from the TTC is checked by a short drive before the robot stops.

On event frames the filtered time to contact dips 4-10 m before a wall as deep and as
long as at a true end 1-2 m out (an edge entering the view, a light's mirror image in a
glass door), and then recovers; the robot turned round at such dips (mixed-lights,
distractor, glass-door, t-junction). With ``end_check_m`` > 0 an end or obstacle from the
TTC ratio is checked over a short straight drive: cancelled if the filtered TTC is back
at ``end_check_ratio`` of the corridor's and the view's texture is not a near wall's
(``end_check_texture``), a stop as before if it stays low. A view of a near wall's texture
at the dip is an end at once, without a check.

Tables of percepts (the filtered TTC given, frames of a plain grey view): homing down a
corridor whose TTC reads 300 frames for 5 s, then a dip to 45 (ratio 0.15: the obstacle
test, below 0.2, holds after 6 frames) that lasts ``dip_frames``, then 300 again.
"""

from __future__ import annotations

import math

import numpy as np

from lowres_nav import Navigator
from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import HOMING, TURNING, Percepts

from .nav_helpers import homing_navigator

FPS = 30
CORRIDOR_TTC, DIP_TTC = 300.0, 45.0


def _drive(cfg, dip_frames: int, blank_at: int | None = None, texture: float = 0.2,
           texture_from: int = 0) -> list[tuple[str, str, float]]:
    """(mode, event, v) per frame until a turn starts or 3 s after the dip began;
    ``blank_at``: the view goes blank from this frame of the dip on; ``texture`` (1/px):
    the view's from frame ``texture_from`` of the dip on (0.2 before: a corridor's)."""
    nav, img = homing_navigator(cfg)
    out = []
    start = 5 * FPS
    for i in range(start + 3 * FPS):
        k = i - start
        tau = DIP_TTC if 0 <= k < dip_frames else CORRIDOR_TTC
        tex = 0.2 if k < texture_from else texture
        if blank_at is not None and k >= blank_at:
            tex = 0.0
        p = Percepts(img, 1.0 / FPS, 6.0, 6.0, 0, None, 0.3, tau, 15, 0, tex)
        mode, event, v, _, _ = nav.decide(p)
        out.append((mode, event, v))
        if mode == TURNING:
            break
    return out


def test_a_ttc_dip_that_recovers_is_not_an_end():
    cfg = event_navigator_config()
    assert cfg.end_check_m > 0.0
    run = _drive(cfg, dip_frames=12)
    events = [e for _, e, _ in run]
    assert "end_close_wall" in events and "end_cancelled" in events, events
    assert all(m != TURNING for m, _, _ in run)
    assert run[-1][0] == HOMING
    # the check drove on at v_homing for end_check_m
    i, j = events.index("end_close_wall"), events.index("end_cancelled")
    assert all(v == cfg.v_homing for _, _, v in run[i:j + 1])
    assert math.isclose((j - i) * cfg.v_homing / FPS, cfg.end_check_m, abs_tol=0.011)
    # without the check the dip is an end: the robot stops and turns
    assert _turns(cfg.replace(end_check_m=0.0), dip_frames=12)


def _turns(cfg, **kw) -> bool:
    return any(m == TURNING for m, _, _ in _drive(cfg, **kw))


def test_a_ttc_that_stays_low_is_still_an_end():
    cfg = event_navigator_config()
    run = _drive(cfg, dip_frames=3 * FPS)
    events = [e for _, e, _ in run]
    assert "end_reached" in events and "end_cancelled" not in events, events
    assert run[-1][0] == TURNING


def test_a_blank_view_during_the_check_stops_at_once():
    cfg = event_navigator_config()
    run = _drive(cfg, dip_frames=12, blank_at=8)
    events = [e for _, e, _ in run]
    assert "end_cancelled" not in events, events
    # the obstacle test held on the dip's sixth frame, the view went blank on its ninth
    assert events.index("end_reached") - events.index("end_close_wall") == 3
    assert run[-1][0] == TURNING


def test_a_view_of_little_texture_is_an_end_at_once_or_after_the_check():
    cfg = event_navigator_config()
    # event frames within 1 m of a wall have 0.05-0.06 per px of texture (crossings,
    # t-junction, night: their TTC read no expansion there and recovered)
    run = _drive(cfg, dip_frames=12, texture=0.06)  # a near wall's view at the dip
    events = [e for _, e, _ in run]
    assert "end_close_wall" in events and "end_cancelled" not in events, events
    assert "end_reached" not in events  # no check: it stops at once, as without one
    assert run[-1][0] == TURNING
    # a corridor's view at the dip, a wall's by the check's end: still an end
    run = _drive(cfg, dip_frames=12, texture=0.06, texture_from=12)
    events = [e for _, e, _ in run]
    assert "end_reached" in events and "end_cancelled" not in events, events
    assert run[-1][0] == TURNING
    assert not _turns(cfg, dip_frames=12, texture=0.12)  # a corridor's all along: cancelled


def test_a_near_wall_view_with_a_half_low_ttc_is_an_end():
    """Before crossings' start wall the event TTC read 0.2-0.5 of the corridor's (never 12
    frames at or below 0.25) while the view's texture fell to 0.05-0.06 per px."""
    cfg = event_navigator_config()
    assert cfg.end_wall_texture > 0.0

    def first_end(cfg) -> str | None:
        nav = Navigator(cfg.replace(kernel="numpy"))
        img = np.full((24, 32), 128, np.uint8)
        nav.mode, nav._started, nav._corridor_s = HOMING, True, 10.0
        nav.set_home(img)
        for i in range(8 * FPS):
            near = i >= 5 * FPS
            tau = (0.3 if i % 2 else 0.45) * CORRIDOR_TTC if near else CORRIDOR_TTC
            p = Percepts(img, 1.0 / FPS, 6.0, 6.0, 0, None, 0.3, tau, 15, 0,
                         0.055 if near else 0.2)
            event = nav.decide(p)[1]
            if event.startswith("end"):
                return event
        return None
    assert first_end(cfg) == "end_of_corridor"
    assert first_end(cfg.replace(end_wall_texture=0.0)) is None  # phase 8: drives on
