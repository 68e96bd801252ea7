"""The state machine driven from tables of percepts, and Navigator.step invariants."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lowres_nav import FrameRecord, Navigator, NavigatorConfig
from lowres_nav.navigator import (CENTERING, END_OF_CORRIDOR, HOMING, MODES, TURNING, WALL_STOP,
                                  Percepts)

IMG = np.full((24, 32), 100, np.uint8)
DT = 1 / 30


ABSOLUTE = NavigatorConfig(end_rule="absolute")  # the 2008 end and obstacle rules


def P(entropy=6.0, light_col=15.5, n_light=6, jeffrey=0.1, ttc=math.inf, ttc_frames=15,
      entropy_median=6.0, shift=0, texture=0.2):
    if light_col is None:
        n_light = 0
    return Percepts(IMG, DT, entropy, entropy_median, n_light, light_col, jeffrey, ttc,
                    ttc_frames, shift, texture)


def run(nav, rows):
    return [nav.decide(p) for p in rows]


def test_centering_steers_toward_lights_rep103():
    nav = Navigator(NavigatorConfig(light_smoothing=1.0))
    mode, _, v, omega, _ = nav.decide(P(light_col=25.0))  # lights right of centre
    assert mode == CENTERING and v > 0 and omega < 0  # turn right
    mode, _, v, omega, _ = nav.decide(P(light_col=5.0))
    assert omega > 0  # lights left: turn left
    assert nav.decide(P(light_col=15.5))[3] == pytest.approx(0.0)
    cfg = nav.config
    assert nav.decide(P(light_col=31.0))[3] == pytest.approx(
        max(-cfg.omega_max, -cfg.k_center * (31 - 15.5)))


def test_lights_lost_switches_to_homing_and_back():
    cfg = NavigatorConfig(homing_max_turn_rad=100.0)
    nav = Navigator(cfg)
    out = run(nav, [P()] * 3 + [P(light_col=None)] * cfg.lights_lost_frames)
    assert [o[0] for o in out[:-1]] == [CENTERING] * (len(out) - 1)
    assert out[-1][0] == HOMING and out[-1][1] == "lights_lost"
    # homing steers by the (EMA-smoothed) shift: +1 -> turn left
    a = cfg.homing_smoothing
    assert nav.decide(P(light_col=None, shift=1))[3] == pytest.approx(a * cfg.k_homing)
    for _ in range(60):
        omega = nav.decide(P(light_col=None, shift=1))[3]
    assert omega == pytest.approx(cfg.k_homing, rel=1e-3)
    for _ in range(60):
        omega = nav.decide(P(light_col=None, shift=-1))[3]
    assert omega == pytest.approx(-cfg.k_homing, rel=1e-3)
    # lights far to one side (a side corridor's) do not end homing
    side = run(nav, [P(light_col=15.5 + cfg.lights_found_col_px + 3)] * (cfg.lights_found_frames + 2))
    assert all(o[0] == HOMING for o in side)
    back = run(nav, [P()] * cfg.lights_found_frames)
    assert back[-1][0] == CENTERING and back[-1][1] == "lights_found"


def test_homing_never_steers_far_from_the_home_heading():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    run(nav, [P(light_col=None)] * (cfg.lights_lost_frames + 1))
    assert nav.mode == HOMING
    turned = 0.0
    for _ in range(300):  # the shift insists on turning left
        omega = nav.decide(P(light_col=None, shift=1))[3]
        turned += omega * DT
    assert cfg.homing_max_turn_rad <= turned <= cfg.homing_max_turn_rad + cfg.k_homing * DT + 1e-9
    assert omega == 0.0
    # turning back toward home is always allowed (once the smoothed shift changes sign)
    omegas = [nav.decide(P(light_col=None, shift=-1))[3] for _ in range(5)]
    assert min(omegas) < 0


def _settle_frames(cfg):
    """Frames of centred lights after min_corridor_s that settle the corridor's heading."""
    return int(cfg.corridor_settle_s / DT) + 2


def test_centering_never_turns_far_from_the_settled_corridor_heading():
    # a plain sum
    cfg = NavigatorConfig(light_smoothing=1.0, corridor_turn_memory_s=0.0)
    nav = Navigator(cfg)
    settle = int(cfg.min_corridor_s / DT) + 2
    free = [nav.decide(P(light_col=5.0))[3] for _ in range(settle)]  # lining up: not limited
    assert min(free) > 0.0
    run(nav, [P()] * _settle_frames(cfg))  # lined up: the lights centred, the heading settles
    turned = 0.0
    for _ in range(300):  # the next corridor's lights, far left, insist on turning left
        omega = nav.decide(P(light_col=5.0))[3]
        turned += omega * DT
    limit, frame = cfg.corridor_max_turn_rad, cfg.omega_max * DT  # the integral starts at
    assert limit - 3 * frame <= turned <= limit + frame + 1e-9  # the settling, +-frames
    assert omega == 0.0
    assert nav.decide(P(light_col=25.0))[3] < 0.0  # turning back is always allowed
    off = Navigator(NavigatorConfig(light_smoothing=1.0, corridor_max_turn_rad=0.0))
    assert all(off.decide(P(light_col=5.0))[3] > 0.0 for _ in range(settle + 300))


def test_corridor_turn_budget_does_not_count_the_line_up_then_lets_a_true_offset_be_centred():
    # after a turn back the line-up outlasts min_corridor_s (lights 6.5 px right for 1.5 s
    # more: 0.49 rad commanded), then the lights stay 3.5 px right (the robot off the
    # centre-line): centring must go on correcting it, and a swing once settled is blocked
    cfg = NavigatorConfig(light_smoothing=1.0)
    assert 1.5 + 3.0 < cfg.corridor_settle_max_s  # the line-up and the offset end before it
    line_up = [P(light_col=22.0)] * int((cfg.min_corridor_s + 1.5) / DT)
    offset = [P(light_col=19.0)] * int(3.0 / DT)
    for settle_s, blocked in ((cfg.corridor_settle_s, False), (0.0, True)):  # 0: the old rule
        nav = Navigator(NavigatorConfig(light_smoothing=1.0, corridor_settle_s=settle_s))
        lined = [r[3] for r in run(nav, line_up)]
        assert lined[0] < 0.0 and (lined[-1] == 0.0) is blocked  # the old rule counts it
        omegas = [r[3] for r in run(nav, offset)]
        assert (omegas[-1] == 0.0) is blocked
        if not blocked:
            assert omegas == pytest.approx([-cfg.k_center * 3.5] * len(offset))
    run(nav := Navigator(cfg), line_up + offset + [P()] * _settle_frames(cfg))
    turned = sum(nav.decide(P(light_col=5.0))[3] * DT for _ in range(int(5.0 / DT)))
    assert turned <= cfg.corridor_max_turn_rad + cfg.omega_max * DT + 1e-9


def test_corridor_turn_budget_counts_anyway_once_the_line_up_has_lasted_settle_max_s():
    cfg = NavigatorConfig(light_smoothing=1.0)
    nav = Navigator(cfg)
    run(nav, [P(light_col=5.0)] * int(cfg.min_corridor_s / DT))
    omegas = [nav.decide(P(light_col=5.0))[3] for _ in range(int(
        (cfg.corridor_settle_max_s + 2.0) / DT))]  # lights far left that never centre
    free = int(cfg.corridor_settle_max_s / DT) - 2
    assert min(omegas[:free]) > 0.0
    assert omegas[-1] == 0.0
    turned_after = sum(om * DT for om in omegas[free + 3:])
    assert turned_after <= cfg.corridor_max_turn_rad + 1e-9


def _settled(cfg):
    nav = Navigator(cfg)
    for _ in range(int(cfg.min_corridor_s / DT) + _settle_frames(cfg)):
        nav.decide(P())
    return nav


def test_corridor_turn_budget_forgets_slowly_a_swing_is_still_blocked():
    cfg = NavigatorConfig(light_smoothing=1.0)  # default memory
    assert cfg.corridor_turn_memory_s > 0.0
    nav = _settled(cfg)
    turned, first_block = 0.0, None
    for i in range(int(10.0 / DT)):  # the next corridor's lights far left for 10 s
        omega = nav.decide(P(light_col=5.0))[3]
        turned += omega * DT
        if omega == 0.0 and first_block is None:
            first_block = turned
    limit = cfg.corridor_max_turn_rad
    assert first_block is not None and first_block <= limit + cfg.omega_max * DT + 1e-9
    assert turned == first_block  # blocked for as long as they pull: nothing leaks meanwhile
    assert nav.decide(P(light_col=25.0))[3] < 0.0  # turning back is always allowed


def test_corridor_turn_budget_lets_a_wheel_bias_be_corrected():
    # a biased wheel makes centring command 10 mrad/s for a minute while the heading holds
    # (light 0.2 px left of centre): a plain sum reaches the 0.35 rad limit after 35 s and
    # clamps the centring; the forgetting sum settles at 0.01 * memory_s = 0.15 rad
    bias_col = 15.5 - 0.01 / NavigatorConfig().k_center
    for memory_s, clamped in ((15.0, False), (0.0, True)):
        nav = _settled(NavigatorConfig(light_smoothing=1.0, corridor_turn_memory_s=memory_s))
        omegas = [nav.decide(P(light_col=bias_col))[3] for _ in range(int(60.0 / DT))]
        assert (min(omegas) == 0.0) is clamped
        assert omegas[0] == pytest.approx(0.01)


def test_end_of_corridor_needs_divergence_and_short_ttc():
    cfg = ABSOLUTE
    nav = Navigator(cfg)
    warm = int(cfg.min_corridor_s / DT) + 1
    run(nav, [P()] * warm)
    short_ttc = 0.5 * cfg.end_ttc_s / DT  # frames
    # short TTC but the view has not changed: keep driving (collision TTC not reached)
    assert nav.decide(P(ttc=short_ttc + 0.6 * cfg.end_ttc_s / DT, jeffrey=0.1))[0] == CENTERING
    # changed view but far: keep driving
    assert nav.decide(P(ttc=3 * cfg.end_ttc_s / DT, jeffrey=2 * cfg.jeffrey_end))[0] == CENTERING
    mode, event, v, omega, end = nav.decide(P(ttc=0.9 * cfg.end_ttc_s / DT,
                                              jeffrey=2 * cfg.jeffrey_end))
    assert (mode, event, end, v, omega) == (END_OF_CORRIDOR, "end_of_corridor", True, 0.0, 0.0)
    # stands still, then turns left first (default)
    out = run(nav, [P()] * cfg.stop_frames)
    assert out[-1][0] == TURNING and all(o[2] == 0.0 for o in out)
    mode, _, v, omega, _ = nav.decide(P(light_col=None, entropy=3.0))
    assert mode == TURNING and v == 0.0 and omega == pytest.approx(cfg.turn_omega)


def test_end_not_declared_right_after_corridor_start():
    cfg = ABSOLUTE
    nav = Navigator(cfg)
    mode, *_ = nav.decide(P(ttc=0.5 * cfg.end_ttc_s / DT, jeffrey=5.0))
    assert mode == CENTERING


def test_receding_ttc_never_ends_corridor():
    nav = Navigator()
    run(nav, [P()] * 100)
    assert nav.decide(P(ttc=-10.0, jeffrey=5.0))[0] == CENTERING


def test_sharp_entropy_drop_means_wall_stop():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    run(nav, [P()] * 10)
    mode, event, v, omega, end = nav.decide(P(entropy=6.0 - cfg.entropy_drop_bits - 0.1))
    assert mode == WALL_STOP and event == "wall_entropy" and v == 0.0 and not end
    nav2 = Navigator(cfg)
    assert nav2.decide(P(entropy=6.0 - 0.5 * cfg.entropy_drop_bits))[0] == CENTERING
    nav3 = Navigator(cfg)  # a blank view is a wall even without history
    assert nav3.decide(P(entropy=0.2, entropy_median=math.nan))[0] == WALL_STOP


def test_blank_wall_after_a_corridor_is_its_end():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    run(nav, [P()] * int(cfg.min_corridor_s / DT + 2))
    mode, event, v, omega, end = nav.decide(P(entropy=6.0 - cfg.entropy_drop_bits - 0.1))
    assert (mode, event, end, v) == (END_OF_CORRIDOR, "end_blank_wall", True, 0.0)
    out = run(nav, [P(light_col=None, entropy=1.0)] * cfg.stop_frames)
    assert out[-1][0] == TURNING


def test_very_short_ttc_with_a_poor_view_stops():
    cfg = ABSOLUTE
    poor = cfg.entropy_high - 0.5
    nav = Navigator(cfg)
    nav.decide(P())
    mode, event, *_ = nav.decide(P(ttc=0.5 * cfg.collision_ttc_s / DT, jeffrey=0.0,
                                   entropy=poor, entropy_median=poor))
    assert mode == WALL_STOP and event == "wall_ttc"
    # not before the filter is full, and not in a rich corridor view (corridor TTC reads short)
    nav = Navigator(cfg)
    nav.decide(P())
    assert nav.decide(P(ttc=0.5 * cfg.collision_ttc_s / DT, ttc_frames=3, entropy=poor,
                        entropy_median=poor))[0] == CENTERING
    assert nav.decide(P(ttc=0.5 * cfg.collision_ttc_s / DT))[0] == CENTERING
    # after a driven corridor the same signature is the corridor's end
    nav = Navigator(cfg)
    run(nav, [P()] * int(cfg.min_corridor_s / DT + 2))
    mode, event, v, omega, end = nav.decide(P(ttc=0.5 * cfg.collision_ttc_s / DT, jeffrey=0.5,
                                              entropy=poor, entropy_median=poor))
    assert (mode, event, end) == (END_OF_CORRIDOR, "end_close_wall", True)


def _corridor(nav, ttc_s=7.5, seconds=4.0):
    """Drive a corridor whose own filtered TTC reads ``ttc_s``."""
    run(nav, [P(ttc=ttc_s / DT)] * int(seconds / DT))


def _end_after(nav, ttc, jeffrey=0.1, limit=20):
    """Frames of a constant filtered TTC until the end is declared (None: never)."""
    for k in range(limit):
        if nav.decide(P(ttc=ttc, jeffrey=jeffrey))[0] == END_OF_CORRIDOR:
            return k + 1
    return None


def test_relative_end_is_a_ttc_well_below_the_corridor_s_own_at_any_speed():
    for speed in (1.0, 2.0):  # the same corridor driven at 0.4 and 0.8 m/s
        cfg = NavigatorConfig()
        nav = Navigator(cfg)
        _corridor(nav, ttc_s=7.5 / speed)
        corridor = 7.5 / speed / DT
        assert nav._corridor_ttc == pytest.approx(corridor)
        # above end_ttc_ratio: never; below it, after end_confirm_frames in a row, whatever
        # the divergence (auto-exposure can keep an end wall's histogram like the corridor's)
        assert _end_after(nav, (cfg.end_ttc_ratio + 0.05) * corridor) is None
        assert _end_after(nav, (cfg.end_ttc_ratio - 0.05) * corridor) == cfg.end_confirm_frames


def test_relative_end_needs_consecutive_frames():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    _corridor(nav)
    corridor = 7.5 / DT
    for _ in range(10):  # a dip that does not last is noise
        run(nav, [P(ttc=0.3 * corridor)] * (cfg.end_confirm_frames - 1) + [P(ttc=corridor)])
        assert nav.mode == CENTERING


def test_end_seen_from_afar_is_approached_then_stopped_at():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    _corridor(nav)
    corridor = 7.5 / DT
    _end_after(nav, 0.3 * corridor)
    assert nav.mode == END_OF_CORRIDOR
    # drives on straight at v_homing for end_approach_m, then stands still, then turns
    frames = int(round(cfg.end_approach_m / (cfg.v_homing * DT)))
    out = run(nav, [P(ttc=0.3 * corridor)] * frames)
    assert all((o[0], o[2], o[3]) == (END_OF_CORRIDOR, cfg.v_homing, 0.0) for o in out[:-1])
    assert (out[-1][1], out[-1][2]) == ("end_reached", 0.0)
    out = run(nav, [P()] * cfg.stop_frames)
    assert all(o[2] == 0.0 for o in out) and out[-1][0] == TURNING


@pytest.mark.parametrize("last", ["blank", "close", "safety"])
def test_the_approach_stops_early_for_a_blank_view_or_a_wall_close_ahead(last):
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    _corridor(nav)
    corridor = 7.5 / DT
    _end_after(nav, 0.3 * corridor)
    frame = {"blank": P(texture=0.01), "close": P(ttc=0.9 * cfg.collision_ttc_ratio * corridor),
             "safety": P(ttc=0.9 * cfg.safety_ttc_s / DT)}[last]
    mode, event, v, *_ = nav.decide(frame)
    assert (mode, event, v) == (END_OF_CORRIDOR, "end_reached", 0.0)


def test_the_2008_rule_stops_at_once():
    cfg = ABSOLUTE
    nav = Navigator(cfg)
    run(nav, [P()] * int(cfg.min_corridor_s / DT + 2))
    out = nav.decide(P(ttc=0.5 * cfg.end_ttc_s / DT, jeffrey=2 * cfg.jeffrey_end))
    assert (out[0], out[2]) == (END_OF_CORRIDOR, 0.0)
    assert nav.decide(P())[2] == 0.0


def test_corridor_ttc_ignores_spikes_and_the_approach():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    _corridor(nav, seconds=10.0)
    corridor = 7.5 / DT
    # spikes: one frame in ten, at random, reads a huge TTC; the baseline does not move
    spikes = np.random.default_rng(1).random(300) < 0.1
    run(nav, [P(ttc=50 * corridor if spike else corridor) for spike in spikes])
    assert nav._corridor_ttc == pytest.approx(corridor)
    # an approach: 4 s of falling TTC barely lowers it, so the end is still seen
    falling = np.linspace(corridor, 0.4 * corridor, int(4 / DT))
    out = run(nav, [P(ttc=float(t)) for t in falling])
    assert nav._corridor_ttc > 0.85 * corridor
    assert all(o[0] == CENTERING for o in out)
    assert _end_after(nav, 0.3 * corridor) == cfg.end_confirm_frames


def test_relative_obstacle_and_the_absolute_safety_net():
    cfg = NavigatorConfig(min_corridor_s=10.0)  # a corridor not yet driven far: a wall stop
    nav = Navigator(cfg)
    _corridor(nav)
    assert nav.decide(P(ttc=(cfg.collision_ttc_ratio + 0.05) * 7.5 / DT))[0] == CENTERING
    mode, event, *_ = nav.decide(P(ttc=(cfg.collision_ttc_ratio - 0.05) * 7.5 / DT))
    assert (mode, event) == (WALL_STOP, "wall_ttc")
    # before the corridor's TTC is known only the safety net stops, but always
    nav = Navigator(cfg)
    nav.decide(P())
    assert nav.decide(P(ttc=1.5 * cfg.safety_ttc_s / DT))[0] == CENTERING
    mode, event, *_ = nav.decide(P(ttc=0.8 * cfg.safety_ttc_s / DT))
    assert (mode, event) == (WALL_STOP, "wall_ttc")


def test_a_blank_view_by_texture_is_a_wall():
    """Real blank walls keep a high histogram entropy (shading) but have no texture."""
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    run(nav, [P()] * 10)
    assert nav.decide(P(texture=cfg.blank_texture + 0.01))[0] == CENTERING
    mode, event, *_ = nav.decide(P(entropy=6.3, texture=cfg.blank_texture - 0.01))
    assert (mode, event) == (WALL_STOP, "wall_entropy")
    nav = Navigator(cfg)  # the first view: a blank wall is not a corridor
    assert nav.decide(P(light_col=None, entropy=6.3, texture=0.02))[1] == "start_not_corridor"


def test_start_facing_a_poor_view_searches_first():
    cfg = NavigatorConfig()
    nav = Navigator(cfg)
    mode, event, v, *_ = nav.decide(P(light_col=None, entropy=cfg.entropy_high - 1))
    assert (mode, event, v) == (WALL_STOP, "start_not_corridor", 0.0)
    nav = Navigator(cfg)  # lights visible: drive even if the view is plain (textureless corridor)
    assert nav.decide(P(entropy=cfg.entropy_high - 1, entropy_median=math.nan))[0] == CENTERING


def _turning_nav(cfg):
    nav = Navigator(cfg)
    run(nav, [P()] * 10)
    nav.decide(P(entropy=0.5))  # wall stop
    out = run(nav, [P(light_col=None, entropy=3.0)] * cfg.stop_frames)
    assert out[-1][0] == TURNING
    return nav


def test_turn_accepts_new_corridor_only_after_min_angle():
    cfg = NavigatorConfig()
    nav = _turning_nav(cfg)
    # lights centred immediately: too early (the corridor we are leaving)
    for _ in range(3):
        assert nav.decide(P())[0] == TURNING
    frames_needed = int(cfg.turn_min_rad / (cfg.turn_omega * DT)) + 2
    for _ in range(frames_needed):
        assert nav.decide(P(light_col=None, entropy=3.0))[0] == TURNING
    out = run(nav, [P(entropy=cfg.entropy_high + 0.5)] * cfg.turn_accept_frames)
    assert out[-1][0] == CENTERING and out[-1][1] == "corridor_found"


def test_turn_rejects_low_entropy_or_off_centre_lights():
    cfg = NavigatorConfig()
    nav = _turning_nav(cfg)
    n = int(cfg.turn_min_rad / (cfg.turn_omega * DT)) + 2
    run(nav, [P(light_col=None, entropy=3.0)] * n)
    for _ in range(5):
        assert nav.decide(P(entropy=cfg.entropy_high - 0.5))[0] == TURNING
        assert nav.decide(P(light_col=15.5 + cfg.turn_accept_col_px + 2,
                            entropy=cfg.entropy_high + 1))[0] == TURNING


@pytest.mark.parametrize("first", ["left", "right"])
def test_turn_search_order_and_fallback(first):
    cfg = ABSOLUTE.replace(turn_first=first, stop_frames=1)
    nav = Navigator(cfg)
    run(nav, [P()] * int(cfg.min_corridor_s / DT + 2))
    assert nav.decide(P(ttc=1.0, jeffrey=5.0))[0] == END_OF_CORRIDOR
    nav.decide(P())
    sign = 1.0 if first == "left" else -1.0
    omegas, angle, modes = [], 0.0, []
    for _ in range(2000):
        mode, event, v, omega, _ = nav.decide(P(light_col=None, entropy=2.0))
        modes.append(mode)
        if mode != TURNING:
            break
        omegas.append(omega)
        angle += omega * DT
    assert omegas[1] == pytest.approx(sign * cfg.turn_omega)
    # searched one side, then the other, then turned around (nothing found)
    assert max(sign * np.cumsum(omegas) * DT) >= cfg.turn_search_rad - 0.05
    assert min(sign * np.cumsum(omegas) * DT) <= -cfg.turn_search_rad + 0.05
    assert modes[-1] == HOMING
    assert abs(angle) == pytest.approx(math.pi, abs=0.1)


def test_wall_stop_turns_toward_open_side():
    img = np.zeros((24, 32), np.uint8)
    img[:, 16:] = np.arange(16 * 24, dtype=np.uint8).reshape(24, 16) * 2  # rich right half
    assert Navigator._open_side(img) == -1.0
    assert Navigator._open_side(img[:, ::-1].copy()) == 1.0


# ------------------------------------------------------------------ step()
def test_step_record_fields_and_types(rng):
    nav = Navigator()
    rec = None
    for i in range(20):
        rec = nav.step(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), i / 30)
    assert isinstance(rec, FrameRecord)
    assert rec.index == 19 and rec.t == pytest.approx(19 / 30)
    assert rec.mode in MODES
    assert len(rec.as_row()) == len(FrameRecord.fields())
    assert "ttc_median" in FrameRecord.fields() and "saliency_left" in FrameRecord.fields()
    assert rec.step_us > 0
    with pytest.raises(AttributeError):
        rec.v = 3.0  # type: ignore[misc]


@pytest.mark.parametrize("value", [0, 255, 128])
def test_constant_frames_give_finite_percepts(value, recwarn):
    nav = Navigator()
    for i in range(30):
        rec = nav.step(np.full((240, 320), value, np.uint8), i / 30)
        assert rec.entropy == 0.0 and rec.ttc == math.inf
        assert math.isfinite(rec.v) and math.isfinite(rec.omega)
        assert rec.mode in (WALL_STOP, TURNING, HOMING)
    assert len(recwarn) == 0


@settings(max_examples=40, deadline=None)
@given(st.lists(arrays(np.uint8, (24, 32)), min_size=1, max_size=25),
       st.sampled_from(["left", "right"]))
def test_commands_always_finite_and_within_limits(frames, first):
    cfg = NavigatorConfig(turn_first=first)
    nav = Navigator(cfg)
    lim = max(cfg.omega_max, cfg.turn_omega)
    for i, f in enumerate(frames):
        rec = nav.step(f, i / 30)
        assert math.isfinite(rec.v) and math.isfinite(rec.omega)
        assert 0.0 <= rec.v <= max(cfg.v_cruise, cfg.v_homing)
        assert abs(rec.omega) <= lim + 1e-12
        assert rec.mode in MODES and not math.isnan(rec.ttc_median)


def test_reset_restarts_indices(rng):
    nav = Navigator()
    f = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    nav.step(f, 0.0)
    nav.step(f, 0.1)
    nav.reset()
    assert nav.step(f, 0.0).index == 0


@pytest.mark.parametrize("thesis", [False, True], ids=["defaults", "2008-method"])
def test_step_percepts_equal_the_public_functions(rng, thesis):
    from lowres_nav import downsample, metrics

    cfg = NavigatorConfig(light_detector="threshold", ttc_method="axis") if thesis else \
        NavigatorConfig()
    nav = Navigator(cfg)
    frames = [cv2_blur(rng.integers(0, 256, (120, 160), dtype=np.uint8)) for _ in range(3)]
    recs = [nav.step(f, i / 30) for i, f in enumerate(frames)]
    imgs = [downsample(f) for f in frames]
    r = recs[2]
    assert r.entropy == pytest.approx(metrics.entropy(metrics.histogram(imgs[2])))
    assert r.jeffrey == pytest.approx(
        metrics.jeffrey_divergence(metrics.histogram(imgs[2]), metrics.histogram(imgs[0])))
    sad = metrics.homing_sad(imgs[2][:, 8:24], imgs[0][:, 8:24])  # homing_width 0.5
    assert (r.sad_minus, r.sad_zero, r.sad_plus) == pytest.approx(tuple(sad))
    if thesis:
        assert r.ttc == pytest.approx(metrics.time_to_contact(imgs[1], imgs[2]))
        cols = metrics.ceiling_light_pixels(imgs[2], cfg.light_threshold)
        n, lc = cols.size, (float(cols.mean()) if cols.size else None)
    else:
        # against the frame ttc_baseline_frames back (here only two are), on the central region
        assert r.ttc == pytest.approx(2 * metrics.time_to_contact_foe(
            imgs[0], imgs[2], region=cfg.ttc_region)[0])
        n, lc = metrics.peak_light_stats(imgs[2], threshold=cfg.light_threshold)
    assert r.light_pixels == n
    assert (r.light_col is None and lc is None) or r.light_col == pytest.approx(lc)
    gl = [metrics.gradient_histogram(im[:, :5], cfg.grad_bins, cfg.grad_bin_width) for im in imgs]
    gr = [metrics.gradient_histogram(im[:, -5:], cfg.grad_bins, cfg.grad_bin_width) for im in imgs]
    assert r.grad_entropy_left == pytest.approx(metrics.entropy(gl[2]))
    assert r.grad_entropy_right == pytest.approx(metrics.entropy(gr[2]))
    assert r.grad_jeffrey_left == pytest.approx(metrics.jeffrey_divergence(gl[2], gl[1]))
    assert r.grad_jeffrey_right == pytest.approx(metrics.jeffrey_divergence(gr[2], gr[1]))


def cv2_blur(img):
    import cv2

    return cv2.GaussianBlur(img, (5, 5), 1.5)


@settings(max_examples=200, deadline=None)
@given(st.floats(0, 6), st.floats(0, 5))
def test_fast_saliency_equals_the_reference(x, y):
    from lowres_nav.saliency import make_saliency, saliency

    cfg = NavigatorConfig()
    args = (cfg.grad_bins, cfg.saliency_y_scale, cfg.saliency_sigma_x, cfg.saliency_sigma_y)
    assert make_saliency(*args)(x, y) == pytest.approx(saliency(x, y, *args), rel=1e-12)
