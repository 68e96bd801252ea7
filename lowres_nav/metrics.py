"""The cheap percepts of the low-resolution navigator, one pure function each.

Every function takes the 24x32 (rows x columns) uint8 frame made by
:func:`downsample` unless its docstring says otherwise, allocates little and
does no I/O. Image coordinates: column 0 is the left edge, row 0 the top.
"""

from __future__ import annotations

import math
from functools import lru_cache

import cv2
import numpy as np

#: Size of the working image (width, height) in pixels.
WIDTH, HEIGHT = 32, 24
#: Column of the image centre, pixels (0 = left edge).
CENTER_COL = (WIDTH - 1) / 2.0

_LN2 = math.log(2.0)


# ---------------------------------------------------------------------------
# downsampling
# ---------------------------------------------------------------------------
def downsample(frame: np.ndarray) -> np.ndarray:
    """Grayscale or BGR uint8 frame of any size >= 32x24 -> (24, 32) uint8.

    Uses area averaging (``cv2.INTER_AREA``) after ``cv2.cvtColor`` for BGR
    (BGRA) frames. Raises ``ValueError`` naming what is wrong for
    non-arrays, a wrong dtype, a wrong number of channels, or an empty or
    too-small frame.
    """
    if not isinstance(frame, np.ndarray):
        raise ValueError(f"frame must be a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise ValueError(f"frame must be uint8, got dtype {frame.dtype}")
    if frame.size == 0:
        raise ValueError(f"frame is empty (shape {frame.shape})")
    if frame.ndim == 3:
        channels = frame.shape[2]
        if channels == 1:
            frame = frame[:, :, 0]
        elif channels not in (3, 4):
            raise ValueError(f"frame must be grayscale or BGR, got {channels} channels")
    elif frame.ndim != 2:
        raise ValueError(f"frame must be 2-D (gray) or 3-D (BGR), got {frame.ndim} dimensions")
    h, w = frame.shape[:2]
    if h < HEIGHT or w < WIDTH:
        raise ValueError(f"frame is {w}x{h} pixels, smaller than {WIDTH}x{HEIGHT}")
    if frame.ndim == 3:
        code = cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        frame = cv2.cvtColor(frame, code)
    if h == HEIGHT and w == WIDTH:
        return np.ascontiguousarray(frame)
    return cv2.resize(frame, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)


# ---------------------------------------------------------------------------
# histogram, entropy, Jeffrey divergence
# ---------------------------------------------------------------------------
def histogram(img: np.ndarray) -> np.ndarray:
    """Grey-level histogram with exactly 256 bins (counts of pixels, int64)."""
    return np.bincount(img.ravel(), minlength=256)


#: counts below this use lookup tables (a 32x24 image has 768 pixels; kept small to stay in cache)
_TABLE_SIZE = 1024
_COUNTS = np.arange(_TABLE_SIZE, dtype=np.float64)
#: log2(n), with log2(0) := 0 so that 0 log 0 = 0
LOG2_TABLE = np.log2(np.maximum(_COUNTS, 1.0))
#: n with an empty bin smoothed to half a count, and its natural log
SMOOTHED_TABLE = np.maximum(_COUNTS, 0.5)
LN_SMOOTHED_TABLE = np.log(SMOOTHED_TABLE)
for _t in (LOG2_TABLE, SMOOTHED_TABLE, LN_SMOOTHED_TABLE):
    _t.setflags(write=False)


#: bits: two entropies this close are a tie (the open-side test: the reference and the
#: compiled kernel compute them to 1e-12 bits, so each orders an exact tie its own way)
OPEN_SIDE_TIE_BITS = 1e-9


def entropy(hist: np.ndarray) -> float:
    """Shannon entropy, in bits, of the normalised histogram.

    ``H = -sum p_i log2 p_i`` with ``0 log 0 = 0``; an all-zero histogram has
    entropy 0. Range 0..log2(len(hist)) (0..8 bits for 256 bins). Integer
    histograms of up to 1023 samples use a table of log2(n):
    ``H = log2 N - sum n log2 n / N``.
    """
    total = hist.sum()
    if total <= 0:
        return 0.0
    if hist.dtype.kind in "iu" and total < _TABLE_SIZE:
        h = math.log2(total) - float(np.dot(hist, LOG2_TABLE[hist])) / float(total)
    else:
        total = float(total)
        nz = np.asarray(hist, dtype=np.float64)
        nz = nz[nz > 0]
        h = math.log2(total) - float(np.dot(nz, np.log2(nz))) / total
    return h if h > 0.0 else 0.0


def entropy_from_ln(hist: np.ndarray, ln_smoothed: np.ndarray, total: float) -> float:
    """:func:`entropy` (bits) of an integer histogram with ``total`` samples, given
    ``ln_smoothed = LN_SMOOTHED_TABLE[hist]`` (the lookup the divergence needs
    anyway; empty bins are multiplied by their count 0, so smoothing is moot)."""
    if total <= 0:
        return 0.0
    h = math.log2(total) - float(np.dot(hist, ln_smoothed)) / (total * _LN2)
    return h if h > 0.0 else 0.0


def jeffrey_divergence(hist_p: np.ndarray, hist_q: np.ndarray) -> float:
    """Jeffrey divergence ``J = sum (p_i - q_i) ln(p_i / q_i)`` in nats.

    ``p`` and ``q`` are the normalised histograms. J is symmetric, 0 for equal
    histograms and always finite. Smoothing of empty bins: a bin that is empty
    in one histogram but not in the other is given half a count (``0.5 / N``
    for a histogram of ``N`` samples) in the empty one; bins empty in both
    contribute nothing. When no bin is empty this is exactly
    ``KL(p||q) + KL(q||p)``. Two empty histograms give 0.
    """
    sp = hist_p.sum()
    sq = hist_q.sum()
    if sp <= 0 or sq <= 0:
        return 0.0
    if (sp == sq and sp < _TABLE_SIZE and hist_p.dtype.kind in "iu"
            and hist_q.dtype.kind in "iu"):
        # equal totals: bins empty in both give 0 * 0, so smoothing every bin is the same
        return jeffrey_from_tables(SMOOTHED_TABLE[hist_p], LN_SMOOTHED_TABLE[hist_p],
                                   SMOOTHED_TABLE[hist_q], LN_SMOOTHED_TABLE[hist_q], float(sp))
    p = np.asarray(hist_p, dtype=np.float64) / float(sp)
    q = np.asarray(hist_q, dtype=np.float64) / float(sq)
    used = (p > 0.0) | (q > 0.0)
    p = p[used]
    q = q[used]
    p[p == 0.0] = 0.5 / float(sp)
    q[q == 0.0] = 0.5 / float(sq)
    return float(np.dot(p - q, np.log(p / q)))


def jeffrey_from_tables(sp: np.ndarray, lnp: np.ndarray, sq: np.ndarray, lnq: np.ndarray,
                        total: float) -> float:
    """Jeffrey divergence (nats) of two histograms with the same total count.

    ``sp``/``sq`` are the smoothed counts (empty bins = 0.5) and ``lnp``/``lnq``
    their natural logs, as looked up in ``SMOOTHED_TABLE`` and
    ``LN_SMOOTHED_TABLE``; the navigator caches the home frame's lookups.
    """
    return max(float(np.dot(sp - sq, lnp - lnq)) / total, 0.0)


# ---------------------------------------------------------------------------
# ceiling lights
# ---------------------------------------------------------------------------
@lru_cache(maxsize=32)
def top_triangle_mask(height: int = HEIGHT, width: int = WIDTH, apex: int | None = None
                      ) -> np.ndarray:
    """Boolean mask of the pixels whose centres lie above both image diagonals.

    The diagonals run corner to corner; the region above both is the triangle
    whose base is the top edge and whose apex is the image centre, where the
    ceiling of a corridor appears. ``apex`` (a row, px) moves the apex down the
    centre column: a camera tilted up sees the corridor's vanishing point, where
    its ceiling lights converge, below the image centre.
    """
    rows = np.arange(height, dtype=np.float64)[:, None] + 0.5
    cols = np.arange(width, dtype=np.float64)[None, :] + 0.5
    slope = (height / 2.0 if apex is None else float(apex)) / (width / 2.0)
    mask = (rows < cols * slope) & (rows < (width - cols) * slope)
    mask.setflags(write=False)
    return mask


@lru_cache(maxsize=32)
def _triangle_index(height: int, width: int, apex: int | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    mask = top_triangle_mask(height, width, apex)
    flat = np.flatnonzero(mask.ravel())
    cols = (flat % width).astype(np.float64)
    flat.setflags(write=False)
    cols.setflags(write=False)
    return flat, cols


@lru_cache(maxsize=32)
def _triangle_col_index(height: int, width: int, apex: int | None = None) -> np.ndarray:
    flat, _ = _triangle_index(height, width, apex)
    col = (flat % width).astype(np.intp)
    col.setflags(write=False)
    return col


def _triangle_bright(img: np.ndarray, threshold: int,
                     reject_low: bool) -> tuple[np.ndarray, np.ndarray]:
    """(mask, columns) of the top-triangle pixels >= threshold; with ``reject_low``
    the columns that are also bright in the lower half of the image are masked out."""
    h, w = img.shape[:2]
    flat, cols = _triangle_index(h, w)
    bright = img.take(flat) >= threshold
    if reject_low:
        lower = img[h // 2:]
        if lower.max() >= threshold:  # the usual case skips this: nothing bright low down
            bright &= ~(lower >= threshold).any(axis=0).take(_triangle_col_index(h, w))
    return bright, cols


def light_pixels(img: np.ndarray, threshold: int) -> np.ndarray:
    """Columns (pixels) of the top-triangle pixels whose grey level >= threshold."""
    bright, cols = _triangle_bright(img, threshold, False)
    return cols[bright]


def ceiling_light_pixels(img: np.ndarray, threshold: int) -> np.ndarray:
    """Like :func:`light_pixels`, but a column that is also bright in the lower
    half of the image does not count: ceiling lights never reach below the
    image centre, while a lit vending machine, a window or a glass door
    reflection standing on the floor does. Returns the columns (pixels)."""
    bright, cols = _triangle_bright(img, threshold, True)
    return cols[bright]


def ceiling_light_stats(img: np.ndarray, threshold: int, reject_low: bool = True
                        ) -> tuple[int, float | None]:
    """(count, mean column px or None) of the ceiling-light pixels, as
    :func:`ceiling_light_pixels` (``reject_low``) or :func:`light_pixels` find them,
    without building the list of columns."""
    bright, cols = _triangle_bright(img, threshold, reject_low)
    n = int(np.count_nonzero(bright))
    return n, (float(np.dot(bright, cols)) / n if n else None)


@lru_cache(maxsize=8)
def _square(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_RECT, (size, size))


def light_background(img: np.ndarray, size: int = 5) -> np.ndarray:
    """Grey-level opening of ``img`` with a ``size`` x ``size`` square (uint8, grey levels).

    The opening keeps every bright structure that contains a whole square and
    flattens the narrower ones to their surround: walls, sky and large windows
    stay, a ceiling light (at 32x24 one to four pixels across) becomes the
    ceiling around it. ``img - light_background(img)`` is the white top-hat.
    """
    return cv2.morphologyEx(img, cv2.MORPH_OPEN, _square(size))


def peak_light_mask(img: np.ndarray, **params) -> tuple[np.ndarray, float]:
    """Ceiling-light pixels found as compact bright peaks: (mask of shape ``img.shape``,
    acceptance level in grey levels; 255 when nothing is found). ``params`` as for
    :func:`peak_lights`."""
    h, w = img.shape[:2]
    keep, _, level = peak_lights(img, **params)
    mask = np.zeros(h * w, bool)
    mask[keep] = True
    return mask.reshape(h, w), level


def peak_light_stats(img: np.ndarray, **params) -> tuple[int, float | None]:
    """(count, column px or None) of :func:`peak_lights`' lights: the mean of their
    columns weighted by how far each stands above the acceptance level, so the
    strongest fixtures count most. ``params`` as for :func:`peak_lights`."""
    keep, weight, _ = peak_lights(img, **params)
    if not keep.size:
        return 0, None
    w = img.shape[1]
    return int(keep.size), float(np.dot(weight, keep % w) / weight.sum())


def peak_lights(img: np.ndarray, *, threshold: int = 230, contrast: float = 30.0,
                ratio: float = 1.5, ceiling_ratio: float = 1.6, spread: float = 60.0,
                background_px: int = 5, reject_low: bool = True, streak_rows: int = 3,
                streak_mid: float = 0.5, apex: int | None = None,
                ceiling_quantile: float = 0.5, outward_px: int = 0
                ) -> tuple[np.ndarray, np.ndarray, float]:
    """Ceiling lights as compact bright peaks: (flat indices of the light pixels, their
    weights, the acceptance level).

    A ceiling light is small and much brighter than the ceiling around it, but
    at 32x24 a small fixture is averaged with its surround and can read no
    brighter than a white wall, and auto-exposure moves every grey level from
    frame to frame -- so no fixed threshold serves. A top-triangle pixel is a
    candidate when

    * it stands at least ``contrast`` grey levels and ``ratio`` times above its
      local background (:func:`light_background`, ``background_px`` square: so
      walls, sky and windows, wider than a light, are never candidates), and it
      is at least ``ceiling_ratio`` times the ceiling's level, the median of the
      top triangle (a light outshines the ceiling it hangs in, whatever the
      exposure; the median is not moved by white walls in the triangle's
      corners); or
    * it reaches ``threshold`` (the 2008 method's saturated-light test, which
      also catches panels too large to be peaks).

    With ``reject_low`` a candidate is dropped when its column holds, below the
    triangle's apex, a pixel at ``threshold`` or a wide bright structure (the
    background) less than ``spread`` grey levels darker than the candidate:
    ceiling lights never reach below the centre, a lit vending machine, a white
    wall or a window does. A candidate is also dropped when the ``streak_rows``
    pixels below it all stay brighter than ``streak_mid`` of the way from the
    ceiling's level up to it: a light hangs in a darker ceiling, while a lit patch
    of wall just under the ceiling (the scallop a downlight throws on a white
    wall) runs on down the wall.

    Lights in one view are of a similar brightness: of the remaining candidates
    only those within ``spread`` grey levels of the brightest are kept, and that
    level is returned; a pixel's weight is its excess over it (grey levels).

    ``apex``: the top triangle's apex row (default the centre, see
    :func:`top_triangle_mask`).
    """
    h, w = img.shape[:2]
    flat, cols = _triangle_index(h, w, apex)
    low_row = h // 2 if apex is None else int(apex)
    bg = light_background(img, background_px)
    v = img.take(flat).astype(np.int16)
    b = bg.take(flat).astype(np.int16)
    median = float(np.partition(v, v.size // 2)[v.size // 2])
    k = int(ceiling_quantile * (v.size - 1))
    ceiling = median if k == v.size // 2 else float(np.partition(v, k)[k])
    peak = (v - b >= contrast) & (v >= ratio * b) & (v >= ceiling_ratio * ceiling)
    cand = peak | (v >= threshold)
    if reject_low and cand.any():
        col_index = _triangle_col_index(h, w, apex)
        low = img[low_row:]
        if low.max() >= threshold:  # saturated below the apex: not a ceiling light's column
            cand &= ~(low >= threshold).any(axis=0).take(col_index)
        # a wide bright structure below the apex (a wall, a lit box, a window) almost as
        # bright as the candidate above it: the candidate is part of it, not a light
        below = bg[low_row:].max(axis=0).astype(np.int16).take(col_index)
        cand &= below <= v - spread
    if streak_rows > 0 and cand.any():
        under = _rows_below_min(img, streak_rows).take(flat)
        cand &= under < ceiling + streak_mid * (v - ceiling)
    if outward_px > 1 and cand.any():
        side = _outward_max(img, outward_px).take(flat)
        cand &= side < median + streak_mid * (v - median)
    if not cand.any():
        return np.zeros(0, np.intp), np.zeros(0), 255.0
    level = float(v[cand].max()) - spread
    keep = cand & (v > level)
    return flat[keep], (v[keep] - level).astype(np.float64), level


def _outward_max(img: np.ndarray, n: int) -> np.ndarray:
    """Per pixel, the brightest of the pixels 2..``n`` columns away from it on the side
    away from the image's centre column (int16; 0 where there are none)."""
    h, w = img.shape[:2]
    a = img.astype(np.int16)
    out = np.zeros((h, w), np.int16)
    half = w // 2
    for k in range(2, n + 1):
        np.maximum(out[:, k:half], a[:, :half - k], out=out[:, k:half])
        np.maximum(out[:, half:w - k], a[:, half + k:], out=out[:, half:w - k])
    return out


def _rows_below_min(img: np.ndarray, n: int) -> np.ndarray:
    """Per pixel, the darkest of the ``n`` pixels below it in its column (int16; 32767
    for the bottom rows, which have none)."""
    h, w = img.shape[:2]
    a = img.astype(np.int16)
    out = np.full((h, w), 32767, np.int16)
    for k in range(1, min(n, h - 1) + 1):
        np.minimum(out[:h - k], a[k:], out=out[:h - k])
    return out


def light_centroid(img: np.ndarray, threshold: int) -> float | None:
    """Mean column, in pixels, of the bright pixels in the image's top triangle.

    Pixels with grey level ``>= threshold`` whose centres lie above both
    diagonals count. Column 0 is the left edge; 15.5 is the centre of a
    32-column image. Returns ``None`` when no pixel qualifies.
    """
    cols = light_pixels(img, threshold)
    if cols.size == 0:
        return None
    return float(cols.mean())


def texture(img: np.ndarray) -> float:
    """How much detail the view holds, whatever the exposure (1/px).

    ``mean(|E(x+1, y) - E(x, y)| + |E(x, y+1) - E(x, y)|) / mean(E)`` over the
    pixels that have both neighbours: the mean grey-level step to the right
    and lower neighbour as a fraction of the mean grey level. 0 for a blank
    view; a ratio, so an exposure change does not move it. Measured at 32x24:
    real corridor views 0.14-0.31, real blank walls 0.02-0.04 (where the
    histogram entropy still read 6.3 bits, as high as a corridor, because the
    wall's shading spans many grey levels); simulated corridors 0.07-0.21.
    """
    a = img.astype(np.int16)
    steps = np.abs(a[:-1, 1:] - a[:-1, :-1]).sum() + np.abs(a[1:, :-1] - a[:-1, :-1]).sum()
    mean = float(a.sum()) / a.size
    if mean <= 0.0:
        return 0.0
    return float(steps) / ((a.shape[0] - 1) * (a.shape[1] - 1) * mean)


# ---------------------------------------------------------------------------
# homing
# ---------------------------------------------------------------------------
def homing_sad(cur: np.ndarray, home: np.ndarray) -> np.ndarray:
    """Mean absolute difference (grey levels) for the shifts d = -1, 0, +1.

    Entry ``k`` compares ``cur[:, x]`` with ``home[:, x + d]`` (``d = k - 1``)
    over the columns where both exist. Returns a float64 array of 3 values.
    """
    h, w = cur.shape[:2]
    l1 = cv2.NORM_L1
    out = np.array((cv2.norm(cur[:, 1:], home[:, :-1], l1),
                    cv2.norm(cur, home, l1),
                    cv2.norm(cur[:, :-1], home[:, 1:], l1)))
    out[0] /= h * (w - 1)
    out[1] /= h * w
    out[2] /= h * (w - 1)
    return out


def home_shift_stack(home: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Precompute ``home`` for :func:`homing_sad_stacked`.

    Returns (stack, mask, counts): ``stack[k][:, x] = home[:, x + d]`` for
    d = k - 1 where that column exists (float32), ``mask`` 1 there and 0
    elsewhere, and ``counts`` the number of compared pixels per shift.
    """
    h, w = home.shape
    stack = np.zeros((3, h, w), np.float32)
    mask = np.zeros((3, h, w), np.float32)
    hf = home.astype(np.float32)
    stack[0, :, 1:], mask[0, :, 1:] = hf[:, :-1], 1.0
    stack[1], mask[1] = hf, 1.0
    stack[2, :, :-1], mask[2, :, :-1] = hf[:, 1:], 1.0
    return stack, mask, mask.sum(axis=(1, 2))


def homing_sad_stacked(cur: np.ndarray, stack: np.ndarray, mask: np.ndarray,
                       counts: np.ndarray) -> np.ndarray:
    """:func:`homing_sad` of ``cur`` against a home prepared by :func:`home_shift_stack`."""
    diff = np.abs(stack - cur)
    diff *= mask
    return diff.sum(axis=(1, 2)) / counts


def shift_from_sad(sad) -> int:
    """The shift d in {-1, 0, +1} with the lowest SAD; ties go to 0, then -1.

    ``sad`` is any 3-sequence (d = -1, 0, +1), e.g. :func:`homing_sad`'s array.
    """
    m, z, p = (float(v) for v in sad)
    if z <= m and z <= p:
        return 0
    return -1 if m <= p else 1


def homing_shift(cur: np.ndarray, home: np.ndarray) -> int:
    """Shift d in {-1, 0, +1} (pixels) minimising the mean |cur[:, x] - home[:, x+d]|.

    d = +1 means the scene now appears one column left of where it was in the
    home frame, i.e. the robot has yawed right of its home heading: steer left
    (omega > 0) to come back. Ties prefer 0.
    """
    return shift_from_sad(homing_sad(cur, home))


# ---------------------------------------------------------------------------
# time to contact
# ---------------------------------------------------------------------------
@lru_cache(maxsize=8)
def ttc_operators(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Matrices that turn a (height, width) image m into ``G`` of its interior.

    The five-point derivative along x, multiplied by x (which depends only on
    the column), is one matrix product ``m @ KX`` (shape (width, width - 4));
    along y, multiplied by y (which depends only on the row), is ``KY @ m``
    ((height - 4, height)). Both are in units of 12 x the derivative.
    """
    def deriv(n: int) -> np.ndarray:
        d = np.zeros((n - 4, n), np.float32)
        for i in range(n - 4):
            d[i, i:i + 5] = (1.0, -8.0, 0.0, 8.0, -1.0)
        return d

    x = np.arange(2, width - 2, dtype=np.float32) - (width - 1) / 2.0
    y = np.arange(2, height - 2, dtype=np.float32) - (height - 1) / 2.0
    kx = np.ascontiguousarray(deriv(width).T * x[None, :])
    ky = np.ascontiguousarray(y[:, None] * deriv(height))
    kx.setflags(write=False)
    ky.setflags(write=False)
    return kx, ky


def time_to_contact(prev: np.ndarray, cur: np.ndarray) -> float:
    """Horn-Fang-Masaki time to contact with a fronto-parallel plane, in frames.

    ``tau = -sum(G^2) / sum(G * E_t)`` with ``G = x E_x + y E_y``, where x and y
    are pixel coordinates from the image centre and ``E_t = cur - prev`` (grey
    levels per frame). ``E_x`` and ``E_y`` are taken on the mean of the two
    frames with the five-point derivative ``(-1, 8, 0, -8, 1) / 12``: on a
    32x24 image the plain central difference under-reads gradients enough to
    bias tau low by 10-20 %. Sums run over pixels at least 2 from the border.
    Positive when approaching, negative when receding, ``inf`` when
    ``sum(G E_t) == 0`` (e.g. constant frames). Divide by the frame rate for
    seconds. Accepts uint8 or float32 frames.
    """
    a = prev.astype(np.float32, copy=False)
    b = cur.astype(np.float32, copy=False)
    m = a + b  # twice the mean; the factor cancels below
    kx, ky = ttc_operators(*m.shape)
    g = m[2:-2] @ kx  # 24 x E_x, times x
    g += ky @ m[:, 2:-2]  # + 24 y E_y: 24 G
    et = b[2:-2, 2:-2] - a[2:-2, 2:-2]
    den = float(np.vdot(g, et))  # 24 sum G E_t
    if den == 0.0 or not math.isfinite(den):
        return math.inf
    return -float(np.vdot(g, g)) / (24.0 * den)


def time_to_contact_foe(prev: np.ndarray, cur: np.ndarray, gain: bool = True,
                        region: float = 1.0) -> tuple[float, float, float]:
    """Time to contact with a fronto-parallel plane when the focus of expansion
    (FOE) is unknown: Horn, Fang and Masaki's second case.

    The constant-brightness constraint ``A E_x + B E_y + C G + E_t = 0``, with
    ``G = x E_x + y E_y`` (x, y from the image centre, px), is solved for
    (A, B, C) by least squares over the interior pixels (one 3x3 system). C is
    the expansion rate (1/frames); ``-A/C, -B/C`` is where the motion points
    in the image. :func:`time_to_contact` is the case A = B = 0, which is
    biased when the FOE is not the image centre -- a camera tilted up sees its
    direction of travel below the centre -- or when a yaw adds a sideways flow.
    With ``gain`` the previous frame is first scaled to the current one's mean,
    so an auto-exposure step (every grey level scaled) is not read as motion.
    ``region`` < 1 sums over the central ``region`` of the width and of the
    height only (x, y still from the image centre): what lies ahead, not the
    side walls that fill a wide lens's edges. Derivatives as in
    :func:`time_to_contact`. Returns (tau frames between the two images,
    positive approaching, ``inf`` when undetermined; FOE x, y px from the
    centre, NaN when undetermined).
    """
    a = prev.astype(np.float32)
    b = cur.astype(np.float32, copy=False)
    if gain:
        ma = float(a.mean())
        if ma > 0.0:
            a *= float(b.mean()) / ma
    m = a + b  # twice the mean frame
    rows, cols, dx, dy, wx, wy = _ttc_operators_region(*m.shape, region)
    x = np.empty((4, wy.shape[0], wx.shape[1]), np.float32)
    np.matmul(m[rows], dx, out=x[0])  # 24 E_x, on the region
    np.matmul(dy, m[:, cols], out=x[1])  # 24 E_y
    np.multiply(x[0], wx, out=x[2])
    x[2] += x[1] * wy  # 24 G
    np.subtract(b[rows, cols], a[rows, cols], out=x[3])  # E_t
    x = x.reshape(4, -1)
    n = (x[:3] @ x.T).tolist()  # X X^T | X E_t, (3, 4)
    return _foe_solve(n)


def _foe_solve(n: list[list[float]]) -> tuple[float, float, float]:
    """Solve ``[X X^T] (A, B, C) = -24 X E_t`` (the 3x4 normal matrix ``n``, Cramer's rule
    in floats: a 3x3 system is cheaper by hand than through LAPACK); (tau, FOE x, y)."""
    (p, q, r, u), (_, s, t, v), (_, _, w, z) = n  # symmetric: n[1][0] = q, ...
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


@lru_cache(maxsize=16)
def _ttc_operators_region(height: int, width: int, region: float) -> tuple:
    """For :func:`time_to_contact_foe` on the central ``region``: the image rows and
    columns of the region's interior pixels, the five-point x-derivative matrix
    restricted to its columns ((width, nc)), the y-derivative one restricted to its
    rows ((nr, height)), and the x (1, nc) and y (nr, 1) coordinates from the centre."""
    dx, dy, wx, wy = _ttc_derivatives(height, width)
    ri, ci = _central(height, width, region) if region < 1.0 else (slice(None), slice(None))
    rows = slice((ri.start or 0) + 2, (ri.stop if ri.stop is not None else height - 4) + 2)
    cols = slice((ci.start or 0) + 2, (ci.stop if ci.stop is not None else width - 4) + 2)
    out = (rows, cols, np.ascontiguousarray(dx[:, ci]), np.ascontiguousarray(dy[ri]),
           np.ascontiguousarray(wx[:, ci]), np.ascontiguousarray(wy[ri]))
    for arr in out[2:]:
        arr.setflags(write=False)
    return out


@lru_cache(maxsize=16)
def central_slices(height: int, width: int, region: float) -> tuple[slice, slice]:
    """(rows, columns) of the central ``region`` (fraction of each side) of an image:
    for 24x32 and 0.5, rows 6-17 and columns 8-23."""
    def span(n: int) -> slice:
        half = max(2, int(round(0.5 * region * n)))
        return slice(max(n // 2 - half, 0), min(n // 2 + half, n))

    return span(height), span(width)


@lru_cache(maxsize=16)
def _central(height: int, width: int, region: float) -> tuple[slice, slice]:
    """:func:`central_slices` of a (height, width) image as slices of its interior
    (height-4, width-4) array, which starts 2 px in."""
    def inner(sl: slice, n: int) -> slice:
        return slice(max(sl.start, 2) - 2, min(sl.stop, n - 2) - 2)

    rows, cols = central_slices(height, width, region)
    return inner(rows, height), inner(cols, width)


@lru_cache(maxsize=8)
def _ttc_derivatives(height: int, width: int) -> tuple[np.ndarray, ...]:
    """Five-point derivative matrices along x ((width, width-4)) and y
    ((height-4, height)) of the interior, and the x (row vector) and y (column
    vector) coordinates from the image centre of the interior pixels."""
    def deriv(n: int) -> np.ndarray:
        d = np.zeros((n - 4, n), np.float32)
        for i in range(n - 4):
            d[i, i:i + 5] = (1.0, -8.0, 0.0, 8.0, -1.0)
        return d

    dx = np.ascontiguousarray(deriv(width).T)
    dy = deriv(height)
    wx = (np.arange(2, width - 2, dtype=np.float32) - (width - 1) / 2.0)[None, :]
    wy = (np.arange(2, height - 2, dtype=np.float32) - (height - 1) / 2.0)[:, None]
    for arr in (dx, dy, wx, wy):
        arr.setflags(write=False)
    return dx, dy, wx, wy


# ---------------------------------------------------------------------------
# side strips for landmark saliency
# ---------------------------------------------------------------------------
def gradient_histogram(strip: np.ndarray, bins: int = 32, bin_width: int = 4) -> np.ndarray:
    """Histogram (counts) of gradient magnitude ``|E_x| + |E_y|`` over a strip.

    Forward differences on the interior; magnitudes in grey levels per pixel,
    binned in ``bins`` fixed bins of ``bin_width`` levels, the last bin
    collecting everything above.
    """
    s = strip.astype(np.int16)
    mag = np.abs(s[:-1, 1:] - s[:-1, :-1]) + np.abs(s[1:, :-1] - s[:-1, :-1])
    idx = np.minimum(mag // bin_width, bins - 1)
    return np.bincount(idx.ravel(), minlength=bins)


@lru_cache(maxsize=8)
def _strip_layout(height: int, width: int, strip: int, bins: int, bin_width: int):
    """Flat indices of each strip pixel that has a right and a lower neighbour
    inside its strip (left strip first), stacked with those of the two
    neighbours as a (3, n) array; the magnitude-to-bin table; and the
    per-pixel offset that puts the right strip's bins after the left's."""
    cols = np.r_[0:strip - 1, width - strip:width - 1]
    base = (np.arange(height - 1)[:, None] * width + cols[None, :]).ravel()
    index = np.stack([base, base + 1, base + width])
    lut = np.minimum(np.arange(511) // bin_width, bins - 1).astype(np.intp)
    offset = np.where(np.tile(cols, height - 1) >= strip - 1, bins, 0).astype(np.intp)
    for a in (index, lut, offset):
        a.setflags(write=False)
    return index, lut, offset


def side_strip_counts(img: np.ndarray, strip: int, bins: int = 32,
                      bin_width: int = 4) -> np.ndarray:
    """:func:`side_strip_histograms` as one flat array: left bins, then right bins."""
    index, lut, offset = _strip_layout(*img.shape[:2], strip, bins, bin_width)
    px = img.take(index).astype(np.int16)  # pixel, right neighbour, lower neighbour
    mag = np.abs(px[1:] - px[0]).sum(axis=0)
    keys = lut.take(mag)
    keys += offset
    return np.bincount(keys, minlength=2 * bins)


def side_strip_histograms(img: np.ndarray, strip: int, bins: int = 32,
                          bin_width: int = 4) -> np.ndarray:
    """Gradient-magnitude histograms of the left and right ``strip`` columns.

    Row 0 equals ``gradient_histogram(img[:, :strip])`` and row 1
    ``gradient_histogram(img[:, -strip:])``, computed in one pass over the two
    strips. Returns a (2, bins) int64 array of counts.
    """
    return side_strip_counts(img, strip, bins, bin_width).reshape(2, bins)
