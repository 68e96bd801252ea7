"""The compiled repeat matcher (lowres_nav.kernel.repeat) against the numpy reference
(lowres_nav.repeat.match).

Stated tolerances: the patch-normalised image is equal (``==``); the shift correlations
and each keyframe's best score agree to 1e-5 (both sum the dot products in float32, in
different orders); a whole closed-loop repeat in the simulator gives the same mode,
segment and best keyframe on every frame and the same commands to 1e-6.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lowres_nav import metrics
from lowres_nav.repeat.match import ShiftBank, normalise, shift_scores

from .frames import BUNDLED, bundled, corridor_views, noise, sequence_frames

pytest.importorskip("numba", reason="numba is not installed (the [fast] extra): "
                                    "the compiled matcher cannot be tested")

from lowres_nav.kernel import _repeat_jit as R  # noqa: E402
from lowres_nav.kernel.repeat import RepeatMatcher  # noqa: E402

TOL = 1e-5


def _reference(live_img, keys_img, lo, hi, patch, max_shift):
    keys = np.stack([normalise(k, patch).ravel() for k in keys_img])
    bank = ShiftBank(24, 32, max_shift)
    live = normalise(live_img, patch)
    scores = shift_scores(live, keys[lo:hi], (keys * keys)[lo:hi], bank)
    return live, scores, scores.max(axis=1)


def _route_images(n=12):
    frames = [metrics.downsample(f) for f in sequence_frames(bundled(BUNDLED[0]))]
    step = max(1, len(frames) // n)
    return np.stack(frames[::step][:n])


@settings(max_examples=60, deadline=None)
@given(img=st.one_of(noise, corridor_views()), patch=st.sampled_from([3, 5, 7, 9]))
def test_normalise_is_the_reference_bit_for_bit(img, patch):
    out = np.empty((24, 32), np.float32)
    R.normalise(img, patch, out)
    assert np.array_equal(out, normalise(img, patch))


def test_normalise_flat_and_extreme_frames():
    out = np.empty((24, 32), np.float32)
    for img in (np.zeros((24, 32), np.uint8), np.full((24, 32), 255, np.uint8),
                np.tile(np.array([0, 255], np.uint8), (24, 16))):
        R.normalise(img, 5, out)
        assert np.array_equal(out, normalise(img, 5))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_shift=st.integers(1, 14),
       patch=st.sampled_from([3, 5]), data=st.data())
def test_window_scores_on_random_frames(seed, max_shift, patch, data):
    rng = np.random.default_rng(seed)
    keys_img = rng.integers(0, 256, (9, 24, 32), dtype=np.uint8)
    live_img = keys_img[rng.integers(0, 9)] if seed % 2 else rng.integers(
        0, 256, (24, 32), dtype=np.uint8)
    lo = data.draw(st.integers(0, 8))
    hi = data.draw(st.integers(lo + 1, 9))
    m = RepeatMatcher(keys_img, patch, max_shift)
    scores, profile = m.match(live_img, lo, hi)
    live, ref, ref_profile = _reference(live_img, keys_img, lo, hi, patch, max_shift)
    assert np.array_equal(m.live, live)
    assert scores.shape == ref.shape
    np.testing.assert_allclose(scores, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(profile, ref_profile, rtol=0, atol=TOL)


def test_window_scores_on_route_frames_and_their_shifts():
    keys_img = _route_images()
    m = RepeatMatcher(keys_img, 5, 8)
    for i, live_img in enumerate(keys_img):
        for d in (-5, 0, 3):  # the same view moved d columns: the peak moves with it
            img = np.roll(live_img, d, axis=1)
            scores, profile = m.match(img, 0, len(keys_img))
            _, ref, ref_profile = _reference(img, keys_img, 0, len(keys_img), 5, 8)
            np.testing.assert_allclose(scores, ref, rtol=0, atol=TOL)
            np.testing.assert_allclose(profile, ref_profile, rtol=0, atol=TOL)
            assert int(np.argmax(scores[i])) == int(np.argmax(ref[i])) == d + 8


def test_flat_frame_scores_stay_finite():
    keys_img = _route_images(4)
    m = RepeatMatcher(keys_img, 5, 8)
    scores, _ = m.match(np.full((24, 32), 77, np.uint8), 0, 4)
    _, ref, _ = _reference(np.full((24, 32), 77, np.uint8), keys_img, 0, 4, 5, 8)
    assert np.isfinite(scores).all()
    np.testing.assert_allclose(scores, ref, rtol=0, atol=TOL)


def test_controller_picks_the_kernel(short_route, monkeypatch):
    import lowres_nav.kernel as kernel
    from lowres_nav.errors import ConfigError
    from lowres_nav.repeat import RepeatController, load_route

    route = load_route(short_route, expect_size=(32, 24))
    assert RepeatController(route).kernel == "numba"  # auto, numba installed
    assert RepeatController(route, kernel="numpy").kernel == "numpy"
    with pytest.raises(ConfigError, match="kernel"):
        RepeatController(route, kernel="cuda")
    from lowres_nav.repeat import RepeatConfig

    # a patch wider than the image: cv2.blur reflects more than once, the kernel does not
    assert RepeatController(route, RepeatConfig(patch_px=49), kernel="numba").kernel == "numpy"
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    ctrl = RepeatController(route)
    assert ctrl.kernel == "numpy" and ctrl.warm_up()["compile_or_load_s"] == 0.0
    with pytest.raises(ConfigError, match="needs numba"):
        RepeatController(route, kernel="numba")


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_repeat_on_the_same_frames_numba_equals_numpy(short_route):
    """Open loop: both controllers see the same frames (rendered along the teach) and the
    same odometry (3 % long, slowly turning): every frame's decisions are equal and the
    numbers agree to 1e-6 (measured: 3e-7 in score, 2e-8 rad/s in omega)."""
    from firmware_bridge.base import Odometry
    from lowres_nav.profile import _route_frames
    from lowres_nav.repeat import RepeatController, load_route

    route = load_route(short_route, expect_size=(32, 24))
    frames = _route_frames(short_route, route, 150)
    per = route.route_length_m / len(frames)
    recs = {}
    for k in ("numpy", "numba"):
        ctrl = RepeatController(route, kernel=k)
        recs[k] = [ctrl.step(f, i / 30, Odometry(i / 30, 1.03 * i * per, 0.0, 0.002 * i))
                   for i, f in enumerate(frames)]
    assert len(recs["numba"]) > 60
    for a, b in zip(recs["numpy"], recs["numba"]):
        for key in ("mode", "event", "segment", "match_keyframe", "along_update", "finished"):
            assert getattr(a, key) == getattr(b, key), (a.index, key)
        for key in ("v", "omega", "along_m", "match_score", "offset_px", "lateral_m"):
            x, y = getattr(a, key), getattr(b, key)
            assert (np.isnan(x) and np.isnan(y)) or abs(x - y) <= 1e-6, (a.index, key, x, y)


def test_closed_loop_repeat_numba_against_numpy(short_route, tmp_path):
    """Closed loop in the simulator: the command moves the robot, so the 1e-7 differences
    of the scores reach the next frames' poses and grow; the keyframes matched, the
    segments and the modes stay the same on every frame and the commands within
    2e-3 rad/s (measured: 1.0e-3 rad/s, v equal)."""
    from lowres_nav.repeat.sim import run_repeat_sim

    runs = {}
    for k in ("numpy", "numba"):
        s = run_repeat_sim("straight", short_route, tmp_path / k, seed=1,
                           start_offset=(0.0, 0.1, 2.0), plot=False, kernel=k)
        runs[k] = (s, _rows(tmp_path / k / "frames.csv"))
    (s_np, rows_np), (s_nb, rows_nb) = runs["numpy"], runs["numba"]
    assert len(rows_np) == len(rows_nb) > 60
    for a, b in zip(rows_np, rows_nb):
        for key in ("mode", "event", "segment", "match_keyframe", "finished"):
            assert a[key] == b[key], (a["index"], key)
        assert float(a["v"]) == pytest.approx(float(b["v"]), abs=1e-9)
        assert float(a["omega"]) == pytest.approx(float(b["omega"]), abs=2e-3), a["index"]
    r_np, r_nb = s_np["repeat"], s_nb["repeat"]
    assert r_np["completed"] and r_nb["completed"]
    assert r_nb["ate_rmse_m"] == pytest.approx(r_np["ate_rmse_m"], abs=2e-3)


def test_profile_times_both_controllers_in_one_run(short_route, capsys):
    from lowres_nav.cli import main
    from lowres_nav.profile import run_repeat_profile

    r = run_repeat_profile(short_route, frames=30)
    assert r["kernel"] == "numba" and r["numpy_path"]["median_us"] > 0
    assert np.isfinite(r["numpy_path"]["ratio_to_kernel"])
    assert "numpy_path" not in run_repeat_profile(short_route, frames=12, kernel="numpy")
    assert main(["profile", "--repeat", str(short_route), "--frames", "12"]) == 0
    assert "numpy controller (same blocks)" in capsys.readouterr().out
