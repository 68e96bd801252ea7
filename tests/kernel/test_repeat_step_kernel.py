"""The compiled repeat step (lowres_nav.kernel._repeat_step_jit) against the Python
RepeatController.step it mirrors.

Both are fed the same correlations (the compiled matcher's, tested against match.py in
test_repeat_kernel.py), so the state update is compared alone, and it is **equal**: every
field of every record (bar the step's own time), the filter state and the PI's, bit for
bit (NaN where NaN), on random routes, frames, odometry and configurations and over a
whole closed-loop simulator repeat.
"""

from __future__ import annotations

import csv
import math
from dataclasses import astuple, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("numba", reason="numba is not installed (the [fast] extra): "
                                    "the compiled repeat step cannot be tested")

from firmware_bridge.base import Odometry  # noqa: E402
from lowres_nav.kernel import repeat as kernel_repeat  # noqa: E402
from lowres_nav.repeat import RepeatConfig, RepeatController, load_route  # noqa: E402
from lowres_nav.repeat.repeat import RepeatRecord  # noqa: E402

FIELDS = RepeatRecord.fields()[:-1]  # all but step_us


def _python_step(route, config=None):
    """A controller on the compiled matcher whose state update is the Python reference."""
    ctrl = RepeatController(route, config, kernel="numba")
    ctrl._fused = None
    ctrl.reset()
    return ctrl


def _same(a, b) -> bool:
    """Equal, NaN equal to NaN; flags, strings and indices of the same type too (the
    Python step leaves some numbers as numpy float64, a float subclass)."""
    if isinstance(a, (bool, str, int)) and not isinstance(a, float):
        return type(a) is type(b) and a == b
    return a == b or (math.isnan(a) and math.isnan(b))


def _assert_records_equal(ra, rb):
    for x, y in zip(ra, rb, strict=True):
        for name, u, v in zip(FIELDS, astuple(x), astuple(y)):
            assert _same(u, v), (x.index, name, u, v)


def _assert_state_equal(fused, ref):
    """The filters' state, and the scalars the compiled step keeps in its state array."""
    assert np.array_equal(fused.x, ref.x) and np.array_equal(fused.P, ref.P)
    assert np.array_equal(fused.lat_x, ref.lat_x) and np.array_equal(fused.lat_P, ref.lat_P)
    if not fused.finished:  # else synced when it finished, then the Python step's own
        fused._fused.sync(fused)
    for name in ("odom_m", "_lost_s", "_prev_t", "_prev_odo", "_ds_odo", "_dth_odo"):
        assert getattr(fused, name) == getattr(ref, name), name
    for name in ("integral", "p_term", "i_term", "output"):
        assert getattr(fused.pi, name) == getattr(ref.pi, name), name


def _frames(route, rng, n, lost_from=None):
    """Frames near the route's keyframes: a keyframe (walking along the route), shifted a
    few columns, with noise and a gain; now and then pure noise (a lost view), and only
    noise from frame ``lost_from`` on."""
    images = route.images
    out = []
    for i in range(n):
        if rng.random() < 0.1 or (lost_from is not None and i >= lost_from):
            out.append(rng.integers(0, 256, (24, 32), dtype=np.uint8))
            continue
        k = min(len(images) - 1, i * len(images) // n + int(rng.integers(-1, 2)))
        img = np.roll(images[max(k, 0)].astype(np.float64), int(rng.integers(-6, 7)), axis=1)
        img = img * rng.uniform(0.7, 1.2) + rng.normal(0.0, rng.uniform(0, 15), img.shape)
        out.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return out


def _odometry(rng, n, length):
    """A walk along x at about the route's pace with a heading wobble, odometry missing
    on some frames, sometimes standing still or stepping back; times with repeats."""
    odo, x, th, t = [], 0.0, 0.0, 0.0
    for _ in range(n):
        t += float(rng.choice([0.0, 1 / 30, 1 / 15], p=[0.05, 0.85, 0.1]))
        x += length / n * float(rng.choice([1.0, 0.0, -0.5, 2.0], p=[0.8, 0.1, 0.05, 0.05]))
        th += float(rng.normal(0.0, 0.02))
        odo.append((t, None if rng.random() < 0.05 else Odometry(t, x, 0.01 * th, th)))
    return odo


configs = st.builds(
    RepeatConfig, heading_correction=st.booleans(), along_correction=st.booleans(),
    lateral_correction=st.booleans(), estimate_scale=st.booleans(),
    correct_in_turns=st.booleans(), max_shift_px=st.integers(3, 10),
    patch_px=st.sampled_from([3, 5, 7]), kp=st.sampled_from([0.0, 4.0, 40.0]),
    ki=st.sampled_from([0.0, 0.5, 20.0]), lateral_deadband_m=st.sampled_from([0.0, 0.05]),
    window_min_m=st.sampled_from([0.2, 0.6]), lost_after_s=st.sampled_from([0.3, 2.0]),
    along_prior_weight=st.sampled_from([0.0, 0.02]))


def _run_both(seed, config, n_key, turns, n_frames, lost_from=None):
    rng = np.random.default_rng(seed)
    route = kernel_repeat.synthetic_route(rng, n_key, turns)
    fused = RepeatController(route, config, kernel="numba")
    ref = _python_step(route, config)
    assert fused._fused is not None and ref._fused is None
    frames = _frames(route, rng, n_frames, lost_from)
    steps = _odometry(rng, n_frames, 1.1 * route.route_length_m)
    ra, rb = [], []
    for f, (t, o) in zip(frames, steps):
        ra.append(fused.step(f, t, o))
        rb.append(ref.step(f, t, o))
    _assert_records_equal(ra, rb)
    _assert_state_equal(fused, ref)
    return ra


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), config=configs, n_key=st.integers(3, 20),
       turns=st.integers(0, 3))
def test_compiled_step_equals_python_step_on_random_inputs(seed, config, n_key, turns):
    _run_both(seed, config, n_key, turns, 90)


def test_random_inputs_reach_every_branch():
    """The random cases above are not vacuous: over these seeds the along update fires and
    is refused, the heading has estimates and has none, turns in place, the PI saturates,
    and both stops happen (after which the Python step takes over, on synced state)."""
    seen = {"update": 0, "no_update": 0, "yaw": 0, "no_yaw": 0, "turn": 0, "saturated": 0,
            "route end": 0, "lost": 0}
    for seed in range(12):
        cfg = RepeatConfig(kp=40.0, lost_after_s=0.5)
        recs = _run_both(seed, cfg, 12, 2, 120, lost_from=30 if seed % 3 == 0 else None)
        for r in recs:
            seen["update"] += r.along_update
            seen["no_update"] += not r.along_update
            seen["yaw"] += math.isfinite(r.yaw_error_rad)
            seen["no_yaw"] += not math.isfinite(r.yaw_error_rad)
            seen["turn"] += r.mode == "turn"
            seen["saturated"] += abs(r.omega - r.omega_replay) == cfg.omega_correction_max
        for r in recs:
            if r.finished:
                seen["route end" if r.finished == "route end" else "lost"] += 1
                break
    assert all(v > 0 for v in seen.values()), str(seen)


def test_views_and_reset():
    """ctrl.x, P, lat_x, lat_P read the compiled state; reset() starts it again."""
    route = kernel_repeat.synthetic_route(np.random.default_rng(3), 8, 1)
    ctrl = RepeatController(route, kernel="numba")
    first = [ctrl.step(f, i / 30, Odometry(i / 30, 0.03 * i, 0.0, 0.0))
             for i, f in enumerate(route.images)]
    rec = first[-1]
    assert ctrl.x[0] == rec.along_m and ctrl.x[1] == rec.scale
    assert ctrl.lat_x[1] == rec.lateral_m and math.sqrt(ctrl.P[0, 0]) == rec.along_sigma_m
    ctrl.reset()
    assert ctrl.x.tolist() == [0.0, 1.0] and ctrl.index == 0 and not ctrl.finished
    again = [ctrl.step(f, i / 30, Odometry(i / 30, 0.03 * i, 0.0, 0.0))
             for i, f in enumerate(route.images)]
    _assert_records_equal(first, again)


def test_votes_shift_stays_python():
    route = kernel_repeat.synthetic_route(np.random.default_rng(4), 6, 0)
    ctrl = RepeatController(route, RepeatConfig(shift_method="votes"), kernel="numba")
    assert ctrl._matcher is not None and ctrl._fused is None


def test_whole_repeat_on_route_frames_to_the_end(short_route):
    """Rendered frames along the teach, odometry 4 % long and turning slowly, past the
    route's end: every record equal, the stop included."""
    from lowres_nav.profile import _route_frames

    route = load_route(short_route, expect_size=(32, 24))
    frames = _route_frames(short_route, route, 150)
    per = route.route_length_m / len(frames)
    fused, ref = RepeatController(route, kernel="numba"), _python_step(route)
    ra, rb = [], []
    for i, f in enumerate(frames + frames[-20:]):
        o = Odometry(i / 30, 1.04 * i * per, 0.0, 0.002 * i)
        ra.append(fused.step(f, i / 30, o))
        rb.append(ref.step(f, i / 30, o))
    _assert_records_equal(ra, rb)
    assert sum(r.along_update for r in ra) > 20
    assert ra[-1].finished == "route end"


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return [{k: v for k, v in row.items() if k != "step_us"} for row in csv.DictReader(f)]


def test_closed_loop_repeat_compiled_step_equals_python(short_route, tmp_path, monkeypatch):
    """A closed-loop simulator repeat (0.1 m aside, 2 deg off, odometry 3 % long): each
    command moves the robot, so any difference would reach the next frames; the run's
    frames.csv is the same, row for row, and so is its summary."""
    from lowres_nav.repeat.sim import run_repeat_sim

    kw = dict(seed=1, start_offset=(0.0, 0.1, 2.0), odometry_scale=1.03, plot=False,
              kernel="numba")
    s_fused = run_repeat_sim("straight", short_route, tmp_path / "fused", **kw)
    monkeypatch.setattr(kernel_repeat, "RepeatStepKernel", lambda ctrl: None)
    s_ref = run_repeat_sim("straight", short_route, tmp_path / "python", **kw)
    rows_f, rows_p = _rows(tmp_path / "fused" / "frames.csv"), _rows(tmp_path / "python" / "frames.csv")
    assert len(rows_f) == len(rows_p) > 60
    assert rows_f == rows_p
    assert s_fused["repeat"]["completed"]
    assert s_fused["repeat"]["ate_rmse_m"] == s_ref["repeat"]["ate_rmse_m"]


def test_config_replace_keeps_equality():
    """Configurations the suite uses (corrections off) on one random route."""
    for corrections in ("full", "heading", "no-lateral", "replay"):
        cfg = replace(RepeatConfig.named(corrections), lost_after_s=1.0)
        _run_both(7, cfg, 10, 1, 60)


def test_profile_reports_the_repeat_step_by_stage(short_route, capsys):
    """`profile --repeat` reports the repeat step as it reports the navigator's: stages,
    stage-timer cost, tails; the step before it was compiled and the numpy controller
    in the same blocks."""
    from lowres_nav.cli import main
    from lowres_nav.profile import COMMAND_STAGE, run_repeat_profile
    from lowres_nav.repeat.repeat import KERNEL_STAGES, STEP_STAGES

    r = run_repeat_profile(short_route, frames=30)
    assert r["compiled_step"] and [s["stage"] for s in r["stages"]] == list(
        KERNEL_STAGES + (COMMAND_STAGE,))
    assert all(s["median_us"] > 0 for s in r["stages"])
    for key in ("python_filters_path", "numpy_path"):
        assert r[key]["median_us"] > 0 and r[key]["p999_us"] >= r[key]["p99_us"]
    r = run_repeat_profile(short_route, frames=12, kernel="numpy")
    assert [s["stage"] for s in r["stages"]] == list(STEP_STAGES + (COMMAND_STAGE,))
    assert "numpy_path" not in r and "python_filters_path" not in r
    assert main(["profile", "--repeat", str(short_route), "--frames", "12"]) == 0
    out = capsys.readouterr().out
    for words in ("matching and filters (compiled)", "compiled matcher, Python state update",
                  "python / kernel", "numpy / kernel", "stage timers change", "p99.9 us"):
        assert words in out
