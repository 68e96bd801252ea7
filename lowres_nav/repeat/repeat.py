"""The repeat controller: retrace a taught route from the camera and the odometry alone.

``RepeatController(route, config).step(frame, t, odometry) -> RepeatRecord``, once per frame.
Read :meth:`RepeatController.step` top to bottom:

1. **Odometry prediction.** The robot's place on the route is ``s``, in the route
   coordinate (m; distance plus 0.2 m per radian turned, see :mod:`.route`). The odometry
   increment since the last frame advances it (never backwards): on a keyframe segment that was driven, by
   the distance moved (scaled to the segment's route length); on a turn in place, by the
   rotation. A two-state Kalman filter holds ``s`` and the odometry scale ``c`` (true
   route per odometry route), so ``s += c * ds_odo``.
2. **Matching.** The live frame (32x24, patch-normalised) is correlated with every
   keyframe within ``3 sigma`` of ``s`` (at least ``window_min_m``, at most
   ``window_max_m``) at every shift in +-``max_shift_px``: one matrix product.
3. **Along-route correction.** The keyframe whose best correlation is highest, refined
   between its neighbours by a parabola, is a measurement of ``s``; it updates the filter
   when its score is good (``along_min_score``), it stands out of the window
   (``along_min_contrast`` above the window's mean) and it passes a 3-sigma gate.
   Turn-in-place keyframes are not used for this (rotation and progress look alike).
4. **Heading.** The shifts to the two keyframes around ``s`` give the robot's yaw relative
   to each; with the taught rotation between them, interpolated at ``s``, that is the
   yaw error against the taught heading at ``s``. A PI controller turns it into a yaw rate
   added to the replayed one.
5. **Replay.** The taught motion of the segment ``s`` is in: its odometry distance and
   rotation over the segment's duration (``ds / duration_s``, ``dtheta / duration_s``;
   ``v = 0`` on a turn in place). A stop in the teach is thus replayed as a slower
   stretch, never as standing still (which would never advance ``s``), and the robot has
   slowed down where the teach began to turn.
6. **Stops.** ``s`` at the route's end: ``finished = "route end"``. Best correlation below
   ``lost_score`` for ``lost_after_s`` of driving (time turning in place does not count: it
   runs on odometry, and a view sweeping past walls matches poorly):
   ``finished = "lost route: ..."``. After either, every step commands (0, 0).

The controller never sees the simulator's truth: only frames, times and odometry.
"""

from __future__ import annotations

import functools
import math
import operator
import time
from dataclasses import dataclass, fields

import numpy as np

from .. import metrics
from ..errors import ConfigError
from ..kernel import resolve as resolve_kernel
from .controller import PIController
from .match import (ShiftBank, best_shift, focal_px, normalise, parabolic_peak, shift_scores,
                    vote_shift)
from .route import Route
from .teach import ENCODERS

DRIVE, TURN, LOST, END = "drive", "turn", "lost", "end"
REPEAT_MODES = (DRIVE, TURN, LOST, END)
_EVENTS = ("", "route_end", "lost")  # the compiled step's event codes
#: names of the intervals between consecutive ``RepeatController.stage_marks``: the
#: Python step, and the step on the kernel
STEP_STAGES = ("downsampling", "matching", "along-route correction",
               "heading, lateral and PI", "stops and record")
KERNEL_STAGES = ("downsampling", "matching and filters (compiled)", "record")


@dataclass(frozen=True, slots=True)
class RepeatConfig:
    """Repeat settings (units in the names; why each default: docs/teach-and-repeat.md)."""

    heading_correction: bool = True
    along_correction: bool = True
    shift_method: str = "ncc"  # "ncc" (correlation peak, sub-pixel) | "votes" (row histogram)
    max_shift_px: int = 8
    patch_px: int = 5
    kp: float = 4.0  # rad/s per rad of heading error
    ki: float = 0.5  # rad/s per rad*s
    integral_limit: float = 0.1  # rad/s
    omega_correction_max: float = 0.5  # rad/s
    start_sigma_m: float = 1.0  # prior std of s at the start, m
    scale_sigma: float = 0.05  # prior std of the odometry scale, 1
    along_noise_m: float = 0.03  # odometry random walk, m per sqrt(m)
    scale_noise: float = 0.002  # scale random walk per sqrt(m)
    measure_sigma_m: float = 0.15  # std of one along-route match, m
    estimate_scale: bool = True
    lateral_correction: bool = True
    correct_in_turns: bool = False  # heading correction also while turning in place
    parallax_rad_per_m: float = 0.29  # image yaw per metre of lateral offset (corridors)
    lateral_gain_rad_per_m: float = 0.8  # steer this much per metre aside (approach angle)
    lateral_max_rad: float = 0.25  # largest approach angle asked for, rad
    lateral_deadband_m: float = 0.0  # estimates within this of the path ask for nothing, m
    lateral_sigma_m: float = 0.3  # prior std of the lateral offset at the start, m
    image_yaw_sigma_rad: float = 0.015  # std of the image yaw measurement (model error incl.)
    lateral_process_noise: tuple = (0.05, 0.02)  # yaw rad, lateral m, per sqrt(m)
    window_min_m: float = 0.6
    window_max_m: float = 3.0
    along_min_score: float = 0.35
    along_min_contrast: float = 0.1
    along_prior_weight: float = 0.02  # correlation given up per (distance / sigma)^2 from s
    lost_score: float = 0.25
    lost_after_s: float = 2.0
    end_margin_m: float = 0.02

    def __post_init__(self) -> None:
        if self.shift_method not in ("ncc", "votes"):
            raise ConfigError(f"shift_method must be 'ncc' or 'votes', got {self.shift_method!r}")
        if not (1 <= self.max_shift_px <= 14):
            raise ConfigError(f"max_shift_px must be 1..14, got {self.max_shift_px}")
        if self.patch_px < 3 or self.patch_px % 2 == 0:
            raise ConfigError(f"patch_px must be odd and >= 3, got {self.patch_px}")
        for name in ("start_sigma_m", "measure_sigma_m", "window_min_m", "window_max_m",
                     "lost_after_s", "omega_correction_max"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def named(cls, corrections: str) -> "RepeatConfig":
        """``full`` (both corrections), ``heading`` (heading only) or ``replay`` (neither)."""
        table = {"full": cls(), "heading": cls(along_correction=False, lateral_correction=False),
                 "no-lateral": cls(lateral_correction=False),
                 "replay": cls(heading_correction=False, along_correction=False,
                               lateral_correction=False)}
        if corrections not in table:
            raise ConfigError(f"corrections must be one of {', '.join(table)}, got {corrections!r}")
        return table[corrections]


@dataclass(frozen=True, slots=True)
class RepeatRecord:
    """What the repeat controller saw and did on one frame (one frames.csv row)."""

    index: int  # frame number since start
    t: float  # s
    mode: str  # drive | turn | lost | end
    event: str  # "" or what happened, e.g. "route_end", "lost"
    segment: int  # keyframe the robot is driving towards (s between it and the previous)
    along_m: float  # m, estimated route coordinate s
    along_sigma_m: float  # m, its standard deviation
    odom_along_m: float  # m, the route coordinate from odometry alone (no correction)
    scale: float  # estimated odometry scale (true / odometry)
    match_keyframe: int  # best along-route match in the window (-1: none)
    match_score: float  # its correlation (-1..1)
    match_along_m: float  # m, the measurement of s from it (nan when not used)
    along_update: bool  # True when that measurement updated the filter
    offset_px: float  # px, shift to the previous keyframe (> 0: robot yawed left of it)
    heading_score: float  # correlation with the two keyframes around s (mean)
    yaw_error_rad: float  # rad, robot yaw minus the taught heading at s (> 0: left), image
    lateral_m: float  # m, estimated offset left of the taught path (> 0: left)
    heading_error_rad: float  # rad, what the PI corrects: image yaw + lateral term
    p_term: float  # rad/s, PI proportional term
    i_term: float  # rad/s, PI integral term
    v_replay: float  # m/s, taught speed of the segment
    omega_replay: float  # rad/s, taught yaw rate of the segment
    v: float  # m/s, command
    omega: float  # rad/s, command (> 0 turns left)
    lost_s: float  # s, how long the match has been poor
    finished: str  # "" while repeating; "route end" or "lost route: ..." once stopped
    step_us: float  # µs spent in step()

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """Column names, in CSV order."""
        return _FIELDS

    def as_row(self) -> tuple:
        """Field values in CSV order."""
        return _ROW(self)


_FIELDS = tuple(f.name for f in fields(RepeatRecord))
_ROW = operator.attrgetter(*_FIELDS)
RepeatRecord.MODES = REPEAT_MODES  # the RunLog's time-in-mode table


class RepeatController:
    """Retrace ``route``; ``step(frame, t, odometry)`` once per frame (see the module doc).

    ``odometry``: anything with ``x``, ``y`` (m) and ``theta`` (rad) in a fixed odometry
    frame (only increments are used), e.g. :class:`firmware_bridge.base.Odometry`.
    """

    needs_odometry = True

    def __init__(self, route: Route, config: RepeatConfig | None = None,
                 kernel: str = "auto") -> None:
        self.route = route
        self.config = cfg = config if config is not None else RepeatConfig()
        if len(route.keyframes) < 2:
            raise ConfigError("a route needs at least two keyframes to repeat")
        self.encode = ENCODERS[route.representation]
        w, h = route.size
        self.focal = focal_px(w, route.hfov_deg)
        self.bank = ShiftBank(h, w, cfg.max_shift_px)
        self._keys = np.stack([normalise(im, cfg.patch_px).ravel() for im in route.images])
        self._keys_sq = self._keys * self._keys
        self._key_img = self._keys.reshape(len(route.keyframes), h, w)
        #: the matching's implementation, as the navigator's ``kernel`` key picks it:
        #: "numba" (lowres_nav.kernel.repeat: downsampling, normalisation and the shift
        #: correlations compiled) or "numpy" (match.py, the reference)
        self.kernel = resolve_kernel(kernel)
        if cfg.patch_px // 2 >= min(h, w):  # the compiled normalisation reflects the border
            self.kernel = "numpy"  # once; a patch wider than the image goes to cv2.blur
        self._matcher = None
        if self.kernel == "numba":
            from ..kernel.repeat import RepeatMatcher

            self._matcher = RepeatMatcher(route.images, cfg.patch_px, cfg.max_shift_px)
            if self.encode is metrics.downsample:  # the kernel's is equal, bit for bit
                # (into one working image, reused: a step does not keep it)
                self.encode = functools.partial(self._matcher.downsample,
                                                out=np.empty((h, w), np.uint8))
        kf = route.keyframes
        self.route_m = route.route_coords()
        self.turn = route.turn_flags()
        self.end_m = float(self.route_m[-1])
        n = len(kf)
        ds = np.array([k.ds_m for k in kf])
        dth = np.array([k.dtheta_rad for k in kf])
        # the segment's mean motion over its whole duration: a stop in the teach becomes a
        # slower stretch (so the robot has slowed down where the teach began to turn), and a
        # turn in place is replayed in place
        duration = np.array([max(k.duration_s, 1.0 / 30.0) for k in kf])
        self.seg_v = np.where(self.turn, 0.0, ds / duration)
        self.seg_w = dth / duration
        self.seg_ds, self.seg_dth = ds, dth
        seg_len = np.diff(self.route_m, prepend=0.0)
        # route metres per odometry metre (drive) or per radian (turn), per segment
        with np.errstate(divide="ignore", invalid="ignore"):
            self.per_unit = np.where(self.turn, seg_len / np.abs(dth), seg_len / np.abs(ds))
        self.per_unit[~np.isfinite(self.per_unit)] = 1.0
        self.pi = PIController(cfg.kp, cfg.ki, output_limit=cfg.omega_correction_max,
                               integral_limit=cfg.integral_limit)
        self._n = n
        #: on the kernel, the whole per-frame state update is compiled too
        #: (lowres_nav.kernel.repeat.RepeatStepKernel; the ``ncc`` shift only): the
        #: filter state then lives in its arrays, ``x``, ``P``, ``lat_x`` and ``lat_P``
        #: being views of them, and the Python step below is the reference it mirrors
        self._fused = None
        if self._matcher is not None and cfg.shift_method == "ncc":
            from ..kernel.repeat import RepeatStepKernel

            self._fused = RepeatStepKernel(self)
        #: when a list (``lowres-nav profile``), each step leaves in it its start and the
        #: end of each of :attr:`stages` (perf_counter_ns)
        self.stage_marks: list[int] | None = None
        self.reset()

    @property
    def stages(self) -> tuple[str, ...]:
        """Names of the intervals between consecutive ``stage_marks`` on this path."""
        return KERNEL_STAGES if self._fused is not None else STEP_STAGES

    def _lap(self) -> None:
        if self.stage_marks is not None:
            self.stage_marks.append(time.perf_counter_ns())

    def _start_marks(self, t0: int) -> None:
        if self.stage_marks is not None:
            self.stage_marks.clear()
            self.stage_marks.append(t0)

    def warm_up(self) -> dict[str, float]:
        """Compile or load the compiled matcher now (seconds spent), not on the first
        frame; nothing to do on the numpy path."""
        if self._matcher is None:
            return {"import_s": 0.0, "compile_or_load_s": 0.0}
        from ..kernel import warm_up_repeat

        return warm_up_repeat()

    def reset(self) -> None:
        """Start again at the beginning of the route."""
        cfg = self.config
        self.index = 0
        self.x = np.array([0.0, 1.0])  # s (m), scale
        self.P = np.diag([cfg.start_sigma_m ** 2,
                          cfg.scale_sigma ** 2 if cfg.estimate_scale else 0.0])
        self.odom_m = 0.0
        self.lat_x = np.zeros(2)  # yaw (rad) and lateral offset (m) relative to the path
        self.lat_P = np.diag([0.1 ** 2, cfg.lateral_sigma_m ** 2])
        self._ds_odo = 0.0
        self._dth_odo = 0.0
        self._prev_odo: tuple[float, float, float] | None = None
        self._prev_t: float | None = None
        self._lost_s = 0.0
        self.finished = ""
        self.pi.reset()
        if self._fused is not None:
            self._fused.load(self)

    # ------------------------------------------------------------------
    def segment_at(self, s: float) -> int:
        """Index k of the keyframe ending the segment that holds route coordinate s."""
        k = int(np.searchsorted(self.route_m, s, side="right"))
        return min(max(k, 1), self._n - 1)

    def step(self, frame: np.ndarray, t: float, odometry) -> RepeatRecord:
        if self._fused is not None and not self.finished:
            return self._step_compiled(frame, t, odometry)
        t0 = time.perf_counter_ns()
        self._start_marks(t0)
        cfg = self.config
        dt = 0.0 if self._prev_t is None else max(0.0, t - self._prev_t)
        self._prev_t = t
        img = self.encode(frame)
        self._lap()
        if self.finished:
            return self._stopped(t, t0, "")
        # 1. odometry prediction -------------------------------------------------
        k = self.segment_at(self.x[0])
        d_route = self._odometry_increment(odometry, k)
        self.odom_m += d_route
        self._predict(d_route)
        s = self.x[0]
        sigma = math.sqrt(max(self.P[0, 0], 0.0))
        # 2. matching ------------------------------------------------------------
        half = min(max(3.0 * sigma, cfg.window_min_m), cfg.window_max_m)
        lo = int(np.searchsorted(self.route_m, s - half, side="left"))
        hi = int(np.searchsorted(self.route_m, s + half, side="right"))
        k = self.segment_at(s)
        lo, hi = min(lo, k - 1), max(hi, k + 1)
        if self._matcher is not None:
            scores, profile = self._matcher.match(img, lo, hi)
            live = self._matcher.live
        else:
            live = normalise(img, cfg.patch_px)
            scores = shift_scores(live, self._keys[lo:hi], self._keys_sq[lo:hi], self.bank)
            profile = scores.max(axis=1)
        self._lap()
        # 3. along-route correction ----------------------------------------------
        match_k, match_score, z, updated = self._along_update(profile, lo)
        self._lap()
        # 4. heading -----------------------------------------------------------------
        s = self.x[0]
        k = self.segment_at(s)
        f = min(max((s - self.route_m[k - 1]) / max(self.route_m[k] - self.route_m[k - 1], 1e-9),
                    0.0), 1.0)
        yaw_prev, sc_prev, off_prev = self._yaw_to(k - 1, live, scores, lo)
        yaw_next, sc_next, _ = self._yaw_to(k, live, scores, lo)
        dth = self.seg_dth[k]
        estimates = []
        if yaw_prev is not None:
            estimates.append((1.0 - f, yaw_prev - f * dth))
        if yaw_next is not None:
            estimates.append((f, yaw_next + (1.0 - f) * dth))
        wsum = sum(w for w, _ in estimates)
        yaw_err = (sum(w * e for w, e in estimates) / wsum if wsum > 1e-6 else
                   (estimates[0][1] if estimates else math.nan))
        heading_score = 0.5 * (sc_prev + sc_next)
        lateral = self._lateral_update(k, d_route, yaw_err)
        heading_err = yaw_err
        if cfg.lateral_correction and math.isfinite(yaw_err) and not self.turn[k]:
            # the image yaw already holds parallax * lateral; ask for the rest of the gain
            aside = math.copysign(max(0.0, abs(lateral) - cfg.lateral_deadband_m), lateral)
            extra = (cfg.lateral_gain_rad_per_m - cfg.parallax_rad_per_m) * aside
            heading_err = yaw_err + max(-cfg.lateral_max_rad, min(cfg.lateral_max_rad, extra))
        if self.turn[k] and not cfg.correct_in_turns:
            heading_err = math.nan  # a turn in place is replayed on odometry alone
        if cfg.heading_correction and math.isfinite(heading_err):
            correction = self.pi.update(-heading_err, dt)
        else:
            correction = 0.0
            self.pi.p_term = 0.0
        self._lap()
        # 5. replay --------------------------------------------------------------
        v_rep, w_rep = float(self.seg_v[k]), float(self.seg_w[k])
        v, omega = v_rep, w_rep + correction
        mode, event = (TURN if self.turn[k] else DRIVE), ""
        # 6. stops ----------------------------------------------------------------
        best = float(profile.max())
        if best >= cfg.lost_score:
            self._lost_s = 0.0
        elif not self.turn[k]:  # a turn in place runs on odometry: poor matches are expected
            self._lost_s += dt
        if self.x[0] >= self.end_m - cfg.end_margin_m:
            self.finished, mode, event = "route end", END, "route_end"
        elif self._lost_s >= cfg.lost_after_s:
            self.finished = self._lost_message(best, self._lost_s, s)
            mode, event = LOST, "lost"
        if self.finished:
            v = omega = 0.0
        rec = RepeatRecord(
            self.index, t, mode, event, k, float(self.x[0]), float(math.sqrt(max(self.P[0, 0], 0))),
            self.odom_m, float(self.x[1]), match_k, match_score, z, updated, off_prev,
            heading_score, yaw_err, lateral, heading_err, self.pi.p_term, self.pi.i_term, v_rep, w_rep, v, omega,
            self._lost_s, self.finished, (time.perf_counter_ns() - t0) / 1000.0)
        self.index += 1
        self._lap()
        return rec

    def _step_compiled(self, frame: np.ndarray, t: float, odometry) -> RepeatRecord:
        """:meth:`step` on the kernel: the same numbers from one compiled call."""
        t0 = time.perf_counter_ns()
        self._start_marks(t0)
        img = self.encode(frame)
        self._lap()
        (mode, event, seg, along, sigma, odom, scale, match_k, match_score, match_z, updated,
         offset, heading_score, yaw_err, lateral, heading_err, p_term, i_term, v_rep, w_rep,
         v, omega, lost_s, best) = self._fused.step(img, t, odometry)
        self._lap()
        event = _EVENTS[int(event)]
        if event:
            self._fused.sync(self)  # the Python step takes over from here
            self.finished = ("route end" if event == "route_end" else
                             self._lost_message(best, lost_s, along))
        rec = RepeatRecord(
            self.index, t, REPEAT_MODES[int(mode)], event, int(seg), along, sigma, odom, scale,
            int(match_k), match_score, match_z, updated != 0.0, offset, heading_score, yaw_err,
            lateral, heading_err, p_term, i_term, v_rep, w_rep, v, omega, lost_s,
            self.finished, (time.perf_counter_ns() - t0) / 1000.0)
        self.index += 1
        self._lap()
        return rec

    def _lost_message(self, best: float, lost_s: float, s: float) -> str:
        return (f"lost route: best match score {best:.2f} below {self.config.lost_score:g} "
                f"for {lost_s:.1f} s near {s:.2f} m of {self.end_m:.2f} m")

    # ------------------------------------------------------------------
    def _odometry_increment(self, odometry, k: int) -> float:
        """Route metres moved since the last frame according to the odometry (signed)."""
        self._ds_odo = self._dth_odo = 0.0
        if odometry is None:
            return 0.0
        x, y, th = float(odometry.x), float(odometry.y), float(odometry.theta)
        prev = self._prev_odo
        self._prev_odo = (x, y, th)
        if prev is None:
            return 0.0
        dth = math.atan2(math.sin(th - prev[2]), math.cos(th - prev[2]))
        mid = prev[2] + 0.5 * dth
        ds = (x - prev[0]) * math.cos(mid) + (y - prev[1]) * math.sin(mid)
        self._ds_odo, self._dth_odo = ds, dth
        # never backwards: where the teach reversed its turn, the base still turns the old
        # way while it decelerates, and going back would hand it the old command again
        if self.turn[k]:
            return max(0.0, dth * math.copysign(1.0, self.seg_dth[k]) * self.per_unit[k])
        return max(0.0, ds * math.copysign(1.0, self.seg_ds[k]) * self.per_unit[k])

    def _lateral_update(self, k: int, d_route: float, yaw_img: float) -> float:
        """Kalman filter of (yaw, lateral offset) against the taught path; returns lateral m.

        Predict: the yaw relative to the path changes by the odometry rotation minus the
        taught rotation over the same stretch of route; the lateral offset by the distance
        times the yaw. Measure: the image yaw is ``yaw + parallax * lateral`` (a keyframe
        seen from aside looks rotated towards the side). Turns in place hold the offset.
        """
        cfg = self.config
        if self.turn[k]:
            return float(self.lat_x[1])
        seg_len = max(self.route_m[k] - self.route_m[k - 1], 1e-9)
        scale = float(self.x[1])
        dth_path = self.seg_dth[k] / seg_len * d_route * scale
        ds = self._ds_odo * scale
        yaw, lat = self.lat_x
        yaw, lat = yaw + self._dth_odo - dth_path, lat + ds * math.sin(yaw)
        # F = [[1, 0], [ds, 1]]: P' = F P F^T + Q
        (p00, p01), (_, p11) = self.lat_P
        q = cfg.lateral_process_noise
        a = abs(ds)
        p11 = p11 + 2.0 * ds * p01 + ds * ds * p00 + q[1] ** 2 * a
        p01 = p01 + ds * p00
        p00 = p00 + q[0] ** 2 * a + 1e-8
        if math.isfinite(yaw_img):  # measurement: yaw_img = yaw + parallax * lateral
            h = cfg.parallax_rad_per_m
            hp0, hp1 = p00 + h * p01, p01 + h * p11  # H P
            S = hp0 + h * hp1 + cfg.image_yaw_sigma_rad ** 2
            innov = yaw_img - (yaw + h * lat)
            if innov * innov <= 16.0 * S:
                k0, k1 = hp0 / S, hp1 / S
                yaw, lat = yaw + k0 * innov, lat + k1 * innov
                p00, p01, p11 = p00 - k0 * hp0, p01 - k0 * hp1, p11 - k1 * hp1
        self.lat_x = np.array([yaw, lat])
        self.lat_P = np.array([[p00, p01], [p01, p11]])
        return float(self.lat_x[1])

    def _predict(self, d: float) -> None:
        """Kalman prediction of (s, scale) over ``d`` route metres of odometry (2x2, scalar)."""
        cfg = self.config
        s, c = self.x
        self.x = np.array([s + c * d, c])
        (p00, p01), (_, p11) = self.P
        a = abs(d)
        q0 = cfg.along_noise_m ** 2 * a
        q1 = cfg.scale_noise ** 2 * a if cfg.estimate_scale else 0.0
        # F = [[1, d], [0, 1]]: P' = F P F^T + Q
        n00 = p00 + 2.0 * d * p01 + d * d * p11 + q0
        n01 = p01 + d * p11
        self.P = np.array([[n00, n01], [n01, p11 + q1]])

    def _along_update(self, profile: np.ndarray, lo: int) -> tuple[int, float, float, bool]:
        cfg = self.config
        sig2 = float(self.P[0, 0]) + cfg.measure_sigma_m ** 2
        if self._matcher is not None:  # the same search, compiled
            j, refine, usable_mean = self._matcher.along_search(
                profile, self.turn, self.route_m, lo, float(self.x[0]), sig2,
                cfg.along_prior_weight)
            if j < 0:
                return -1, math.nan, math.nan, False
        else:
            usable = ~self.turn[lo:lo + len(profile)]
            if not usable.any():
                return -1, math.nan, math.nan, False
            masked = np.where(usable, profile, -np.inf)
            if cfg.along_prior_weight > 0:  # prefer matches the odometry prediction expects
                dist2 = (self.route_m[lo:lo + len(profile)] - self.x[0]) ** 2 / sig2
                masked = masked - cfg.along_prior_weight * dist2
            j = int(np.argmax(masked))
            # sub-keyframe refinement between neighbours that are both usable
            refine = 0 < j < len(profile) - 1 and usable[j - 1] and usable[j + 1]
            usable_mean = float(profile[usable].mean())
        score = float(profile[j])
        kk = lo + j
        frac = parabolic_peak(profile, j) if refine else 0.0
        if frac >= 0:
            z = self.route_m[kk] + frac * (self.route_m[min(kk + 1, self._n - 1)] - self.route_m[kk])
        else:
            z = self.route_m[kk] + frac * (self.route_m[kk] - self.route_m[max(kk - 1, 0)])
        if not cfg.along_correction:
            return kk, score, math.nan, False
        contrast = score - usable_mean
        if score < cfg.along_min_score or contrast < cfg.along_min_contrast:
            return kk, score, float(z), False
        R = cfg.measure_sigma_m ** 2
        S = self.P[0, 0] + R
        innov = z - self.x[0]
        if innov * innov > 9.0 * S:
            return kk, score, float(z), False
        K = self.P[:, 0] / S
        self.x = self.x + K * innov
        self.P = self.P - np.outer(K, self.P[0, :])
        return kk, score, float(z), True

    def _yaw_to(self, k: int, live: np.ndarray, scores: np.ndarray, lo: int
                ) -> tuple[float | None, float, float]:
        """(robot yaw relative to keyframe k, rad (None if unreliable), score, shift px)."""
        j = k - lo
        if not 0 <= j < len(scores):  # s rounded onto the window's last keyframe
            return None, math.nan, math.nan
        row = scores[j]
        if self.config.shift_method == "votes":
            d, _share = vote_shift(live, self._key_img[k], self.bank)
            score = float(row[int(d) + self.config.max_shift_px])
        else:
            d, score = best_shift(row, self.bank.shifts)
        if abs(d) >= self.config.max_shift_px - 0.5 or score < self.config.lost_score:
            return None, score, d  # at the edge of the search or no real match
        return math.atan2(d, self.focal), score, d

    def _stopped(self, t: float, t0: int, event: str) -> RepeatRecord:
        mode = END if self.finished == "route end" else LOST
        rec = RepeatRecord(self.index, t, mode, event, self.segment_at(self.x[0]),
                           float(self.x[0]), float(math.sqrt(max(self.P[0, 0], 0))), self.odom_m,
                           float(self.x[1]), -1, math.nan, math.nan, False, math.nan, math.nan,
                           math.nan, float(self.lat_x[1]), math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                           self._lost_s, self.finished,
                           (time.perf_counter_ns() - t0) / 1000.0)
        self.index += 1
        return rec
