"""The navigator's side of the fused kernel: the state arrays and the two calls a step makes.

:class:`FusedPercepts` holds what the percepts remember between frames (the home view,
the last ``ttc_baseline_frames`` working images, the previous side-strip histograms)
in numpy arrays the compiled code updates in place, and the configuration as two
parameter arrays, so that a step is ``downsample(frame)`` then ``percepts(img, apex)``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import metrics
from ..config import NavigatorConfig
from . import _jit as K

#: percept names in the order of the output vector (FusedPercepts.out)
OUTPUTS = ("entropy", "n_light", "light_col", "jeffrey", "sad_minus", "sad_zero", "sad_plus",
           "shift", "ttc", "foe_y", "had_past", "texture", "x_left", "y_left", "p_left",
           "x_right", "y_right", "p_right")
assert len(OUTPUTS) == K.N_OUT


def _probe_gray_formula(channels: int) -> tuple[int, int, int, int] | None:
    """Which of GRAY_FORMULAS the installed OpenCV's cvtColor uses for ``channels``-channel
    frames (it depends on the build: the 5.x wheels convert through Intel IPP), found on
    a fixed random sample of colours plus the colours where the formulas disagree most
    often; None when none matches (the kernel then leaves the conversion to cv2)."""
    import cv2

    rng = np.random.default_rng(20261216)
    # 24x32 frames: the fused pass at factor 1 is the per-pixel conversion itself
    probe = rng.integers(0, 256, (64, K.H, K.W, channels), dtype=np.uint8)
    code = cv2.COLOR_BGR2GRAY if channels == 3 else cv2.COLOR_BGRA2GRAY
    got = np.empty((K.H, K.W), np.uint8)
    for formula in K.GRAY_FORMULAS:
        for frame in probe:
            K.downsample_bgr(frame, got, *formula)
            if not np.array_equal(got, cv2.cvtColor(frame, code)):
                break
        else:
            return formula
    return None


_GRAY: dict[int, tuple[int, int, int, int] | None] = {}


def gray_formula(channels: int) -> tuple[int, int, int, int] | None:
    """:func:`_probe_gray_formula`, probed once per process."""
    if channels not in _GRAY:
        _GRAY[channels] = _probe_gray_formula(channels)
    return _GRAY[channels]


def downsample(frame: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """:func:`lowres_nav.metrics.downsample`, bit for bit: gray or BGR(A) uint8 frames whose
    sides are whole multiples of 32x24 (320x240, 640x480, ...) go through the fused
    compiled pass (BGR only when the installed OpenCV's gray formula is one the kernel
    knows, see :func:`gray_formula`); any other frame (and every invalid one, for its
    error) through the reference itself."""
    if type(frame) is np.ndarray and frame.dtype == np.uint8 and frame.flags.c_contiguous:
        shape = frame.shape
        h, w = shape[0], shape[1] if len(shape) > 1 else 0
        if h >= K.H and w >= K.W and not h % K.H and not w % K.W:
            if out is None:
                out = np.empty((K.H, K.W), np.uint8)
            if len(shape) == 2:
                K.downsample_gray(frame, out)
                return out
            if len(shape) == 3 and shape[2] in (3, 4):
                formula = _GRAY.get(shape[2], 0)
                if formula == 0:
                    formula = gray_formula(shape[2])
                if formula is not None:
                    K.downsample_bgr(frame, out, *formula)
                    return out
    return metrics.downsample(frame)


class FusedPercepts:
    """Per-frame percepts of a :class:`~lowres_nav.navigator.Navigator` with this config."""

    def __init__(self, config: NavigatorConfig) -> None:
        cfg = config
        self.config = cfg
        h, w = metrics.HEIGHT, metrics.WIDTH
        ip = np.zeros(K.N_IP, np.int64)
        fp = np.zeros(K.N_FP, np.float64)
        ip[K.I_DETECTOR] = 0 if cfg.light_detector == "threshold" else 1
        ip[K.I_THRESHOLD] = cfg.light_threshold
        ip[K.I_BACKGROUND_PX] = cfg.light_background_px
        ip[K.I_REJECT_LOW] = int(cfg.reject_low_bright)
        ip[K.I_STREAK_ROWS] = cfg.light_streak_rows
        ip[K.I_OUTWARD_PX] = cfg.light_outward_px
        fp[K.F_CONTRAST] = cfg.light_contrast
        fp[K.F_RATIO] = cfg.light_ratio
        fp[K.F_CEILING_RATIO] = cfg.light_ceiling_ratio
        fp[K.F_SPREAD] = cfg.light_spread
        fp[K.F_STREAK_MID] = cfg.light_streak_mid
        fp[K.F_CEILING_QUANTILE] = cfg.light_ceiling_quantile
        # the same regions as the navigator's numpy path, from the reference's own helpers
        foe = cfg.ttc_method == "foe"
        ip[K.I_TTC_FOE] = int(foe)
        rows, cols = metrics._ttc_operators_region(h, w, cfg.ttc_region)[:2]
        ip[K.I_TTC_R0], ip[K.I_TTC_R1] = rows.indices(h)[:2]
        ip[K.I_TTC_C0], ip[K.I_TTC_C1] = cols.indices(w)[:2]
        half = max(2, int(round(w * cfg.homing_width / 2)))
        ip[K.I_HOME_C0], ip[K.I_HOME_C1] = w // 2 - half, w // 2 + half
        r_tex, c_tex = metrics.central_slices(h, w, min(1.0, cfg.px_scale))
        ip[K.I_TEX_R0], ip[K.I_TEX_R1] = r_tex.indices(h)[:2]
        ip[K.I_TEX_C0], ip[K.I_TEX_C1] = c_tex.indices(w)[:2]
        strip = max(2, int(round(w * cfg.strip_fraction)))
        ip[K.I_STRIP], ip[K.I_GRAD_BINS], ip[K.I_GRAD_BIN_WIDTH] = \
            strip, cfg.grad_bins, cfg.grad_bin_width
        n = float((h - 1) * (strip - 1))  # as Navigator._strip_consts
        fp[K.F_STRIP_N], fp[K.F_STRIP_LOG2N], fp[K.F_STRIP_INV_N_LN2] = \
            n, math.log2(n), 1.0 / (n * math.log(2.0))
        # saliency.make_saliency's constants
        sx, sy = cfg.saliency_sigma_x, cfg.saliency_sigma_y
        fp[K.F_SAL_INV_XMAX] = 1.0 / math.log2(cfg.grad_bins)
        fp[K.F_SAL_INV_Y] = 1.0 / cfg.saliency_y_scale
        fp[K.F_SAL_A] = 1.0 / (2.0 * sx * sx)
        fp[K.F_SAL_B] = 1.0 / (2.0 * sy * sy)
        fp[K.F_SAL_C] = 1.0 / (2.0 * math.pi * sx * sy)
        self.ip, self.fp = ip, fp
        self.home = np.zeros((h, w), np.uint8)
        self.home_sm = np.zeros(256)
        self.home_ln = np.zeros(256)
        self.past = np.zeros((cfg.ttc_baseline_frames if foe else 1, h, w), np.uint8)
        self.state = np.zeros(3, np.int64)
        self.strip_sm = np.zeros(2 * cfg.grad_bins)
        self.strip_ln = np.zeros(2 * cfg.grad_bins)
        self.work = np.zeros((2, h, w), np.uint8)
        #: the light pixels of the last frame (peak detector only)
        self.keep = np.zeros((h, w), np.bool_)
        #: the last frame's percepts, in the order of OUTPUTS
        self.out = np.zeros(K.N_OUT)
        self._hist = np.zeros(256, np.int64)  # scratch of set_home and open_side
        self._args = (self.home, self.home_sm, self.home_ln, self.past, self.state,
                      self.strip_sm, self.strip_ln, ip, fp, self.work, self.keep, self.out)

    def reset(self) -> None:
        """Forget the past frames and strips (the home is replaced by the next set_home)."""
        self.state[:] = 0

    def set_home(self, img: np.ndarray) -> None:
        """Store a 24x32 frame as home (as Navigator.set_home does for the numpy path),
        compiled: it runs on the rare frames a corridor or homing starts, when numpy's
        code would be cold in the CPU's caches (measured 60 us then, against 5 warm)."""
        K.set_home(_working(img), self.home, self.home_sm, self.home_ln, self._hist)

    def open_side(self, img: np.ndarray) -> float:
        """Navigator._open_side, compiled (the numpy one took 110-250 us on the frames
        that call it, cold in the caches; 23 us warm)."""
        return K.open_side(_working(img), self._hist)

    def downsample(self, frame: np.ndarray) -> np.ndarray:
        """A new (24, 32) uint8 working image of ``frame`` (see :func:`downsample`)."""
        return downsample(frame)

    def percepts(self, img: np.ndarray, apex: int | None) -> list[float]:
        """Every percept of one frame, in the order of OUTPUTS (as Python floats); also
        pushes ``img`` into the ring of past frames."""
        if not (img.flags.c_contiguous and img.dtype == np.uint8):
            img = np.ascontiguousarray(img, dtype=np.uint8)
        K.frame_percepts(img, -1 if apex is None else apex, *self._args)
        return self.out.tolist()


def _working(img: np.ndarray) -> np.ndarray:
    """``img`` as the compiled functions take it: C-contiguous uint8."""
    if img.flags.c_contiguous and img.dtype == np.uint8:
        return img
    return np.ascontiguousarray(img, dtype=np.uint8)


def warm_up_frames() -> list[np.ndarray]:
    """Synthetic 320x240 frames of every array type a camera may give (BGR and gray,
    writable and read-only): numba compiles each type separately."""
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (240, 320, 3), dtype=np.uint8),
              rng.integers(0, 256, (240, 320), dtype=np.uint8)]
    for f in frames[:2]:
        f = f.copy()
        f.setflags(write=False)
        frames.append(f)
    return frames


def compile_all() -> None:
    """Run every compiled entry point once on synthetic frames of each type a navigator
    is given (gray and BGR, writable and read-only, as from a ROS message's buffer; each
    array type is compiled separately): with the on-disk cache warm this loads the
    machine code, cold it compiles it. The configuration does not change the types."""
    gray_formula(3)
    frames = warm_up_frames()
    k = FusedPercepts(NavigatorConfig())
    for i, f in enumerate(frames):
        img = k.downsample(f)
        if i == 0:
            k.set_home(img)
            k.open_side(img)
        k.percepts(img, None if i % 2 else 14)
