import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.stats import entropy as scipy_entropy

import lowres_nav
from lowres_nav import metrics

frames = arrays(np.uint8, (24, 32))
hists = arrays(np.int64, 256, elements=st.integers(0, 50))


# ----------------------------------------------------------------- downsample
def test_downsample_gray_and_bgr_shapes(rng):
    gray = rng.integers(0, 256, (240, 320), dtype=np.uint8)
    bgr = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    assert lowres_nav.downsample(gray).shape == (24, 32)
    out = lowres_nav.downsample(bgr)
    assert out.shape == (24, 32) and out.dtype == np.uint8


def test_downsample_is_area_average():
    img = np.zeros((240, 320), np.uint8)
    img[:, 160:] = 200  # right half bright
    small = lowres_nav.downsample(img)
    assert (small[:, :16] == 0).all() and (small[:, 16:] == 200).all()
    block = np.arange(240 * 320, dtype=np.uint32).reshape(240, 320) % 251
    block = block.astype(np.uint8)
    expect = block.reshape(24, 10, 32, 10).mean(axis=(1, 3))
    assert np.abs(lowres_nav.downsample(block).astype(float) - expect).max() <= 0.5 + 1e-9


def test_downsample_bgr_matches_gray_then_resize(rng):
    bgr = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    ref = cv2.resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), (32, 24), interpolation=cv2.INTER_AREA)
    diff = np.abs(lowres_nav.downsample(bgr).astype(int) - ref.astype(int))
    assert diff.max() == 0


@pytest.mark.parametrize("bad, words", [
    (np.zeros((240, 320), np.float32), "uint8"),
    (np.zeros((240, 320, 2), np.uint8), "channels"),
    (np.zeros((0, 320), np.uint8), "empty"),
    (np.zeros((20, 320), np.uint8), "smaller"),
    (np.zeros((240, 31, 3), np.uint8), "smaller"),
    (np.zeros((2, 240, 320, 3), np.uint8), "dimensions"),
    ([[1, 2], [3, 4]], "numpy array"),
])
def test_downsample_rejects_bad_input(bad, words):
    with pytest.raises(ValueError, match=words):
        lowres_nav.downsample(bad)


# ---------------------------------------------------------- histogram/entropy
def test_histogram_fixed_bins():
    img = np.full((24, 32), 7, np.uint8)
    h = metrics.histogram(img)
    assert h.shape == (256,) and h[7] == 768 and h.sum() == 768


@settings(max_examples=200, deadline=None)
@given(hists)
def test_entropy_matches_scipy(h):
    expect = scipy_entropy(h, base=2) if h.sum() > 0 else 0.0
    assert metrics.entropy(h) == pytest.approx(expect, abs=1e-9)


def test_entropy_edge_cases():
    assert metrics.entropy(np.zeros(256, np.int64)) == 0.0
    assert metrics.entropy(metrics.histogram(np.zeros((24, 32), np.uint8))) == 0.0
    uniform = np.arange(768, dtype=np.int64) % 256
    assert metrics.entropy(np.bincount(uniform, minlength=256)) == pytest.approx(8.0)


# ------------------------------------------------------------ Jeffrey divergence
@settings(max_examples=200, deadline=None)
@given(arrays(np.int64, 256, elements=st.integers(1, 50)),
       arrays(np.int64, 256, elements=st.integers(1, 50)))
def test_jeffrey_equals_symmetric_kl_without_empty_bins(p, q):
    expect = scipy_entropy(p, q) + scipy_entropy(q, p)
    assert metrics.jeffrey_divergence(p, q) == pytest.approx(expect, rel=1e-9, abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(hists, hists)
def test_jeffrey_symmetric_finite_nonnegative(p, q):
    j = metrics.jeffrey_divergence(p, q)
    assert math.isfinite(j) and j >= -1e-12
    assert j == pytest.approx(metrics.jeffrey_divergence(q, p), rel=1e-12, abs=1e-12)
    if p.sum() > 0:
        assert metrics.jeffrey_divergence(p, p) == 0.0


def test_jeffrey_empty_bin_smoothing_documented_value():
    p = np.array([4, 0] + [0] * 254)
    q = np.array([2, 2] + [0] * 254)
    # p has an empty bin where q has mass: it gets half a count, 0.5/4
    pp = np.array([1.0, 0.125])
    qq = np.array([0.5, 0.5])
    assert metrics.jeffrey_divergence(p, q) == pytest.approx(float(np.dot(pp - qq, np.log(pp / qq))))


# ------------------------------------------------------------------ lights
def test_top_triangle_is_symmetric_and_above_diagonals():
    m = metrics.top_triangle_mask()
    assert m.shape == (24, 32)
    assert (m == m[:, ::-1]).all()
    assert m[0, 1:31].all() and not m[0, 0] and not m[12:, :].any()


def test_light_centroid_positions():
    img = np.zeros((24, 32), np.uint8)
    assert metrics.light_centroid(img, 200) is None
    img[1, 20:23] = 255
    assert metrics.light_centroid(img, 200) == pytest.approx(21.0)
    img[:] = 250
    assert metrics.light_centroid(img, 200) == pytest.approx(15.5)


def test_light_centroid_ignores_bright_pixels_outside_triangle():
    img = np.zeros((24, 32), np.uint8)
    img[20, :] = 255  # a bright strip low on the image (a lit vending machine)
    img[10, 0:4] = 255  # high up but left of the left diagonal
    assert metrics.light_centroid(img, 200) is None
    img[2, 10] = 255
    assert metrics.light_centroid(img, 200) == 10.0


# ------------------------------------------------------------------ homing
def test_homing_shift_recovers_one_pixel_shifts(rng):
    home = cv2.GaussianBlur(rng.integers(0, 256, (24, 40), dtype=np.uint8), (5, 5), 1.5)
    base = home[:, 4:36]
    assert metrics.homing_shift(base, base) == 0
    # scene moved one column left in the current image: cur[:, x] = home[:, x + 1]
    assert metrics.homing_shift(home[:, 5:37], base) == 1
    assert metrics.homing_shift(home[:, 3:35], base) == -1
    sad = metrics.homing_sad(home[:, 5:37], base)
    assert sad.shape == (3,) and sad[2] == 0.0 and sad[0] > 0 and sad[1] > 0


def test_homing_sad_definition(rng):
    cur = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    home = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    sad = metrics.homing_sad(cur, home)
    c, h = cur.astype(int), home.astype(int)
    for k, d in enumerate((-1, 0, 1)):
        xs = [x for x in range(32) if 0 <= x + d < 32]
        expect = np.mean([abs(c[r, x] - h[r, x + d]) for r in range(24) for x in xs])
        assert sad[k] == pytest.approx(expect)


# --------------------------------------------------------------------- TTC
def _texture(rng, size=1024, cells=16, blur=30):
    """Smooth random texture: blobs a few pixels wide once seen at 32x24."""
    tex = rng.random((cells, cells)).astype(np.float32)
    tex = cv2.resize(tex, (size, size), interpolation=cv2.INTER_CUBIC)
    tex = cv2.GaussianBlur(tex, (0, 0), blur)
    tex -= tex.min()
    return (tex / tex.max() * 200 + 25).astype(np.float32)


def _view_of_plane(tex, distance, focal=300.0, plane_px_per_m=400.0):
    """320x240 pinhole view of a fronto-parallel textured plane at `distance` m."""
    scale = focal / distance / plane_px_per_m  # image px per texture px
    cx, cy = (tex.shape[1] - 1) / 2.0, (tex.shape[0] - 1) / 2.0
    m = np.array([[scale, 0, 159.5 - scale * cx], [0, scale, 119.5 - scale * cy]], np.float32)
    img = cv2.warpAffine(tex, m, (320, 240), flags=cv2.INTER_LINEAR)
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("true_ttc", [8, 12, 20, 30])
def test_time_to_contact_on_approached_textured_plane(rng, true_ttc):
    tex = _texture(rng)
    z0, dz = 2.0, 2.0 / true_ttc  # TTC = Z / dZ frames at the first frame
    prev = lowres_nav.downsample(_view_of_plane(tex, z0))
    cur = lowres_nav.downsample(_view_of_plane(tex, z0 - dz))
    tau = metrics.time_to_contact(prev, cur)
    # the estimate refers to the midpoint between the frames: Z_mid / dZ
    expect = (z0 - dz / 2) / dz
    assert tau == pytest.approx(expect, rel=0.20)
    receding = metrics.time_to_contact(cur, prev)
    assert receding < 0


def test_time_to_contact_constant_frames_is_inf():
    img = np.full((24, 32), 128, np.uint8)
    assert metrics.time_to_contact(img, img) == math.inf
    assert metrics.time_to_contact(np.zeros((24, 32), np.uint8), np.full((24, 32), 255, np.uint8)) \
        == math.inf


@settings(max_examples=100, deadline=None)
@given(frames, frames)
def test_percepts_always_finite_or_inf(a, b):
    tau = metrics.time_to_contact(a, b)
    assert not math.isnan(tau)
    assert math.isfinite(metrics.entropy(metrics.histogram(a)))
    assert math.isfinite(metrics.jeffrey_divergence(metrics.histogram(a), metrics.histogram(b)))
    assert metrics.homing_shift(a, b) in (-1, 0, 1)
    col = metrics.light_centroid(a, 200)
    assert col is None or 0.0 <= col <= 31.0


# ------------------------------------------------------------ side strips
@settings(max_examples=100, deadline=None)
@given(frames, st.integers(2, 10))
def test_side_strip_histograms_match_per_strip_function(img, strip):
    both = metrics.side_strip_histograms(img, strip, 32, 4)
    assert (both[0] == metrics.gradient_histogram(img[:, :strip], 32, 4)).all()
    assert (both[1] == metrics.gradient_histogram(img[:, -strip:], 32, 4)).all()
    assert (metrics.side_strip_counts(img, strip, 32, 4) == both.ravel()).all()


@settings(max_examples=100, deadline=None)
@given(frames, frames)
def test_jeffrey_table_path_matches_general_path(a, b):
    p, q = metrics.histogram(a), metrics.histogram(b)  # equal totals: the table path
    general = metrics.jeffrey_divergence(p.astype(float), q.astype(float))
    assert metrics.jeffrey_divergence(p, q) == pytest.approx(general, rel=1e-9, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(frames, frames)
def test_stacked_homing_sad_equals_homing_sad(cur, home):
    stacked = metrics.homing_sad_stacked(cur.astype(np.float32), *metrics.home_shift_stack(home))
    assert stacked == pytest.approx(metrics.homing_sad(cur, home), rel=1e-6, abs=1e-9)


def test_ceiling_light_pixels_reject_bright_columns_reaching_low():
    img = np.full((24, 32), 90, np.uint8)
    img[1:3, 14:18] = 255  # a ceiling light
    assert (metrics.ceiling_light_pixels(img, 230) == metrics.light_pixels(img, 230)).all()
    img[2:20, 4:12] = 255  # a lit vending machine standing on the floor, reaching the triangle
    assert metrics.light_pixels(img, 230).min() < 12
    cols = metrics.ceiling_light_pixels(img, 230)
    assert cols.size == 8 and cols.min() == 14 and cols.max() == 17


@settings(max_examples=100, deadline=None)
@given(frames, st.sampled_from([150, 200, 230, 255]), st.booleans())
def test_ceiling_light_stats_match_the_column_lists(img, threshold, reject_low):
    cols = (metrics.ceiling_light_pixels if reject_low else metrics.light_pixels)(img, threshold)
    n, mean = metrics.ceiling_light_stats(img, threshold, reject_low)
    assert n == cols.size
    assert (mean is None) == (cols.size == 0)
    if cols.size:
        assert mean == pytest.approx(float(cols.mean()))
