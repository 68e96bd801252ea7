"""The compiled percepts: one ``@njit`` function per percept, fused by :func:`frame_percepts`.

Each function mirrors one numpy reference in :mod:`lowres_nav.metrics` (named in its
docstring) on the 24x32 working image; ``tests/kernel`` checks every one against it. Only
this module imports numba. Compiled code is cached on disk (``cache=True``): in the
package's ``__pycache__`` when that is writable, else numba's user-wide cache (or
``NUMBA_CACHE_DIR`` when set).

Layout of the arrays the Python side (:mod:`lowres_nav.kernel.percepts`) passes in:

``ip`` (int64): see the ``I_*`` indices; ``fp`` (float64): the ``F_*`` indices;
``state`` (int64): ``[ring position, frames in the ring, previous strips valid]``;
``out`` (float64): the ``O_*`` indices.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import config as numba_config

from .. import metrics


def cache_dir(package_dir: Path, home: Path, given: str | None) -> str | None:
    """Where the compiled code is cached: ``None`` lets numba cache beside this file
    (``package_dir`` writable) or in its user-wide cache under ``home``; a read-only
    install run by a user without a writable home gets a folder in the temp dir
    (numba would otherwise refuse ``cache=True`` at import). ``given``:
    ``NUMBA_CACHE_DIR``, which wins."""
    if given or os.access(package_dir, os.W_OK) or os.access(home, os.W_OK):
        return None
    return os.path.join(tempfile.gettempdir(), f"lowres-nav-numba-{os.getuid()}")


_fallback = cache_dir(Path(__file__).resolve().parent, Path.home(), numba_config.CACHE_DIR)
if _fallback is not None:
    numba_config.CACHE_DIR = _fallback

H, W = metrics.HEIGHT, metrics.WIDTH
HALF_W = W // 2
#: the reference's lookup tables, frozen into the compiled code as constants
LN_SMOOTHED = np.ascontiguousarray(metrics.LN_SMOOTHED_TABLE)
SMOOTHED = np.ascontiguousarray(metrics.SMOOTHED_TABLE)
OPEN_SIDE_TIE_BITS = metrics.OPEN_SIDE_TIE_BITS

#: OpenCV's fixed-point BGR -> gray conversions (ITU-R BT.601 weights as (B, G, R, shift)):
#: its own code (2**14) and the Intel IPP HAL that the opencv-python wheels of 5.x use (2**15)
GRAY_FORMULAS = ((1868, 9617, 4899, 14), (3735, 19235, 9798, 15))

# integer parameters
(I_DETECTOR, I_THRESHOLD, I_BACKGROUND_PX, I_REJECT_LOW, I_STREAK_ROWS, I_OUTWARD_PX,
 I_TTC_FOE, I_TTC_R0, I_TTC_R1, I_TTC_C0, I_TTC_C1, I_HOME_C0, I_HOME_C1,
 I_TEX_R0, I_TEX_R1, I_TEX_C0, I_TEX_C1, I_STRIP, I_GRAD_BINS, I_GRAD_BIN_WIDTH) = range(20)
N_IP = 20
# float parameters
(F_CONTRAST, F_RATIO, F_CEILING_RATIO, F_SPREAD, F_STREAK_MID, F_CEILING_QUANTILE,
 F_STRIP_N, F_STRIP_LOG2N, F_STRIP_INV_N_LN2,
 F_SAL_INV_XMAX, F_SAL_INV_Y, F_SAL_A, F_SAL_B, F_SAL_C) = range(14)
N_FP = 14
# outputs
(O_ENTROPY, O_N_LIGHT, O_LIGHT_COL, O_JEFFREY, O_SAD_MINUS, O_SAD_ZERO, O_SAD_PLUS, O_SHIFT,
 O_TTC, O_FOE_Y, O_HAD_PAST, O_TEXTURE, O_X_LEFT, O_Y_LEFT, O_P_LEFT, O_X_RIGHT, O_Y_RIGHT,
 O_P_RIGHT) = range(18)
N_OUT = 18
# state
S_POS, S_COUNT, S_STRIPS = range(3)


# ---------------------------------------------------------------------------
# downsampling: metrics.downsample (cv2.cvtColor + cv2.resize INTER_AREA)
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _area_round(total, fy, fx):
    """One output pixel of OpenCV's integer-factor area resize from the block's sum:
    ``round(sum * (1/area))`` in float32, halves to even (``saturate_cast``); the 2x2
    case is OpenCV's vector path, ``(sum + 2) >> 2``."""
    if fy == 2 and fx == 2:
        return np.uint8((total + 2) >> 2)
    scale = np.float32(1.0) / np.float32(fy * fx)
    return np.uint8(min(np.rint(np.float32(total) * scale), np.float32(255.0)))


@njit(cache=True, nogil=True)
def _block_row(col, out, r, fy, fx):
    """Output row ``r`` of the area average from ``col``, the column sums of its ``fy``
    source rows: each cell sums ``fx`` of them and rounds as OpenCV does."""
    for c in range(W):
        total = 0
        for x in range(c * fx, c * fx + fx):
            total += col[x]
        out[r, c] = _area_round(total, fy, fx)


@njit(cache=True, nogil=True)
def downsample_gray(src, out):
    """Area average of a gray frame whose sides are whole multiples of 32x24."""
    h, w = src.shape
    fy, fx = h // H, w // W
    col = np.zeros(w, np.uint32)
    for r in range(H):
        col[:] = 0
        for y in range(r * fy, r * fy + fy):
            row = src[y]
            for x in range(w):
                col[x] += np.uint32(row[x])
        _block_row(col, out, r, fy, fx)


@njit(cache=True, nogil=True)
def gray_fixed(src, out, cb, cg, cr, shift):
    """BGR(A) -> gray with one of GRAY_FORMULAS (to check which one cv2 uses)."""
    rnd = np.int32(1 << (shift - 1))
    for y in range(src.shape[0]):
        for x in range(src.shape[1]):
            out[y, x] = (np.int32(src[y, x, 0]) * cb + np.int32(src[y, x, 1]) * cg
                         + np.int32(src[y, x, 2]) * cr + rnd) >> shift


@njit(cache=True, nogil=True)
def downsample_bgr(src, out, cb, cg, cr, shift):
    """Gray conversion fused into the area average, for a BGR or BGRA frame whose sides
    are whole multiples of 32x24: each pixel's gray level exactly as cv2.cvtColor makes it
    (fixed point ``(cb B + cg G + cr R + half) >> shift``), summed over its block as
    cv2.resize INTER_AREA does. (Unsigned 32-bit lanes and a constant channel stride:
    the form LLVM vectorises.)"""
    h, w, ch = src.shape
    flat = src.reshape(h, w * ch)
    fy, fx = h // H, w // W
    cb, cg, cr = np.uint32(cb), np.uint32(cg), np.uint32(cr)
    rnd = np.uint32(1 << (shift - 1))
    sh = np.uint32(shift)
    col = np.zeros(w, np.uint32)
    for r in range(H):
        col[:] = 0
        for y in range(r * fy, r * fy + fy):
            row = flat[y]
            if ch == 3:
                for x in range(w):
                    col[x] += (np.uint32(row[3 * x]) * cb + np.uint32(row[3 * x + 1]) * cg
                               + np.uint32(row[3 * x + 2]) * cr + rnd) >> sh
            else:
                for x in range(w):
                    col[x] += (np.uint32(row[4 * x]) * cb + np.uint32(row[4 * x + 1]) * cg
                               + np.uint32(row[4 * x + 2]) * cr + rnd) >> sh
        _block_row(col, out, r, fy, fx)


# ---------------------------------------------------------------------------
# histogram, entropy, Jeffrey divergence: metrics.entropy_from_ln, jeffrey_from_tables
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def histogram(img, hist):
    hist[:] = 0
    for r in range(img.shape[0]):
        for c in range(img.shape[1]):
            hist[img[r, c]] += 1


@njit(cache=True, nogil=True)
def entropy(hist, total):
    """Bits: ``log2 N - sum n ln n / (N ln 2)`` (n ln n from the reference's table)."""
    if total <= 0:
        return 0.0
    s = 0.0
    for i in range(hist.shape[0]):
        n = hist[i]
        if n:
            s += n * LN_SMOOTHED[n]
    h = math.log2(total) - s / (total * math.log(2.0))
    return h if h > 0.0 else 0.0


@njit(cache=True, nogil=True)
def set_home(img, home, home_sm, home_ln, hist):
    """Navigator.set_home's tables: ``home`` <- img, and per grey level the smoothed count
    and its log from the reference's tables (so equal to SMOOTHED_TABLE.take(hist))."""
    home[:, :] = img
    histogram(img, hist)
    for i in range(hist.shape[0]):
        home_sm[i] = SMOOTHED[hist[i]]
        home_ln[i] = LN_SMOOTHED[hist[i]]


@njit(cache=True, nogil=True)
def open_side(img, hist):
    """Navigator._open_side: +1 (left) when the left half's histogram has at least the
    entropy of the right half's (OPEN_SIDE_TIE_BITS less counts as a tie), else -1. The
    entropies are :func:`entropy`'s (1e-12 of the reference's), so the two can only
    disagree on halves whose entropies differ by the tie margin, within 1e-12 bits."""
    h, w = img.shape
    half = w // 2
    hist[:] = 0
    for r in range(h):
        for c in range(half):
            hist[img[r, c]] += 1
    left = entropy(hist, h * half)
    hist[:] = 0
    for r in range(h):
        for c in range(half, w):
            hist[img[r, c]] += 1
    right = entropy(hist, h * (w - half))
    return 1.0 if left >= right - OPEN_SIDE_TIE_BITS else -1.0


@njit(cache=True, nogil=True)
def jeffrey(hist, home_sm, home_ln, total):
    """Nats, to the home histogram (its smoothed counts and their logs)."""
    s = 0.0
    for i in range(hist.shape[0]):
        n = hist[i]
        s += (SMOOTHED[n] - home_sm[i]) * (LN_SMOOTHED[n] - home_ln[i])
    return max(s / total, 0.0)


# ---------------------------------------------------------------------------
# ceiling lights: metrics.peak_lights / peak_light_stats and ceiling_light_stats
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def in_triangle(r, c, slope):
    """metrics.top_triangle_mask: the pixel centre lies above both diagonals."""
    y = r + 0.5
    x = c + 0.5
    return y < x * slope and y < (W - x) * slope


@njit(cache=True, nogil=True)
def _shifted_min(s, t, shift, i0, i1):
    """t[i] = min(t[i], s[i + shift]) for i in i0..i1-1 (flat arrays: the form LLVM
    vectorises)."""
    tv = t[i0:i1]  # views indexed from 0: no negative-index test per element
    sv = s[i0 + shift:i1 + shift]
    for i in range(tv.shape[0]):
        tv[i] = min(tv[i], sv[i])


@njit(cache=True, nogil=True)
def _shifted_max(s, t, shift, i0, i1):
    """t[i] = max(t[i], s[i + shift]) for i in i0..i1-1."""
    tv = t[i0:i1]
    sv = s[i0 + shift:i1 + shift]
    for i in range(tv.shape[0]):
        tv[i] = max(tv[i], sv[i])


@njit(cache=True, nogil=True)
def _shifted_extreme(s, t, shift, i0, i1, take_max):
    if take_max:
        _shifted_max(s, t, shift, i0, i1)
    else:
        _shifted_min(s, t, shift, i0, i1)


@njit(cache=True, nogil=True)
def _extreme_rows(src, dst, lo, hi, take_max):
    """dst[r, c] = min (max) of src[r, c + d] for d in lo..hi where c + d is inside the
    image (lo <= 0 <= hi): shifted passes over the flat image, then the few border
    pixels whose window ran into the next or previous row done again."""
    h, w = src.shape
    n = h * w
    s = src.reshape(n)
    t = dst.reshape(n)
    for i in range(n):
        t[i] = s[i]
    for d in range(lo, hi + 1):
        if d != 0:
            _shifted_extreme(s, t, d, max(0, -d), n - max(0, d), take_max)
    for c in range(w):
        if c + lo >= 0 and c + hi < w:
            continue
        for r in range(h):
            m = src[r, c]
            for e in range(max(c + lo, 0), min(c + hi, w - 1) + 1):
                m = max(m, src[r, e]) if take_max else min(m, src[r, e])
            dst[r, c] = m


@njit(cache=True, nogil=True)
def _extreme_cols(src, dst, lo, hi, take_max):
    """As :func:`_extreme_rows` along the columns (src[r + d, c]): whole-row shifts of the
    flat image never wrap."""
    h, w = src.shape
    n = h * w
    s = src.reshape(n)
    t = dst.reshape(n)
    for i in range(n):
        t[i] = s[i]
    for d in range(lo, hi + 1):
        if d != 0:
            _shifted_extreme(s, t, d * w, max(0, -d * w), n - max(0, d * w), take_max)


@njit(cache=True, nogil=True)
def opening(img, size, tmp, bg):
    """metrics.light_background: grey-level opening with a ``size`` square (cv2 anchor
    ``size // 2``; pixels outside the image are ignored): erosion then dilation over the
    same window, each separable into rows then columns. ``bg`` receives it."""
    a = size // 2
    lo, hi = -a, size - 1 - a
    _extreme_rows(img, tmp, lo, hi, False)
    _extreme_cols(tmp, bg, lo, hi, False)  # bg: the erosion
    _extreme_rows(bg, tmp, lo, hi, True)
    _extreme_cols(tmp, bg, lo, hi, True)


@njit(cache=True, nogil=True)
def _rank(counts, k):
    """The k-th smallest (0-based) value of a sample given by its 256-bin histogram."""
    seen = 0
    for g in range(256):
        seen += counts[g]
        if seen > k:
            return g
    return 255


@njit(cache=True, nogil=True)
def peak_lights(img, apex, ip, fp, bg, tmp, keep):
    """(count, weighted mean column or NaN) of metrics.peak_lights' lights, with the
    acceptance level; ``keep`` (24x32 bool) is set to the light pixels. ``apex`` < 0: the
    image centre."""
    h, w = img.shape
    threshold = ip[I_THRESHOLD]
    contrast, ratio, ceiling_ratio = fp[F_CONTRAST], fp[F_RATIO], fp[F_CEILING_RATIO]
    spread, mid = fp[F_SPREAD], fp[F_STREAK_MID]
    slope = (h / 2.0 if apex < 0 else float(apex)) / (w / 2.0)
    low_row = h // 2 if apex < 0 else apex
    opening(img, ip[I_BACKGROUND_PX], tmp, bg)
    # the ceiling's level: ranks of the triangle's grey levels
    counts = np.zeros(256, np.int64)
    size = 0
    for r in range(h):
        for c in range(w):
            if in_triangle(r, c, slope):
                counts[img[r, c]] += 1
                size += 1
    keep[:, :] = False
    if size == 0:
        return 0, math.nan, 255.0
    median = float(_rank(counts, size // 2))
    ceiling = float(_rank(counts, int(fp[F_CEILING_QUANTILE] * (size - 1))))
    # per column, what stands below the apex
    sat_low = np.zeros(w, np.bool_)
    bright_low = np.zeros(w, np.int64)
    if ip[I_REJECT_LOW]:
        for c in range(w):
            for r in range(low_row, h):
                if img[r, c] >= threshold:
                    sat_low[c] = True
                bright_low[c] = max(bright_low[c], bg[r, c])
    streak, outward = ip[I_STREAK_ROWS], ip[I_OUTWARD_PX]
    best = -1
    for r in range(h):
        for c in range(w):
            if not in_triangle(r, c, slope):
                continue
            v = np.int64(img[r, c])
            b = np.int64(bg[r, c])
            ok = (v - b >= contrast and v >= ratio * b and v >= ceiling_ratio * ceiling) \
                or v >= threshold
            if ok and ip[I_REJECT_LOW]:
                ok = not sat_low[c] and bright_low[c] <= v - spread
            if ok and streak > 0:
                under = 32767
                for k in range(1, min(streak, h - 1) + 1):
                    if r + k < h:
                        under = min(under, np.int64(img[r + k, c]))
                ok = under < ceiling + mid * (v - ceiling)
            if ok and outward > 1:
                side = 0
                for k in range(2, outward + 1):
                    if c < HALF_W:
                        if c >= k:
                            side = max(side, np.int64(img[r, c - k]))
                    elif c < w - k:
                        side = max(side, np.int64(img[r, c + k]))
                ok = side < median + mid * (v - median)
            keep[r, c] = ok
            if ok and v > best:
                best = v
    if best < 0:
        return 0, math.nan, 255.0
    level = float(best) - spread
    n = 0
    wsum = 0.0
    csum = 0.0
    for r in range(h):
        for c in range(w):
            if keep[r, c]:
                v = float(img[r, c])
                if v > level:
                    n += 1
                    wsum += v - level
                    csum += (v - level) * c
                else:
                    keep[r, c] = False
    if n == 0:
        return 0, math.nan, level
    return n, csum / wsum, level


@njit(cache=True, nogil=True)
def threshold_lights(img, threshold, reject_low):
    """metrics.ceiling_light_stats (the 2008 test, triangle apex at the centre)."""
    h, w = img.shape
    slope = (h / 2.0) / (w / 2.0)
    n = 0
    csum = 0.0
    for c in range(w):
        if reject_low:
            low = False
            for r in range(h // 2, h):
                if img[r, c] >= threshold:
                    low = True
            if low:
                continue
        for r in range(h):
            if in_triangle(r, c, slope) and img[r, c] >= threshold:
                n += 1
                csum += c
    return n, (csum / n if n else math.nan)


# ---------------------------------------------------------------------------
# homing: metrics.homing_sad_stacked (float32 mean absolute differences) and shift_from_sad
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def homing_sad(img, home, c0, c1, out):
    """Mean |cur[:, x] - home[:, x + d]| for d = -1, 0, +1 over columns c0..c1-1 of both
    (the sums are exact integers; the division in float32, as the reference's)."""
    h = img.shape[0]
    sm = s0 = sp = 0
    for r in range(h):
        for c in range(c0, c1):
            v = np.int64(img[r, c])
            s0 += abs(v - np.int64(home[r, c]))
            if c > c0:
                sm += abs(v - np.int64(home[r, c - 1]))
            if c < c1 - 1:
                sp += abs(v - np.int64(home[r, c + 1]))
    n = c1 - c0
    out[O_SAD_MINUS] = np.float32(sm) / np.float32(h * (n - 1))
    out[O_SAD_ZERO] = np.float32(s0) / np.float32(h * n)
    out[O_SAD_PLUS] = np.float32(sp) / np.float32(h * (n - 1))
    m, z, p = out[O_SAD_MINUS], out[O_SAD_ZERO], out[O_SAD_PLUS]
    if z <= m and z <= p:
        out[O_SHIFT] = 0.0
    else:
        out[O_SHIFT] = -1.0 if m <= p else 1.0


# ---------------------------------------------------------------------------
# time to contact: metrics.time_to_contact ("axis") and time_to_contact_foe ("foe")
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _d5(m, r, c, dr, dc):
    """12 x the five-point derivative of m at (r, c) along (dr, dc)."""
    return (m[r - 2 * dr, c - 2 * dc] - 8.0 * m[r - dr, c - dc]
            + 8.0 * m[r + dr, c + dc] - m[r + 2 * dr, c + 2 * dc])


@njit(cache=True, nogil=True)
def ttc_axis(prev, cur):
    """Frames, Horn-Fang-Masaki with the FOE at the centre (sums in float64; the
    reference's are float32)."""
    h, w = cur.shape
    m = np.empty((h, w), np.float64)
    for r in range(h):
        for c in range(w):
            m[r, c] = float(prev[r, c]) + float(cur[r, c])
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    gg = 0.0
    ge = 0.0
    for r in range(2, h - 2):
        for c in range(2, w - 2):
            g = (c - cx) * _d5(m, r, c, 0, 1) + (r - cy) * _d5(m, r, c, 1, 0)
            gg += g * g
            ge += g * (float(cur[r, c]) - float(prev[r, c]))
    if ge == 0.0 or not math.isfinite(ge):  # g is 24 G: tau = -sum G^2 / sum G E_t
        return math.inf
    return -gg / (24.0 * ge)


@njit(cache=True, nogil=True)
def foe_solve(p, q, r, s, t, w, u, v, z):
    """metrics._foe_solve: Cramer's rule on the symmetric 3x3 normal equations
    [[p q r] [q s t] [r t w]] (A B C) = -24 (u v z); returns (tau, FOE x, FOE y)."""
    u, v, z = -24.0 * u, -24.0 * v, -24.0 * z
    det = p * (s * w - t * t) - q * (q * w - t * r) + r * (q * t - s * r)
    if det == 0.0 or not math.isfinite(det):
        return math.inf, math.nan, math.nan
    a_ = (u * (s * w - t * t) - q * (v * w - t * z) + r * (v * t - s * z)) / det
    b_ = (p * (v * w - t * z) - u * (q * w - t * r) + r * (q * z - v * r)) / det
    c_ = (p * (s * z - v * t) - q * (q * z - v * r) + u * (q * t - s * r)) / det
    if c_ == 0.0 or not math.isfinite(c_):
        return math.inf, math.nan, math.nan
    return 1.0 / c_, -a_ / c_, -b_ / c_


@njit(cache=True, nogil=True)
def ttc_foe(prev, cur, r0, r1, c0, c1):
    """(tau frames, FOE x, FOE y px) with the FOE unknown, on rows r0..r1-1 and columns
    c0..c1-1. The exposure gain and the mean frame are float32 as in the reference; the
    derivatives and the normal sums are float64 (the reference's are float32)."""
    h, w = cur.shape
    sa = 0
    sb = 0
    for i in range(h):
        for j in range(w):
            sa += np.int64(prev[i, j])
            sb += np.int64(cur[i, j])
    size = np.float32(h * w)
    ma = np.float32(sa) / size  # the float32 mean (the sums are exact)
    mb = np.float32(sb) / size
    gain = np.float32(1.0)
    scaled = ma > 0.0
    if scaled:
        gain = np.float32(float(mb) / float(ma))
    a = np.empty((h, w), np.float32)
    m = np.empty((h, w), np.float64)
    for i in range(h):
        for j in range(w):
            x = np.float32(prev[i, j])
            if scaled:
                x = x * gain
            a[i, j] = x
            m[i, j] = float(x + np.float32(cur[i, j]))
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    n00 = n01 = n02 = n03 = n11 = n12 = n13 = n22 = n23 = 0.0
    for i in range(r0, r1):
        for j in range(c0, c1):
            ex = _d5(m, i, j, 0, 1)
            ey = _d5(m, i, j, 1, 0)
            g = ex * (j - cx) + ey * (i - cy)
            et = float(np.float32(cur[i, j]) - a[i, j])
            n00 += ex * ex
            n01 += ex * ey
            n02 += ex * g
            n03 += ex * et
            n11 += ey * ey
            n12 += ey * g
            n13 += ey * et
            n22 += g * g
            n23 += g * et
    return foe_solve(n00, n01, n02, n11, n12, n22, n03, n13, n23)


# ---------------------------------------------------------------------------
# texture: metrics.texture on the central view
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def texture(img, r0, r1, c0, c1):
    steps = 0
    total = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            v = np.int64(img[r, c])
            total += v
            if r < r1 - 1 and c < c1 - 1:
                steps += abs(np.int64(img[r, c + 1]) - v) + abs(np.int64(img[r + 1, c]) - v)
    mean = float(total) / ((r1 - r0) * (c1 - c0))
    if mean <= 0.0:
        return 0.0
    return float(steps) / ((r1 - r0 - 1) * (c1 - c0 - 1) * mean)


# ---------------------------------------------------------------------------
# side strips: metrics.side_strip_counts and Navigator._side_saliency
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def side_strip_counts(img, strip, bins, bin_width, g):
    """Gradient-magnitude histograms of the left then the right strip (one flat array);
    the strips' columns and their sides as metrics._strip_layout lays them out."""
    h, w = img.shape
    g[:] = 0
    for r in range(h - 1):
        for side in range(2):
            start = 0 if side == 0 else w - strip
            stop = strip - 1 if side == 0 else w - 1
            for c in range(start, stop):
                v = np.int64(img[r, c])
                mag = abs(np.int64(img[r, c + 1]) - v) + abs(np.int64(img[r + 1, c]) - v)
                key = min(mag // bin_width, bins - 1)
                if c >= strip - 1:
                    key += bins
                g[key] += 1


@njit(cache=True, nogil=True)
def _saliency(x, y, fp):
    """saliency.make_saliency's f(X, Y) -> P."""
    xn = 1.0 - x * fp[F_SAL_INV_XMAX]
    xn = 0.0 if xn < 0.0 else (1.0 if xn > 1.0 else xn)
    yn = y * fp[F_SAL_INV_Y]
    yn = 0.0 if yn >= 1.0 else 1.0 - (yn if yn > 0.0 else 0.0)
    return fp[F_SAL_C] * math.exp(-(xn * xn * fp[F_SAL_A] + yn * yn * fp[F_SAL_B]))


@njit(cache=True, nogil=True)
def side_saliency(img, ip, fp, state, prev_sm, prev_ln, out):
    """(X bits, Y nats, P) of both strips into out[O_X_LEFT:]; keeps this frame's strip
    histograms (smoothed counts and logs) for the next frame's Y."""
    bins = ip[I_GRAD_BINS]
    g = np.empty(2 * bins, np.int64)
    side_strip_counts(img, ip[I_STRIP], bins, ip[I_GRAD_BIN_WIDTH], g)
    n, log2n, inv = fp[F_STRIP_N], fp[F_STRIP_LOG2N], fp[F_STRIP_INV_N_LN2]
    have_prev = state[S_STRIPS] != 0
    for side in range(2):
        s = 0.0
        d = 0.0
        for i in range(side * bins, side * bins + bins):
            k = g[i]
            ln = LN_SMOOTHED[k]
            sm = SMOOTHED[k]
            s += k * ln
            if have_prev:
                d += (sm - prev_sm[i]) * (ln - prev_ln[i])
            prev_sm[i] = sm
            prev_ln[i] = ln
        x = max(log2n - s * inv, 0.0)
        y = max(d / n, 0.0) if have_prev else 0.0
        out[O_X_LEFT + 3 * side] = x
        out[O_Y_LEFT + 3 * side] = y
        out[O_P_LEFT + 3 * side] = _saliency(x, y, fp)
    state[S_STRIPS] = 1


# ---------------------------------------------------------------------------
# the driver: every percept of one Navigator.step
# ---------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def frame_percepts(img, apex, home, home_sm, home_ln, past, state, strip_sm, strip_ln,
                   ip, fp, work, keep, out):
    """All of one frame's percepts into ``out``; pushes ``img`` into the ring of past
    frames (``past``, ``state``) after the time to contact. ``work`` is (2, 24, 32) uint8
    scratch, ``keep`` (24, 32) bool receives the light pixels."""
    h, w = img.shape
    total = float(h * w)
    hist = np.empty(256, np.int64)
    histogram(img, hist)
    out[O_ENTROPY] = entropy(hist, total)
    if ip[I_DETECTOR] == 1:
        n, col, _ = peak_lights(img, apex, ip, fp, work[0], work[1], keep)
    else:
        n, col = threshold_lights(img, ip[I_THRESHOLD], ip[I_REJECT_LOW] != 0)
    out[O_N_LIGHT] = n
    out[O_LIGHT_COL] = col
    out[O_JEFFREY] = jeffrey(hist, home_sm, home_ln, total)
    homing_sad(img, home, ip[I_HOME_C0], ip[I_HOME_C1], out)
    # time to contact against the oldest frame in the ring
    k = past.shape[0]
    count = state[S_COUNT]
    pos = state[S_POS]
    out[O_HAD_PAST] = 1.0 if count > 0 else 0.0
    out[O_FOE_Y] = math.nan
    if count == 0:
        out[O_TTC] = math.inf
    else:
        oldest = past[(pos - count) % k]
        if ip[I_TTC_FOE]:
            tau, _, foe_y = ttc_foe(oldest, img, ip[I_TTC_R0], ip[I_TTC_R1], ip[I_TTC_C0],
                                    ip[I_TTC_C1])
            out[O_TTC] = count * tau
            out[O_FOE_Y] = foe_y
        else:
            out[O_TTC] = ttc_axis(oldest, img)
    past[pos] = img
    state[S_POS] = (pos + 1) % k
    state[S_COUNT] = min(count + 1, k)
    side_saliency(img, ip, fp, state, strip_sm, strip_ln, out)
    out[O_TEXTURE] = texture(img, ip[I_TEX_R0], ip[I_TEX_R1], ip[I_TEX_C0], ip[I_TEX_C1])
