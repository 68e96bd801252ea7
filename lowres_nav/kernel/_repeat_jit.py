"""The compiled repeat matcher: patch normalisation and the shift correlations of
:mod:`lowres_nav.repeat.match`, for one live frame against a window of keyframes.

Mirrors (``tests/kernel/test_repeat_kernel.py`` checks them):

* :func:`normalise` -- ``match.normalise`` (cv2.blur with BORDER_REFLECT, float32): the
  box sums of grey levels and of their squares are integers, exact in any order, and
  the rest is the reference's float32 arithmetic step by step, so the image is equal.
* :func:`window_scores` -- ``match.shift_scores`` and the controller's ``max(axis=1)``:
  the same correlations, the dot products summed in float32 as the reference's BLAS
  matrix products are, but in another (vectorised) order, so they agree to about 1e-6
  (the tests hold them to 1e-5).

Only this module (and :mod:`._jit`) import numba; the on-disk cache is set up there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _jit  # noqa: F401  (sets numba's cache folder when the install is read-only)

MIN_STD = np.float32(2.0)  # match.MIN_STD


@njit(cache=True, nogil=True)
def _reflect(i, n):
    """cv2.BORDER_REFLECT (``fedcba|abcdefgh|hgfedcb``) for |overhang| < n."""
    if i < 0:
        return -i - 1
    if i >= n:
        return 2 * n - i - 1
    return i


@njit(cache=True, nogil=True)
def normalise(img, patch, out):
    """``out`` (float32, img's shape) = (img - local mean) / max(local std, MIN_STD) over
    ``patch`` x ``patch`` windows, as match.normalise."""
    h, w = img.shape
    a = patch // 2
    inv = 1.0 / (patch * patch)  # cv2's box filter scale, double
    colsum = np.empty((h, w), np.int64)
    colsq = np.empty((h, w), np.int64)
    for r in range(h):  # vertical sums first, with the reflected rows
        for c in range(w):
            s = 0
            q = 0
            for dr in range(-a, a + 1):
                v = np.int64(img[_reflect(r + dr, h), c])
                s += v
                q += v * v
            colsum[r, c] = s
            colsq[r, c] = q
    for r in range(h):
        for c in range(w):
            s = 0
            q = 0
            for dc in range(-a, a + 1):
                cc = _reflect(c + dc, w)
                s += colsum[r, cc]
                q += colsq[r, cc]
            mean = np.float32(s * inv)
            sq = np.float32(q * inv)
            var = sq - mean * mean
            std = np.sqrt(var if var > np.float32(0.0) else np.float32(0.0))
            f = np.float32(img[r, c])
            out[r, c] = (f - mean) / (std if std > MIN_STD else MIN_STD)


@njit(cache=True, nogil=True, fastmath={"reassoc", "nsz", "contract"})
def _dot(a, b):
    """sum a[i] b[i] over two flat float32 arrays, in float32 and vectorised: the order
    of the sum is LLVM's (fixed for a build), not the index order."""
    s = a[0] * np.float32(0.0)
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, nogil=True)
def pad_rows(img, max_shift, out):
    """``out`` (float32, flat (H * (W + 2 max_shift),)) = img's rows, each between
    ``max_shift`` zeros on either side. In this layout shifting an image by d columns
    (|d| <= max_shift) is moving the flat array by d: no row runs into the next."""
    h, w = img.shape
    stride = w + 2 * max_shift
    out[:] = 0.0
    for r in range(h):
        for c in range(w):
            out[r * stride + max_shift + c] = img[r, c]


@njit(cache=True, nogil=True)
def window_scores(live, keys, key_col_energy, lo, hi, max_shift, scores, profile):
    """Normalised cross-correlation of ``live`` (float32 (H, W), normalised) with keyframes
    ``lo..hi-1`` at every shift -max_shift..max_shift (px, match.ShiftBank's convention:
    live column x' + d against keyframe column x'), over the columns where they overlap.
    ``keys`` (N, H * (W + 2 max_shift)) float32: the normalised keyframes laid out by
    :func:`pad_rows`; ``key_col_energy`` (N, W): each keyframe's sum of squares per
    column. Writes ``scores`` (hi - lo, 2 max_shift + 1) and ``profile`` (hi - lo,),
    each keyframe's best score."""
    h, w = live.shape
    m = max_shift
    n_s = 2 * m + 1
    size = keys.shape[1]
    lp = np.empty(size, np.float32)
    pad_rows(live, m, lp)
    live_col = np.zeros(w)
    for r in range(h):
        for c in range(w):
            x = np.float64(live[r, c])
            live_col[c] += x * x
    live_energy = np.zeros(n_s)
    for j in range(n_s):
        d = j - m
        for x in range(max(0, -d), min(w, w - d)):
            live_energy[j] += live_col[x + d]
    for k in range(lo, hi):
        key = keys[k, m:size - m]
        kce = key_col_energy[k]
        best = -np.inf
        for j in range(n_s):
            d = j - m
            ke = 0.0
            for x in range(max(0, -d), min(w, w - d)):
                ke += kce[x]
            dot = np.float64(_dot(key, lp[m + d:size - m + d]))
            s = dot / math.sqrt(max(ke * live_energy[j], 1e-12))
            scores[k - lo, j] = s
            if s > best:
                best = s
        profile[k - lo] = best


@njit(cache=True, nogil=True)
def match_frame(img, patch, keys, key_col_energy, lo, hi, max_shift, live, scores, profile):
    """One repeat step's matching in one call: ``live`` <- normalise(img), then
    :func:`window_scores` against keyframes lo..hi-1."""
    normalise(img, patch, live)
    window_scores(live, keys, key_col_energy, lo, hi, max_shift, scores, profile)


@njit(cache=True, nogil=True)
def along_search(profile, turn, route_m, lo, s, sig2, prior_weight):
    """The search of RepeatController._along_update over a window's ``profile`` (best
    score per keyframe lo..lo+K-1): (j, refine, usable mean) with ``j`` the keyframe
    (window index) of the highest score minus ``prior_weight`` (distance from ``s`` /
    sigma)^2 among those not turning in place (``turn``), -1 when there is none;
    ``refine`` whether both neighbours are usable too (the parabolic refinement); the
    mean of the usable scores (summed in index order: numpy's mean sums pairwise, so
    it agrees to rounding)."""
    k = profile.shape[0]
    best = -np.inf
    j = -1
    total = 0.0
    count = 0
    for i in range(k):
        if turn[lo + i]:
            continue
        v = profile[i]
        total += v
        count += 1
        if prior_weight > 0:
            d = route_m[lo + i] - s
            v = v - prior_weight * (d * d / sig2)
        if j < 0 or v > best:
            best = v
            j = i
    if j < 0:
        return -1, False, math.nan
    refine = 0 < j < k - 1 and not turn[lo + j - 1] and not turn[lo + j + 1]
    return j, refine, total / count
