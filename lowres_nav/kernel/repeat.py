"""The repeat controller's side of the kernel: :class:`RepeatMatcher` holds the route's
normalised keyframes in the layout the compiled matcher (:mod:`._repeat_jit`) reads, and
:class:`RepeatStepKernel` the controller's filter state, configuration and per-keyframe
tables in the arrays the compiled step (:mod:`._repeat_step_jit`) updates, so that a
repeat step is the fused downsampling and one compiled call.
"""

from __future__ import annotations

import numpy as np

from ..repeat.match import normalise
from . import _repeat_jit as R
from . import _repeat_step_jit as J
from .percepts import downsample, warm_up_frames


class RepeatMatcher:
    """Matching of live frames against a route's keyframes (``images``: (N, H, W) uint8)."""

    def __init__(self, images, patch: int, max_shift: int) -> None:
        imgs = [np.ascontiguousarray(im, dtype=np.uint8) for im in images]
        h, w = imgs[0].shape
        self.patch, self.max_shift = int(patch), int(max_shift)
        # the keyframes normalised by the reference itself (once, at load)
        keys = np.stack([normalise(im, patch) for im in imgs])
        self.keys = np.empty((len(imgs), h * (w + 2 * self.max_shift)), np.float32)
        for key, padded in zip(keys, self.keys):
            R.pad_rows(key, self.max_shift, padded)
        self.key_col_energy = (keys.astype(np.float64) ** 2).sum(axis=1)  # (N, W)
        self.live = np.empty((h, w), np.float32)
        n_s = 2 * self.max_shift + 1
        self._scores = np.empty((len(imgs), n_s))
        self._profile = np.empty(len(imgs))

    downsample = staticmethod(downsample)
    along_search = staticmethod(R.along_search)

    def match(self, img: np.ndarray, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """(scores (hi - lo, n_shifts), profile (hi - lo,)) of the 24x32 uint8 ``img``
        against keyframes lo..hi-1, as match.shift_scores and its row maxima; the
        normalised live image is left in :attr:`live`. The arrays are reused by the next
        call."""
        if not (img.flags.c_contiguous and img.dtype == np.uint8):
            img = np.ascontiguousarray(img, dtype=np.uint8)
        scores, profile = self._scores[:hi - lo], self._profile[:hi - lo]
        R.match_frame(img, self.patch, self.keys, self.key_col_energy, lo, hi,
                      self.max_shift, self.live, scores, profile)
        return scores, profile


class RepeatStepKernel:
    """The compiled per-frame state update of one :class:`~lowres_nav.repeat.RepeatController`
    (its ``ncc`` shift; ``votes`` stays Python).

    :meth:`load` copies the controller's state (as its ``reset`` leaves it) into
    :attr:`state` and points the controller's ``x``, ``P``, ``lat_x`` and ``lat_P`` at
    views of it; :meth:`step` runs the compiled step, leaving the record's numbers in
    :attr:`out`; :meth:`sync` writes the scalar state back to the controller's
    attributes (once the route has ended or been lost, when the Python step takes over).
    """

    def __init__(self, ctrl) -> None:
        cfg = ctrl.config
        m: RepeatMatcher = ctrl._matcher
        self.matcher = m
        prm = np.zeros(J.N_PRM)
        prm[J.C_HEADING] = cfg.heading_correction
        prm[J.C_ALONG] = cfg.along_correction
        prm[J.C_LATERAL] = cfg.lateral_correction
        prm[J.C_IN_TURNS] = cfg.correct_in_turns
        prm[J.C_ESTIMATE_SCALE] = cfg.estimate_scale
        prm[J.C_MAX_SHIFT], prm[J.C_PATCH] = cfg.max_shift_px, cfg.patch_px
        prm[J.C_FOCAL] = ctrl.focal
        prm[J.C_WINDOW_MIN], prm[J.C_WINDOW_MAX] = cfg.window_min_m, cfg.window_max_m
        prm[J.C_MIN_SCORE], prm[J.C_MIN_CONTRAST] = cfg.along_min_score, cfg.along_min_contrast
        prm[J.C_PRIOR_WEIGHT] = cfg.along_prior_weight
        # the squares as the reference computes them (x ** 2 in Python)
        prm[J.C_MEASURE_VAR] = cfg.measure_sigma_m ** 2
        prm[J.C_ALONG_NOISE2] = cfg.along_noise_m ** 2
        prm[J.C_SCALE_NOISE2] = cfg.scale_noise ** 2
        q = cfg.lateral_process_noise
        prm[J.C_LAT_Q0_2], prm[J.C_LAT_Q1_2] = q[0] ** 2, q[1] ** 2
        prm[J.C_PARALLAX], prm[J.C_LAT_GAIN] = cfg.parallax_rad_per_m, cfg.lateral_gain_rad_per_m
        prm[J.C_LAT_MAX], prm[J.C_DEADBAND] = cfg.lateral_max_rad, cfg.lateral_deadband_m
        prm[J.C_IMAGE_YAW_VAR] = cfg.image_yaw_sigma_rad ** 2
        prm[J.C_LOST_SCORE], prm[J.C_LOST_AFTER] = cfg.lost_score, cfg.lost_after_s
        prm[J.C_END_MARGIN], prm[J.C_END_M] = cfg.end_margin_m, ctrl.end_m
        pi = ctrl.pi
        prm[J.C_KP], prm[J.C_KI] = pi.kp, pi.ki
        prm[J.C_OUTPUT_LIMIT], prm[J.C_INTEGRAL_LIMIT] = pi.output_limit, pi.integral_limit
        self.prm = prm
        seg = np.empty((J.N_SEG, len(ctrl.route_m)))
        seg[J.G_ROUTE_M], seg[J.G_V], seg[J.G_W] = ctrl.route_m, ctrl.seg_v, ctrl.seg_w
        seg[J.G_DS], seg[J.G_DTH] = ctrl.seg_ds, ctrl.seg_dth
        seg[J.G_PER_UNIT], seg[J.G_TURN] = ctrl.per_unit, ctrl.turn
        self.seg = seg
        self.state = np.zeros(J.N_STATE)
        self.out = np.zeros(J.N_OUT)

    def load(self, ctrl) -> None:
        """State <- the controller's attributes; then its x, P, lat_x, lat_P are views."""
        st = self.state
        st[J.S_X:J.S_X + 2] = ctrl.x
        st[J.S_P:J.S_P + 4] = np.asarray(ctrl.P, dtype=np.float64).ravel()
        st[J.S_LAT:J.S_LAT + 2] = ctrl.lat_x
        st[J.S_LP:J.S_LP + 4] = np.asarray(ctrl.lat_P, dtype=np.float64).ravel()
        st[J.S_ODOM_M] = ctrl.odom_m
        st[J.S_DS_ODO], st[J.S_DTH_ODO] = ctrl._ds_odo, ctrl._dth_odo
        prev = ctrl._prev_odo
        st[J.S_HAVE_PREV] = prev is not None
        st[J.S_PREV_X:J.S_PREV_TH + 1] = prev if prev is not None else (0.0, 0.0, 0.0)
        st[J.S_HAVE_PREV_T] = ctrl._prev_t is not None
        st[J.S_PREV_T] = ctrl._prev_t if ctrl._prev_t is not None else 0.0
        st[J.S_LOST_S] = ctrl._lost_s
        pi = ctrl.pi
        st[J.S_PI_INTEGRAL], st[J.S_PI_P] = pi.integral, pi.p_term
        st[J.S_PI_I], st[J.S_PI_OUT] = pi.i_term, pi.output
        ctrl.x = st[J.S_X:J.S_X + 2]
        ctrl.P = st[J.S_P:J.S_P + 4].reshape(2, 2)
        ctrl.lat_x = st[J.S_LAT:J.S_LAT + 2]
        ctrl.lat_P = st[J.S_LP:J.S_LP + 4].reshape(2, 2)

    def sync(self, ctrl) -> None:
        """The controller's scalar attributes <- the state."""
        st = self.state
        ctrl.odom_m = float(st[J.S_ODOM_M])
        ctrl._ds_odo, ctrl._dth_odo = float(st[J.S_DS_ODO]), float(st[J.S_DTH_ODO])
        ctrl._prev_odo = (tuple(float(v) for v in st[J.S_PREV_X:J.S_PREV_TH + 1])
                          if st[J.S_HAVE_PREV] else None)
        ctrl._prev_t = float(st[J.S_PREV_T]) if st[J.S_HAVE_PREV_T] else None
        ctrl._lost_s = float(st[J.S_LOST_S])
        pi = ctrl.pi
        pi.integral, pi.p_term = float(st[J.S_PI_INTEGRAL]), float(st[J.S_PI_P])
        pi.i_term, pi.output = float(st[J.S_PI_I]), float(st[J.S_PI_OUT])

    def step(self, img: np.ndarray, t: float, odometry) -> list:
        """One compiled step on the frame's working image ``img`` (24x32 uint8, as the
        controller's encoder gives it); returns :attr:`out` as a list of floats (the
        O_* order)."""
        if not (img.flags.c_contiguous and img.dtype == np.uint8):
            img = np.ascontiguousarray(img, dtype=np.uint8)
        m = self.matcher
        if odometry is None:
            J.repeat_step(img, float(t), False, 0.0, 0.0, 0.0, self.state, self.prm, self.seg,
                          m.keys, m.key_col_energy, m.live, m._scores, m._profile, self.out)
        else:
            J.repeat_step(img, float(t), True, float(odometry.x), float(odometry.y),
                          float(odometry.theta), self.state, self.prm, self.seg, m.keys,
                          m.key_col_energy, m.live, m._scores, m._profile, self.out)
        return self.out.tolist()


def synthetic_route(rng: np.random.Generator, n: int = 6, turns: int = 1):
    """A :class:`~lowres_nav.repeat.route.Route` of ``n`` random 24x32 keyframes, about
    0.1 m apart with small random rotations, ``turns`` of its segments turns in place
    (for the warm-up and the kernel's tests on random inputs)."""
    from ..repeat.route import Keyframe, KeyframeRule, Route

    rule = KeyframeRule()
    turn_at = set(rng.choice(np.arange(1, n), size=min(turns, n - 1), replace=False).tolist())
    kfs, x, y, th, along, route_m = [], 0.0, 0.0, 0.0, 0.0, 0.0
    for i in range(n):
        if i == 0:
            ds = dth = 0.0
        elif i in turn_at:
            ds, dth = float(rng.uniform(-0.01, 0.01)), float(rng.choice([-1, 1]) * 0.175)
        else:
            ds, dth = float(rng.uniform(0.05, 0.15)), float(rng.normal(0.0, 0.03))
        x, y, th = x + ds * np.cos(th), y + ds * np.sin(th), th + dth
        along += abs(ds)
        route_m += abs(ds) + rule.rotation_weight_m_per_rad * abs(dth)
        dur = float(rng.uniform(0.2, 0.5)) if i else 0.0
        kfs.append(Keyframe(i, 0.3 * i, x, y, th, along, route_m, ds, dth, dur, dur,
                            ds / dur if dur else 0.0, dth / dur if dur else 0.0, 8 * i))
    images = rng.integers(0, 256, (n, 24, 32), dtype=np.uint8)
    return Route(kfs, images, rule)


def compile_all() -> None:
    """Compile (or load) the matcher's and the compiled step's entry points: a
    controller on a synthetic route steps on every frame type it may be given (gray and
    BGR, writable and read-only: each array type is compiled separately), with and
    without odometry, to the route's end."""
    from firmware_bridge.base import Odometry

    from ..repeat import RepeatController

    ctrl = RepeatController(synthetic_route(np.random.default_rng(0)), kernel="numba")
    for i, f in enumerate(warm_up_frames() * 4):
        ctrl.step(f, i / 30.0, None if i == 1 else Odometry(i / 30.0, 0.1 * i, 0.0, 0.0))
    m = ctrl._matcher  # the matcher's own entry points (the votes shift calls them)
    for f in warm_up_frames():
        _, profile = m.match(m.downsample(f), 0, 4)
    m.along_search(profile, np.array([False, True, False, False]), np.arange(4.0), 0, 1.0,
                   0.1, 0.02)
