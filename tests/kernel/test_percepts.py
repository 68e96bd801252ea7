"""Each compiled percept of lowres_nav.kernel against its numpy reference in metrics.

Exact (==) wherever the reference's arithmetic is exact: downsampling, the histogram,
the light pixels, count and column, the homing SADs and shift, the texture, the strip
histograms. Floats summed in another order: 1e-12 relative. The time to contact: the
reference sums in float32, the kernel in float64, so the kernel is held to 1e-9 of a
float64 computation of the reference's own formula, and to 1e-4 (rate 1/tau) of the
reference itself on real frames.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lowres_nav import NavigatorConfig, metrics
from lowres_nav.saliency import make_saliency

from .frames import real_views, views

pytest.importorskip("numba", reason="numba is not installed (the [fast] extra): "
                                    "the fused kernel cannot be tested")
from lowres_nav.kernel import _jit as K  # noqa: E402
from lowres_nav.kernel import percepts as P  # noqa: E402

REL = 1e-12


def close(a: float, b: float, rel: float = REL) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rel * max(1.0, abs(b))


@pytest.fixture(scope="module")
def real():
    return real_views()


# ---------------------------------------------------------------- downsampling
@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.sampled_from([0, 1, 3, 4]),
       st.integers(0, 2**32 - 1))
def test_downsample_bit_for_bit(fy, fx, channels, seed):
    rng = np.random.default_rng(seed)
    shape = (24 * fy, 32 * fx) if channels == 0 else (24 * fy, 32 * fx, channels)
    frame = rng.integers(0, 256, shape, dtype=np.uint8)
    assert np.array_equal(P.downsample(frame), metrics.downsample(frame))


def test_downsample_other_sizes_and_layouts_fall_back_to_the_reference(rng):
    for frame in (rng.integers(0, 256, (244, 324), dtype=np.uint8),  # not whole multiples
                  rng.integers(0, 256, (200, 200, 3), dtype=np.uint8),
                  rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)[:, ::2]):  # strided
        assert np.array_equal(P.downsample(frame), metrics.downsample(frame))


@pytest.mark.parametrize("bad", [np.zeros((10, 10), np.uint8), np.zeros((240, 320), np.float32),
                                 np.zeros((240, 320, 2), np.uint8), [[0] * 32] * 24])
def test_downsample_rejects_what_the_reference_rejects(bad):
    with pytest.raises(ValueError):
        metrics.downsample(bad)
    with pytest.raises(ValueError):
        P.downsample(bad)


@pytest.mark.parametrize("channels", [3, 4])
def test_gray_formula_is_opencvs_on_every_colour(channels):
    """All 2**24 colours: the fused gray conversion is the installed cv2's, bit for bit."""
    formula = P.gray_formula(channels)
    assert formula is not None, "the installed OpenCV's gray formula is not one the kernel knows"
    v = np.arange(2**24, dtype=np.uint32)
    frame = np.empty((2**24, channels), np.uint8)
    frame[:, 0], frame[:, 1], frame[:, 2] = v >> 16, (v >> 8) & 255, v & 255
    if channels == 4:
        frame[:, 3] = 255
    frame = frame.reshape(4096, 4096, channels)
    code = cv2.COLOR_BGR2GRAY if channels == 3 else cv2.COLOR_BGRA2GRAY
    got = np.empty((4096, 4096), np.uint8)
    K.gray_fixed(frame, got, *formula)
    assert np.array_equal(got, cv2.cvtColor(frame, code))


# ------------------------------------------------------ histogram, entropy, divergence
@settings(max_examples=80, deadline=None)
@given(views, views)
def test_entropy_and_jeffrey(img, home):
    hist = np.empty(256, np.int64)
    K.histogram(img, hist)
    assert np.array_equal(hist, metrics.histogram(img))
    ln = metrics.LN_SMOOTHED_TABLE.take(hist)
    assert close(K.entropy(hist, 768.0), metrics.entropy_from_ln(hist, ln, 768.0))
    assert close(K.entropy(hist, 768.0), metrics.entropy(hist), 1e-9)
    hh = metrics.histogram(home)
    sm, lnh = metrics.SMOOTHED_TABLE.take(hh), metrics.LN_SMOOTHED_TABLE.take(hh)
    ref = metrics.jeffrey_from_tables(metrics.SMOOTHED_TABLE.take(hist), ln, sm, lnh, 768.0)
    assert close(K.jeffrey(hist, sm, lnh, 768.0), ref)


@settings(max_examples=80, deadline=None)
@given(views)
def test_set_home_tables_are_the_references(img):
    k = P.FusedPercepts(NavigatorConfig())
    k.set_home(img)
    hist = metrics.histogram(img)
    assert np.array_equal(k.home, img)
    assert np.array_equal(k.home_sm, metrics.SMOOTHED_TABLE.take(hist))
    assert np.array_equal(k.home_ln, metrics.LN_SMOOTHED_TABLE.take(hist))


def _ref_open_side(img):
    from lowres_nav.navigator import Navigator

    return Navigator._open_side(img)


@settings(max_examples=120, deadline=None)
@given(views)
def test_open_side_decides_as_the_reference(img):
    """The compiled entropies are 1e-12 of the reference's, and both call halves within
    1e-9 bits a tie (left): a mirrored view, a view with identical halves and a mirrored
    ramp (equal entropies of different values, which rounding once ordered differently
    in the two) decide as the reference does."""
    k = P.FusedPercepts(NavigatorConfig())
    ramp = np.tile(np.linspace(57, 0, 32).astype(np.uint8), (24, 1))
    for view in (img, np.ascontiguousarray(img[:, ::-1]), np.hstack([img[:, :16]] * 2),
                 ramp, np.ascontiguousarray(ramp[:, ::-1])):
        assert k.open_side(view) == _ref_open_side(view)
    assert k.open_side(img[:, ::-1]) == _ref_open_side(img[:, ::-1])  # a strided view


def test_open_side_on_real_frames():
    k = P.FusedPercepts(NavigatorConfig())
    frames = real_views()
    assert len(frames) > 100
    assert [k.open_side(f) for f in frames] == [_ref_open_side(f) for f in frames]


# ---------------------------------------------------------------------- lights
LIGHT_CONFIGS = [
    NavigatorConfig(),
    NavigatorConfig(light_background_px=4, light_streak_rows=0, light_outward_px=0),
    NavigatorConfig(light_background_px=7, light_outward_px=6, light_ceiling_quantile=0.5,
                    light_spread=37.5, light_streak_mid=0.3),
    NavigatorConfig(reject_low_bright=False, light_threshold=180, light_contrast=12.0,
                    light_ratio=1.1, light_ceiling_ratio=1.2),
]


def _peak_params(cfg: NavigatorConfig) -> dict:
    return cfg.peak_light_params()


def _check_peak_lights(img, cfg, apex):
    kern = P.FusedPercepts(cfg)
    bg, tmp = np.empty((24, 32), np.uint8), np.empty((24, 32), np.uint8)
    keep = np.zeros((24, 32), np.bool_)
    n, col, level = K.peak_lights(img, -1 if apex is None else apex, kern.ip, kern.fp, bg, tmp,
                                  keep)
    params = _peak_params(cfg)
    assert np.array_equal(bg, metrics.light_background(img, cfg.light_background_px))
    idx, _weights, ref_level = metrics.peak_lights(img, apex=apex, **params)
    ref_n, ref_col = metrics.peak_light_stats(img, apex=apex, **params)
    assert np.array_equal(np.flatnonzero(keep.ravel()), idx)
    assert (n, level) == (ref_n, ref_level)
    assert (ref_col is None and math.isnan(col)) or close(col, ref_col)


@settings(max_examples=150, deadline=None)
@given(views, st.sampled_from(range(len(LIGHT_CONFIGS))), st.sampled_from([None, 12, 14, 19]))
def test_peak_lights(img, which, apex):
    _check_peak_lights(img, LIGHT_CONFIGS[which], apex)


def test_peak_lights_on_real_frames(real):
    found = 0
    for img in real:
        for apex in (None, 15):
            _check_peak_lights(img, NavigatorConfig(), apex)
        found += metrics.peak_light_stats(img, **_peak_params(NavigatorConfig()))[0] > 0
    assert found > 50  # the comparison covered frames that have lights


@pytest.mark.parametrize("delta", [-1, 0, 1])
@pytest.mark.parametrize("test", ["contrast", "threshold", "outward"])
def test_peak_lights_at_each_tests_boundary(test, delta):
    """A light exactly at (and one grey level either side of) each test's limit."""
    cfg = LIGHT_CONFIGS[3].replace(light_contrast=30.0) if test != "outward" else \
        NavigatorConfig(light_contrast=12.0, light_ratio=1.1, light_ceiling_ratio=1.2,
                        light_outward_px=3)
    img = np.full((24, 32), 100, np.uint8)
    if test == "contrast":  # 30 above its background (and over 1.2 times the ceiling)
        img[3, 16] = 100 + 30 + delta
    elif test == "threshold":  # a saturated panel too wide to be a peak
        img[0:6, 10:22] = cfg.light_threshold + delta
    else:  # a wall edge 2 px outwards of the light, as bright as the light's mid level
        img[4, 10] = 170
        img[4, 8] = 135 + delta  # mid: median 100 + 0.5 (170 - 100)
    _check_peak_lights(img, cfg, None)
    n = metrics.peak_light_stats(img, **_peak_params(cfg))[0]
    assert (n > 0) == ((delta >= 0) if test != "outward" else (delta < 0))


@settings(max_examples=60, deadline=None)
@given(views, st.integers(100, 255), st.booleans())
def test_threshold_lights(img, threshold, reject_low):
    n, col = K.threshold_lights(img, threshold, reject_low)
    ref_n, ref_col = metrics.ceiling_light_stats(img, threshold, reject_low)
    assert n == ref_n
    assert (ref_col is None and math.isnan(col)) or col == ref_col


# ---------------------------------------------------------------------- homing
@settings(max_examples=80, deadline=None)
@given(views, views, st.sampled_from([0.25, 0.5, 1.0]))
def test_homing_sad_and_shift(img, home, width):
    half = max(2, int(round(32 * width / 2)))
    c0, c1 = 16 - half, 16 + half
    out = np.zeros(K.N_OUT)
    K.homing_sad(img, home, c0, c1, out)
    stack = metrics.home_shift_stack(home[:, c0:c1])
    ref = metrics.homing_sad_stacked(img.astype(np.float32)[:, c0:c1], *stack).tolist()
    assert out[K.O_SAD_MINUS:K.O_SAD_PLUS + 1].tolist() == ref
    assert out[K.O_SHIFT] == metrics.shift_from_sad(ref)


# -------------------------------------------------------------- time to contact
def _foe_float64(prev, cur, region):
    """metrics.time_to_contact_foe's formula with the reference's float32 gain and mean
    frame but every derivative and sum in float64."""
    a = prev.astype(np.float32)
    b = cur.astype(np.float32)
    ma = float(a.mean())
    if ma > 0.0:
        a *= float(b.mean()) / ma
    m = (a + b).astype(np.float64)
    rows, cols, dx, dy, wx, wy = metrics._ttc_operators_region(24, 32, region)
    ex = m[rows] @ dx.astype(np.float64)
    ey = dy.astype(np.float64) @ m[:, cols]
    g = ex * wx + ey * wy
    et = (b[rows, cols] - a[rows, cols]).astype(np.float64)
    x = np.stack([ex.ravel(), ey.ravel(), g.ravel(), et.ravel()])
    return metrics._foe_solve((x[:3] @ x.T).tolist())


def _axis_float64(prev, cur):
    a, b = prev.astype(np.float64), cur.astype(np.float64)
    kx, ky = metrics.ttc_operators(24, 32)
    m = a + b
    g = m[2:-2] @ kx.astype(np.float64) + ky.astype(np.float64) @ m[:, 2:-2]
    den = float(np.vdot(g, b[2:-2, 2:-2] - a[2:-2, 2:-2]))
    return math.inf if den == 0.0 else -float(np.vdot(g, g)) / (24.0 * den)


def _rate(tau: float) -> float:
    return 0.0 if math.isinf(tau) else 1.0 / tau


@settings(max_examples=80, deadline=None)
@given(views, st.integers(0, 2**32 - 1), st.sampled_from([0.5, 0.75, 1.0]))
def test_time_to_contact_against_its_formula_in_float64(prev, seed, region):
    rng = np.random.default_rng(seed)
    cur = np.clip(prev * rng.uniform(0.7, 1.3) + rng.integers(-15, 16, prev.shape),
                  0, 255).astype(np.uint8)
    rows, cols = metrics._ttc_operators_region(24, 32, region)[:2]
    r0, r1, _ = rows.indices(24)
    c0, c1, _ = cols.indices(32)
    tau, fx, fy = K.ttc_foe(prev, cur, r0, r1, c0, c1)
    ref = _foe_float64(prev, cur, region)
    assert close(_rate(tau), _rate(ref[0]), 1e-9)
    assert close(fx, ref[1], 1e-7) and close(fy, ref[2], 1e-7)
    assert close(_rate(K.ttc_axis(prev, cur)), _rate(_axis_float64(prev, cur)), 1e-9)


def test_time_to_contact_against_the_reference_on_real_frames(real):
    worst_foe = worst_axis = 0.0
    for prev, cur in zip(real[:-4], real[4:]):
        ref = metrics.time_to_contact_foe(prev.astype(np.float32), cur.astype(np.float32),
                                          region=0.5)
        tau, _, fy = K.ttc_foe(prev, cur, 6, 18, 8, 24)
        scale = max(abs(_rate(ref[0])), 1e-6)
        worst_foe = max(worst_foe, abs(_rate(tau) - _rate(ref[0])) / scale)
        ref_axis = metrics.time_to_contact(prev.astype(np.float32), cur.astype(np.float32))
        scale = max(abs(_rate(ref_axis)), 1e-6)
        worst_axis = max(worst_axis, abs(_rate(K.ttc_axis(prev, cur)) - _rate(ref_axis)) / scale)
    assert worst_foe <= 1e-4 and worst_axis <= 1e-4, (worst_foe, worst_axis)


# ------------------------------------------------------------- texture, side strips
@settings(max_examples=60, deadline=None)
@given(views, st.sampled_from([0.5, 0.55, 0.8, 1.0]))
def test_texture(img, k):
    rs, cs = metrics.central_slices(24, 32, k)
    r0, r1, _ = rs.indices(24)
    c0, c1, _ = cs.indices(32)
    assert K.texture(img, r0, r1, c0, c1) == metrics.texture(img[rs, cs])


@settings(max_examples=60, deadline=None)
@given(views, views, st.sampled_from([NavigatorConfig(), NavigatorConfig(
    strip_fraction=0.3, grad_bins=16, grad_bin_width=7, saliency_sigma_x=0.5,
    saliency_y_scale=0.4)]))
def test_side_strips_and_saliency(prev, img, cfg):
    kern = P.FusedPercepts(cfg)
    strip, bins, width = (int(kern.ip[i]) for i in (K.I_STRIP, K.I_GRAD_BINS,
                                                    K.I_GRAD_BIN_WIDTH))
    g = np.empty(2 * bins, np.int64)
    K.side_strip_counts(img, strip, bins, width, g)
    assert np.array_equal(g, metrics.side_strip_counts(img, strip, bins, width))
    assert np.array_equal(g.reshape(2, bins)[0],
                          metrics.gradient_histogram(img[:, :strip], bins, width))
    out = np.zeros(K.N_OUT)
    for frame in (prev, img):
        K.side_saliency(frame, kern.ip, kern.fp, kern.state, kern.strip_sm, kern.strip_ln, out)
    # the reference: entropy of each strip, divergence to the previous frame's strip
    sal = make_saliency(bins, cfg.saliency_y_scale, cfg.saliency_sigma_x, cfg.saliency_sigma_y)
    n = (24 - 1) * (strip - 1)
    for side in range(2):
        hp = metrics.side_strip_counts(prev, strip, bins, width).reshape(2, bins)[side]
        hc = g.reshape(2, bins)[side]
        x = max(metrics.entropy(hc), 0.0)
        y = max(float(np.dot(metrics.SMOOTHED_TABLE[hc] - metrics.SMOOTHED_TABLE[hp],
                             metrics.LN_SMOOTHED_TABLE[hc] - metrics.LN_SMOOTHED_TABLE[hp])) / n,
                0.0)
        got = out[K.O_X_LEFT + 3 * side:K.O_X_LEFT + 3 * side + 3]
        assert close(got[0], x, 1e-9) and close(got[1], y, 1e-9)
        assert close(got[2], sal(got[0], got[1]))
        if hc.sum() == hp.sum() and n < 1024:  # the reference's own divergence
            assert close(got[1], metrics.jeffrey_divergence(hc, hp), 1e-9)
