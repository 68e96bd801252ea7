"""The end check with a ceiling light passing overhead (``end_check_lit_m``).

Traced on the event suite (docs/events.md, "The suite with an event camera", tenth
session): ``offset-row`` seed 0 (10.8 m from the wall) and ``straight`` seed 0 (6.3 m)
stopped on the obstacle test (the filtered TTC at 0.15-0.2 of the corridor's for 6 frames)
while a ceiling light close ahead moved out through the top of the view. A light a few
metres ahead is the nearest thing an event frame sees and its own expansion held the TTC at
0.4-0.6 of the corridor's over the whole 0.25 m check (``offset-row``), or took the view's
texture with it as it left (0.18 to 0.08 per px, under ``end_check_texture``:
``straight``): the check did not cancel either. With ``end_check_lit_m`` > 0 the check's
distance and its TTC ratios count from the last frame with lights in view, and a check that
saw lights ends with the view judged clear (a light is in view only while more than ~3 m
ahead), for at most ``end_check_lit_m`` of driving.

Tables of percepts (the filtered TTC given, frames of a plain grey view): homing down a
corridor whose TTC reads 300 frames for 5 s with a light in view, a dip to 45 (ratio 0.15,
the obstacle test holds after 6 frames), then the check's frames.
"""

from __future__ import annotations

from lowres_nav.events.tuning import event_navigator_config
from lowres_nav.navigator import END_OF_CORRIDOR, TURNING, Percepts

from .nav_helpers import homing_navigator

FPS = 30
CORRIDOR_TTC = 300.0


def _run(cfg, lit_frames: int, lit_ttc: float, after_ttc: float, after_texture: float = 0.08,
         dip_frames: int = 8) -> list[tuple[str, str, float]]:
    """(mode, event, v) per frame until a turn starts or 6 s after the dip began. The dip
    (TTC 45) and the corridor before it have a light in view; after the dip the light stays
    in view ``lit_frames`` frames with the TTC at ``lit_ttc``, then leaves: the TTC reads
    ``after_ttc`` and the texture ``after_texture`` (1/px; 0.2 before)."""
    nav, img = homing_navigator(cfg)
    out = []
    start = 5 * FPS
    for i in range(start + 6 * FPS):
        k = i - start
        if k < 0:
            tau, n_light, tex = CORRIDOR_TTC, 4, 0.2
        elif k < dip_frames:
            tau, n_light, tex = 45.0, 4, 0.2
        elif k < dip_frames + lit_frames:
            tau, n_light, tex = lit_ttc, 4, 0.2
        else:
            tau, n_light, tex = after_ttc, 0, after_texture
        p = Percepts(img, 1.0 / FPS, 6.0, 6.0, n_light, 15.5 if n_light else None, 0.3, tau,
                     15, 0, tex)
        mode, event, v, _, _ = nav.decide(p)
        out.append((mode, event, v))
        if mode == TURNING:
            break
    return out


def _events(run) -> list[str]:
    return [e for _, e, _ in run if e]


def test_a_light_leaving_the_view_during_the_check_does_not_end_the_corridor():
    cfg = event_navigator_config()
    assert cfg.end_check_lit_m > 0.0 and cfg.wall_event_light_check
    # straight seed 0: the TTC recovers once the light has gone, the texture went with it
    run = _run(cfg, lit_frames=20, lit_ttc=0.45 * CORRIDOR_TTC, after_ttc=CORRIDOR_TTC)
    events = _events(run)
    assert "end_close_wall" in events and "end_cancelled" in events, events
    assert "end_reached" not in events and all(m != TURNING for m, _, _ in run)
    # the check counted its end_check_m from the light's last frame: it drove on
    i, j = [e for _, e, _ in run].index("end_close_wall"), [e for _, e, _ in run].index(
        "end_cancelled")
    lit_end = cfg.v_homing * (8 - 6 + 20) / FPS  # the dip's last 2 frames and 20 lit ones
    assert (j - i) * cfg.v_homing / FPS >= lit_end + cfg.end_check_m - 0.011
    # the rule off (the ninth session's check): the low TTC under the light and the
    # textureless view after it make the same dip an end
    events = _events(_run(cfg.replace(end_check_lit_m=0.0), lit_frames=20,
                          lit_ttc=0.45 * CORRIDOR_TTC, after_ttc=CORRIDOR_TTC))
    assert "end_reached" in events and "end_cancelled" not in events, events


def test_a_light_in_view_all_through_the_check_ends_it_cancelled_after_end_check_lit_m():
    cfg = event_navigator_config()
    # offset-row seed 0: the TTC held at 0.42-0.59 of the corridor's under the light
    run = _run(cfg, lit_frames=10 * FPS, lit_ttc=0.45 * CORRIDOR_TTC, after_ttc=CORRIDOR_TTC)
    events = [e for _, e, _ in run]
    i, j = events.index("end_close_wall"), events.index("end_cancelled")
    assert abs((j - i) * cfg.v_homing / FPS - cfg.end_check_lit_m) <= 0.011
    assert all(m == END_OF_CORRIDOR and v == cfg.v_homing for m, _, v in run[i:j])
    old = _events(_run(cfg.replace(end_check_lit_m=0.0), lit_frames=10 * FPS,
                       lit_ttc=0.45 * CORRIDOR_TTC, after_ttc=CORRIDOR_TTC))
    assert "end_reached" in old and "end_cancelled" not in old, old


def test_a_ttc_that_stays_low_after_the_light_has_gone_is_still_an_end():
    cfg = event_navigator_config()
    run = _run(cfg, lit_frames=10, lit_ttc=0.45 * CORRIDOR_TTC, after_ttc=0.3 * CORRIDOR_TTC)
    events = _events(run)
    assert "end_reached" in events and "end_cancelled" not in events, events
    assert run[-1][0] == TURNING


def test_the_safety_ttc_stops_the_check_at_once_under_a_light():
    cfg = event_navigator_config()
    # a TTC of 20 frames (0.67 s at 30 Hz) is under safety_ttc_s whatever is in view
    assert 20.0 / FPS <= cfg.safety_ttc_s
    run = _run(cfg, lit_frames=10 * FPS, lit_ttc=20.0, after_ttc=CORRIDOR_TTC)
    events = [e for _, e, _ in run]
    assert "end_cancelled" not in events
    # declared on the dip's 6th frame; the safety TTC stops the check on its first frame of it
    i = events.index("end_close_wall")
    assert events.index("end_reached") == i + 3 == 5 * FPS + 8
