"""The navigator: percepts in, one (v, omega) command out, once per frame.

Read :meth:`Navigator.step` top to bottom: it computes every percept, then
hands them to the mode logic in :meth:`Navigator.decide`. Modes:

``centering``       lights visible: steer to put their centroid at the centre;
``homing``          no lights: hold the heading of the stored home frame;
``end_of_corridor`` the frame on which the end was detected, then standing still;
``wall_stop``       a wall ahead (sharp entropy drop or very short TTC): stand still;
``turning``         rotate in place searching for a new corridor.

Signs follow ROS REP 103: ``omega > 0`` turns left.
"""

from __future__ import annotations

import math
import operator
import time
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from . import metrics
from .config import NavigatorConfig
from .corridor_offset import (NOT_SEEN, CorridorOffset, corridor_offset, corridor_offset_events,
                              event_activity)
from .kernel import resolve as resolve_kernel
from .modes import CENTERING, END_OF_CORRIDOR, HOMING, TURNING, WALL_STOP
from .modes import MODES as MODES  # re-exported: the modes' names
from .navigator_events import EventRules
from .saliency import make_saliency


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """What the navigator saw and did on one frame."""

    index: int  # frame number since start/reset
    t: float  # s, the time passed to step()
    mode: str  # mode after this frame's decision (one of MODES)
    event: str  # what changed on this frame ("" when nothing), e.g. "lights_lost"
    light_col: float | None  # px, mean column of bright top-triangle pixels; None if none
    light_pixels: int  # count of bright pixels in the top triangle
    entropy: float  # bits, grey-level histogram entropy
    jeffrey: float  # nats, Jeffrey divergence of this histogram to the home frame's
    ttc: float  # frames, raw time to contact from the previous frame (inf: none)
    ttc_median: float  # frames, median of the last ttc_window raw values
    ttc_corridor: float  # frames, the corridor's own filtered TTC (end_rule relative; NaN: none)
    texture: float  # 1/px, metrics.texture of the central 64 deg of the view (all of it at 64 deg)
    homing_shift: int  # px, best shift of the central columns against home (-1, 0, +1)
    sad_minus: float  # grey levels, mean |cur - home| at shift -1 (central columns)
    sad_zero: float  # ... at shift 0
    sad_plus: float  # ... at shift +1
    grad_entropy_left: float  # bits, X of the left strip
    grad_jeffrey_left: float  # nats, Y of the left strip
    saliency_left: float  # joint density P of the left strip
    grad_entropy_right: float
    grad_jeffrey_right: float
    saliency_right: float
    end_of_corridor: bool  # True on the frame the end of a corridor is detected
    turn_rad: float  # rad, commanded rotation accumulated in the current turn
    v: float  # m/s, commanded forward speed
    omega: float  # rad/s, commanded yaw rate (> 0 turns left)
    step_us: float  # µs spent in step() for this frame
    wall_offset: float | None = None  # fraction of the half width (+ left), floor-wall lines; None: not seen
    wall_vp_col: float | None = None  # px, the floor-wall lines' vanishing column; None: not seen

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """Column names, in CSV order."""
        return _FIELD_NAMES

    def as_row(self) -> tuple:
        """Field values in CSV order."""
        return _ROW_GETTER(self)


_FIELD_NAMES = tuple(f.name for f in fields(FrameRecord))
_ROW_GETTER = operator.attrgetter(*_FIELD_NAMES)
_PIXELS = float(metrics.WIDTH * metrics.HEIGHT)


def _no_lap() -> None:
    """Stage timer when not profiling."""

#: names of the intervals between consecutive ``Navigator.stage_marks`` (numpy path)
STEP_STAGES = ("downsampling", "histogram and entropy", "ceiling lights", "Jeffrey divergence",
               "homing SAD", "time to contact", "landmark saliency", "mode logic")
#: ... on the fused kernel's path (``Navigator.stages`` says which applies)
KERNEL_STAGES = ("downsampling", "percepts (fused kernel)", "mode logic")


class _Ring:
    """Fixed-size float history (no per-frame allocation beyond Python floats)."""

    __slots__ = ("values", "size", "pos", "count")

    def __init__(self, size: int) -> None:
        self.values = [0.0] * size
        self.size = size
        self.pos = 0
        self.count = 0

    def push(self, value: float) -> None:
        self.values[self.pos] = value
        self.pos = (self.pos + 1) % self.size
        if self.count < self.size:
            self.count += 1

    def median(self) -> float:
        if self.count == 0:
            return math.nan
        data = sorted(self.values[: self.count] if self.count < self.size else self.values)
        mid = self.count // 2
        if self.count % 2:
            return data[mid]
        lo, hi = data[mid - 1], data[mid]
        if math.isinf(lo) or math.isinf(hi):
            return hi if lo == hi else (lo if math.isinf(hi) else hi)
        return 0.5 * (lo + hi)

    def clear(self) -> None:
        self.pos = 0
        self.count = 0


class Navigator(EventRules):
    """Low-resolution corridor navigator. ``step(frame, t)`` once per camera frame. The
    rules for event frames are in :class:`lowres_nav.navigator_events.EventRules`."""

    def __init__(self, config: NavigatorConfig | None = None, kernel: str | None = None) -> None:
        self.config = config if config is not None else NavigatorConfig()
        cfg = self.config
        #: the percepts' implementation: "numba" (lowres_nav.kernel) or "numpy" (metrics);
        #: ``kernel`` ("auto", "numba", "numpy") overrides the config's key
        self.kernel = resolve_kernel(cfg.kernel if kernel is None else kernel)
        if self.kernel == "numba":
            from .kernel import make_kernel

            self._kernel = make_kernel(cfg)
            self._open_side = self._kernel.open_side  # the compiled one (same decisions)
        else:
            self._kernel = None
        self._strip = max(2, int(round(metrics.WIDTH * cfg.strip_fraction)))
        n = float((metrics.HEIGHT - 1) * (self._strip - 1))  # pixels per strip histogram
        self._strip_consts = (n, math.log2(n), 1.0 / (n * math.log(2.0)))
        self._strip_sides = np.zeros((2 * cfg.grad_bins, 2))
        self._strip_sides[:cfg.grad_bins, 0] = self._strip_sides[cfg.grad_bins:, 1] = 1.0
        self._saliency = make_saliency(cfg.grad_bins, cfg.saliency_y_scale, cfg.saliency_sigma_x,
                                       cfg.saliency_sigma_y)
        half = max(2, int(round(metrics.WIDTH * cfg.homing_width / 2)))
        self._homing_cols = slice(metrics.WIDTH // 2 - half, metrics.WIDTH // 2 + half)
        self._light_params = None if cfg.light_detector == "threshold" else \
            cfg.peak_light_params()
        self._ttc_foe = cfg.ttc_method == "foe"
        # thresholds and gains in px are for a 64 deg lens: the same angles on this one
        k = cfg.px_scale
        self._found_col_px, self._accept_col_px = cfg.lights_found_col_px * k, \
            cfg.turn_accept_col_px * k
        self._k_center, self._k_homing = cfg.k_center / k, cfg.k_homing / k
        # what lies ahead: the central 64 deg of the view (all of a 64 deg lens's), where
        # a wide lens puts the wall it faces, not the floor and walls at its edges
        self._centre = metrics.central_slices(metrics.HEIGHT, metrics.WIDTH, min(1.0, k))
        self._past_f: deque[np.ndarray] = deque(
            maxlen=cfg.ttc_baseline_frames if self._ttc_foe else 1)
        #: per-stage timestamps (ns) of the last step when profiling, else None
        self.stage_marks: list[int] | None = None
        self._ttc = _Ring(cfg.ttc_window)
        self._entropy = _Ring(cfg.entropy_window)
        self._corridor_ring = _Ring(cfg.corridor_ttc_samples)
        self._foe_ring = _Ring(cfg.corridor_ttc_samples)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget everything: the next frame starts a new run."""
        self.index = 0
        self.mode = CENTERING
        self._prev_img: np.ndarray | None = None
        self._past_f.clear()  # the last ttc_baseline_frames working images, float32
        self._prev_t: float | None = None
        self._dt = self.config.frame_dt
        self._has_home = False
        if self._kernel is not None:
            self._kernel.reset()
        self._home_stack: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._home_smoothed: np.ndarray | None = None
        self._home_ln: np.ndarray | None = None
        self._prev_strips: tuple[np.ndarray, np.ndarray] | None = None
        self._ttc.clear()
        self._entropy.clear()
        self._corridor_ttc = math.nan  # frames, see _expansion_tests
        self._corridor_ring.clear()
        self._corridor_tick = 0
        self._end_frames = 0  # consecutive driving frames under end_ttc_ratio
        self._obstacle_frames = 0  # ... under collision_ttc_ratio
        self._wall_frames = 0  # ... under end_wall_ratio with a near wall's texture
        self._foe_y = math.nan  # px below the centre where the last frames' motion pointed
        self._foe_ring.clear()
        self._apex: int | None = None  # the top triangle's apex row (None: the centre)
        self._approach_m = -1.0  # m driven since an end was declared (-1: not approaching)
        self._light_col_smooth: float | None = None
        self._wall = NOT_SEEN  # this frame's floor-wall lines (corridor_offset)
        self._wall_ema: list[float] | None = None  # [offset, vanishing column px], smoothed
        self._wall_miss = 0  # driving frames in a row without a sighting
        self._wall_n = 0  # sightings in this corridor
        self._wall_lost_s = math.inf  # s since the walls last steered centring (inf: never)
        self._wall_activity = None  # event frames: running mean of |grey - 128| (wall_event_activity_s)
        self._wall_swing = 0.0  # rad: |turn| commanded, forgotten over wall_event_activity_s
        self._shift_smooth = 0.0
        self._homing_turn = 0.0  # rad commanded since the home frame was stored
        self._corridor_turn = 0.0  # rad commanded since this corridor's heading settled
        self._settle_s = 0.0  # s of settled centring in a row in this corridor
        self._settled = False  # the line-up is over: corridor_max_turn_rad counts from here
        self._heading = 0.0  # rad commanded since min_corridor_s in this corridor (no leak)
        self._axis_sum, self._axis_n = 0.0, 0  # _heading summed over lights-ahead frames
        self._axis_ema: float | None = None  # homing_axis_memory_s > 0: their forgetting mean
        self._axis_rate = 0.0  # rad/s: ... and the forgetting mean of their commanded turn rate
        self._axis_t = 0.0  # s of corridor: the last lights-ahead frame
        self._vp_clock = 0.0  # s of frames since the run began (homing_vp_gain > 0)
        self._vp_turn = 0.0  # rad commanded since the run began
        self._vp_seen: deque[tuple[float, float, float]] = deque()  # (clock, _vp_turn, heading)
        self._vp_heading = math.nan  # the last _seen_heading
        self._check: tuple[str, list[float]] | None = None  # checking an end: (mode to resume, TTC ratios)
        self._check_m = 0.0  # m driven in the check so far
        self._check_lit = False  # lights seen in the check
        self._started = False
        self._lights_lost = 0
        self._lights_found = 0
        self._corridor_s = 0.0
        self._stop_count = 0
        self._last_omega = 0.0
        # turning search state
        self._turn_dir = 1.0
        self._turn_phase = "first"
        self._turn_rad = 0.0
        self._turn_target = 0.0
        self._turn_ok = 0
        self._best_entropy = -1.0
        self._best_angle = 0.0
        self._stop_after_corridor = False  # the stop ended a driven corridor (turn_fallback)
        self._turn_min_rad = self.config.turn_min_rad  # rad: this search's (wall_event_turn_min_rad)

    @property
    def last_image(self) -> np.ndarray | None:
        """The 24x32 working image of the last step (None before the first)."""
        return self._prev_img

    @property
    def wall_lines(self) -> CorridorOffset:
        """The floor-wall lines of the last step (NaN fields: not seen; the route
        follower checks where they met)."""
        return self._wall

    @property
    def stages(self) -> tuple[str, ...]:
        """Names of the intervals between consecutive ``stage_marks`` on this path."""
        return STEP_STAGES if self._kernel is None else KERNEL_STAGES

    def warm_up(self) -> dict[str, float]:
        """Compile or load the fused kernel now (seconds spent), not on the first frame:
        call it before a live loop starts. Nothing to do on the numpy path."""
        if self._kernel is None:
            return {"import_s": 0.0, "compile_or_load_s": 0.0}
        from .kernel import warm_up

        return warm_up()

    def set_home(self, img: np.ndarray) -> None:
        """Store a 24x32 frame as home (reference for homing and the divergence)."""
        self._has_home = True
        self._homing_turn = 0.0
        if self._kernel is not None:
            self._kernel.set_home(img)
            return
        self._home_stack = metrics.home_shift_stack(img[:, self._homing_cols])
        hist = metrics.histogram(img)
        self._home_smoothed = metrics.SMOOTHED_TABLE.take(hist)
        self._home_ln = metrics.LN_SMOOTHED_TABLE.take(hist)

    # ------------------------------------------------------------------- step
    def step(self, frame: np.ndarray, t: float) -> FrameRecord:
        """Process one camera frame taken at time ``t`` (s); return the record."""
        if self._kernel is not None:
            return self._step_fused(frame, t)
        t_start, lap = self._start_step()
        cfg = self.config
        img = metrics.downsample(frame)
        lap()

        self._frame_interval(t)

        # percepts (each block is one stage of `lowres-nav profile`) ------------
        hist = np.bincount(img.ravel(), minlength=256)
        ln = metrics.LN_SMOOTHED_TABLE.take(hist)  # shared by entropy and divergence
        h = metrics.entropy_from_ln(hist, ln, _PIXELS)
        lap()
        if self._light_params is not None:
            n_light, light_col = metrics.peak_light_stats(img, apex=self._apex,
                                                          **self._light_params)
        else:
            n_light, light_col = metrics.ceiling_light_stats(img, cfg.light_threshold,
                                                              cfg.reject_low_bright)
        lap()
        if not self._has_home:
            self.set_home(img)
        jeffrey = metrics.jeffrey_from_tables(
            metrics.SMOOTHED_TABLE.take(hist), ln, self._home_smoothed, self._home_ln, _PIXELS)
        lap()
        img_f = img.astype(np.float32)  # shared by homing and time to contact
        sad = metrics.homing_sad_stacked(img_f[:, self._homing_cols], *self._home_stack).tolist()
        shift = metrics.shift_from_sad(sad)
        lap()
        past = self._past_f
        if not past:
            ttc = math.inf
        elif self._ttc_foe:  # against the frame ttc_baseline_frames back: k times the signal
            tau, _, foe_y = metrics.time_to_contact_foe(past[0], img_f, region=cfg.ttc_region)
            ttc = len(past) * tau
            self._foe_y = foe_y
        else:
            ttc = metrics.time_to_contact(past[0], img_f)
        past.append(img_f)
        ttc_median = self._filter_ttc(ttc)
        lap()
        side = self._side_saliency(img)
        lap()
        tex = metrics.texture(img[self._centre])  # the view ahead, not the side walls
        return self._decide_and_record(
            img, t, t_start, lap, h, n_light, light_col, jeffrey, sad[0], sad[1], sad[2], shift,
            ttc, ttc_median, tex, side[0][0], side[0][1], side[0][2],
            side[1][0], side[1][1], side[1][2])

    def _step_fused(self, frame: np.ndarray, t: float) -> FrameRecord:
        """:meth:`step` with every percept from the fused kernel (lowres_nav.kernel): the
        same percepts as the numpy path, in two compiled calls."""
        t_start, lap = self._start_step()
        kernel = self._kernel
        img = kernel.downsample(frame)
        lap()
        self._frame_interval(t)
        if not self._has_home:
            self.set_home(img)
        (h, n_light, light_col, jeffrey, sad_m, sad_z, sad_p, shift, ttc, foe_y, had_past, tex,
         xl, yl, pl, xr, yr, pr) = kernel.percepts(img, self._apex)
        if had_past and self._ttc_foe:
            self._foe_y = foe_y
        ttc_median = self._filter_ttc(ttc)
        lap()
        return self._decide_and_record(
            img, t, t_start, lap, h, int(n_light), None if light_col != light_col else light_col,
            jeffrey, sad_m, sad_z, sad_p, int(shift), ttc, ttc_median, tex, xl, yl, pl, xr, yr, pr)

    def _start_step(self):
        """The step's start time (ns) and its stage timer: when profiling (``stage_marks``
        set), ``lap()`` records the end of each stage; otherwise it does nothing."""
        t_start = time.perf_counter_ns()
        marks = self.stage_marks
        if marks is None:
            return t_start, _no_lap
        marks.clear()
        marks.append(t_start)
        return t_start, self._lap

    def _frame_interval(self, t: float) -> None:
        """The frame interval's estimate, robust to repeated or missing timestamps."""
        if self._prev_t is not None:
            dt = t - self._prev_t
            if 0.0 < dt < 1.0:
                self._dt = 0.8 * self._dt + 0.2 * dt
        self._prev_t = t

    def _filter_ttc(self, ttc: float) -> float:
        """Push a raw TTC (frames) into the median filter; the filtered TTC."""
        if self._ttc_foe:  # filter the expansion rate 1/tau: its noise is symmetric about 0
            self._ttc.push(1.0 / ttc if ttc != 0.0 and math.isfinite(ttc) else 0.0)
            rate = self._ttc.median()
            return 1.0 / rate if rate > 0.0 else (-math.inf if rate < 0.0 else math.inf)
        self._ttc.push(ttc)  # the 2008 method's median of the TTC itself
        return self._ttc.median()

    def _decide_and_record(self, img, t, t_start, lap, h, n_light, light_col, jeffrey,
                           sad_m, sad_z, sad_p, shift, ttc, ttc_median, tex,
                           xl, yl, pl, xr, yr, pr) -> FrameRecord:
        """The mode logic on one frame's percepts, and the frame's record."""
        entropy_median = self._entropy.median() if self._entropy.count >= 5 else math.nan
        self._entropy.push(h)
        p = Percepts(img, self._dt, h, entropy_median, n_light, light_col, jeffrey, ttc_median,
                     self._ttc.count, shift, tex)
        mode, event, v, omega, end = self.decide(p)
        self._prev_img = img

        record = FrameRecord(
            self.index, float(t), mode, event, light_col, n_light, h, jeffrey, ttc, ttc_median,
            self._corridor_ttc, tex, shift, sad_m, sad_z, sad_p, xl, yl, pl, xr, yr, pr,
            end, self._turn_rad if mode == TURNING else 0.0, v, omega,
            (time.perf_counter_ns() - t_start) / 1000.0,
            self._wall.offset if self._wall.seen else None,
            self._wall.vp_col if self._wall.seen else None)
        self.index += 1
        lap()
        return record

    def _lap(self) -> None:
        self.stage_marks.append(time.perf_counter_ns())

    # ---------------------------------------------------------------- decide
    def decide(self, p: "Percepts") -> tuple[str, str, float, float, bool]:
        """Mode logic for one frame's percepts.

        Returns (mode, event, v m/s, omega rad/s, end_of_corridor). ``step``
        calls this; tests may drive it directly from tables of percepts.
        """
        self._dt = p.dt
        self._wall = NOT_SEEN
        if self.config.wall_event_activity_s > 0.0 and p.img is not None:  # every frame
            a = min(1.0, self._dt / self.config.wall_event_activity_s)
            self._wall_activity = event_activity(self._wall_activity, p.img, a)
            # the turn the activity's window has seen (its lines blur while the view turns)
            self._wall_swing += abs(self._last_omega) * self._dt - a * self._wall_swing
        self._vp_clock += self._dt
        self._vp_turn += self._last_omega * self._dt  # the last frame's command, driven since
        if self.mode in (CENTERING, HOMING):
            out = self._drive(p)
        elif self.mode == END_OF_CORRIDOR and self._check is not None:
            out = self._check_drive(p)
        elif self.mode == END_OF_CORRIDOR and self._approach_m >= 0.0:
            out = self._approach(p)
        elif self.mode in (END_OF_CORRIDOR, WALL_STOP):
            self._stop_count += 1
            if self._stop_count >= self.config.stop_frames:
                self._start_turn()
                out = TURNING, "turn_start", 0.0, 0.0, False
            else:
                out = self.mode, "", 0.0, 0.0, False
        else:
            out = self._turn(p)
        self.mode = out[0]
        self._last_omega = out[3]
        return out

    def _drive(self, p: "Percepts") -> tuple[str, str, float, float, bool]:
        cfg = self.config
        self._corridor_s += self._dt
        ttc_s = p.ttc_median * self._dt
        if cfg.homing_vp_gain > 0.0:  # sightings gather while centring too
            self._vp_heading = self._seen_heading(p.img)
            self._see_axis(self._vp_heading)
        lights = p.n_light >= cfg.light_min_pixels
        blank = self._blank(p)
        wall_col = self._wall_column(p.img)

        # 0. the very first view: no lights and a poor view = not facing a corridor
        if not self._started:
            self._started = True
            rich = cfg.start_entropy_bits if cfg.start_entropy_bits > 0.0 else cfg.entropy_high
            if not lights and (p.entropy < rich or blank):
                self._enter_stop(WALL_STOP, self._open_side(p.img))
                return WALL_STOP, "start_not_corridor", 0.0, 0.0, False

        # 1. end of corridor, wall, obstacle: stop ---------------------------
        driven = self._corridor_s >= cfg.min_corridor_s
        if cfg.end_rule == "relative":
            end, obstacle = self._expansion_tests(p, ttc_s)
        else:  # the 2008 rule: absolute TTC; an obstacle only when the view is poor
            end = p.jeffrey >= cfg.jeffrey_end and 0.0 < ttc_s <= cfg.end_ttc_s
            obstacle = (p.ttc_frames >= cfg.ttc_window and 0.0 < ttc_s <= cfg.collision_ttc_s
                        and p.entropy < cfg.entropy_high)
        checked = self._checks_end(ttc_s, p.texture, self._lights_far(p))
        if driven and end:
            self._enter_stop(END_OF_CORRIDOR, 1.0 if cfg.turn_first == "left" else -1.0)
            if checked:
                return self._begin_check("end_of_corridor", True)
            if cfg.end_rule == "relative" and cfg.end_approach_m > 0.0:
                self._approach_m = 0.0  # seen from afar: drive on to the junction first
                return END_OF_CORRIDOR, "end_of_corridor", cfg.v_homing, 0.0, True
            return END_OF_CORRIDOR, "end_of_corridor", 0.0, 0.0, True
        drop = p.entropy_median - p.entropy if math.isfinite(p.entropy_median) else 0.0
        if blank or drop >= cfg.entropy_drop_bits:
            self._enter_stop(WALL_STOP, self._open_side(p.img))
            if driven:
                # a corridor driven this far that ends in a blank wall: its end (a blank
                # wall gives neither divergence nor time to contact)
                return END_OF_CORRIDOR, "end_blank_wall", 0.0, 0.0, True
            return WALL_STOP, "wall_entropy", 0.0, 0.0, False
        if obstacle:
            self._enter_stop(WALL_STOP, self._open_side(p.img))
            if checked:
                return self._begin_check("end_close_wall" if driven else "wall_ttc", driven)
            if driven:
                # a wall close ahead filling the view at the end of a driven corridor
                return END_OF_CORRIDOR, "end_close_wall", 0.0, 0.0, True
            return WALL_STOP, "wall_ttc", 0.0, 0.0, False

        # 2. centering <-> homing --------------------------------------------
        event = ""
        if self.mode == CENTERING:
            self._lights_lost = 0 if lights else self._lights_lost + 1
            if self._lights_lost >= cfg.lights_lost_frames:
                self.mode = HOMING
                self.set_home(p.img)
                self._shift_smooth = 0.0
                self._lights_found = 0
                event = "lights_lost"
        else:
            # lights far to one side while homing are a side corridor's, not ours
            ahead = lights and abs(p.light_col - metrics.CENTER_COL) <= self._found_col_px
            self._lights_found = self._lights_found + 1 if ahead else 0
            if self._lights_found >= cfg.lights_found_frames:
                self.mode = CENTERING
                self._lights_lost = 0
                self._light_col_smooth = None
                event = "lights_found"

        # 3. command ------------------------------------------------------------
        if self.mode == CENTERING:
            v = cfg.v_cruise
            if lights and p.light_col is not None:
                a = cfg.light_smoothing
                s = self._light_col_smooth
                s = p.light_col if s is None else a * p.light_col + (1.0 - a) * s
                self._light_col_smooth = s
                if wall_col is not None:  # the corridor's walls, not the lights, say where
                    s = wall_col
                elif self._wall_lost_s < cfg.wall_lost_hold_s:
                    s = None  # the walls steered and are lost (an opening ahead): hold course
                omega = 0.0 if s is None else -self._k_center * (s - metrics.CENTER_COL)
                if self._corridor_s >= cfg.min_corridor_s and \
                        abs(p.light_col - metrics.CENTER_COL) <= self._found_col_px:
                    # following lights ahead: the corridor's axis, for homing
                    self._axis_sum += self._heading
                    self._axis_n += 1
                    # else the seen axis, below; and not while the walls steer on that axis
                    # (wall_event_max_rad): the lights ahead, followed on the heading the
                    # walls' offset asks for, would teach that heading as the axis
                    if not math.isfinite(self._vp_heading) and not (
                            wall_col is not None and cfg.wall_event_max_rad > 0.0):
                        self._follow_axis()
            elif wall_col is not None:
                omega = -self._k_center * (wall_col - metrics.CENTER_COL)
            else:
                omega = 0.0  # lights blinked out for a frame or two: hold course
            seen = self._vp_heading if cfg.homing_vp_gain > 0.0 else math.nan
            if cfg.centre_vp_max_rad > 0.0 and abs(seen) >= cfg.centre_vp_max_rad and \
                    omega * seen > 0.0:
                # lights that would turn the robot further off the axis seen in the
                # edges are not the corridor's (a stray on its ceiling edge: event frames)
                omega = 0.0
        else:
            v = cfg.v_homing
            a = cfg.homing_smoothing
            self._shift_smooth = a * p.shift + (1.0 - a) * self._shift_smooth
            omega = self._k_homing * self._shift_smooth
            seen = self._vp_heading if cfg.homing_vp_gain > 0.0 else math.nan
            if math.isfinite(seen):
                # the axis seen in the frame's edges: steer back to it (event frames), in
                # place of the shift (wrong-signed a sixth of the time on event frames;
                # it cancelled the pull back to the axis in no-lights seed 0)
                omega = -cfg.homing_vp_gain * seen
            elif cfg.homing_heading_gain > 0.0 and self._corridor_s >= cfg.min_corridor_s:
                # hold the corridor's heading by the commanded turns: the mean heading on
                # which lights ahead were followed, else the heading once settled
                omega += cfg.homing_heading_gain * (self._axis() - self._heading)
            # homing only holds the home heading: forward motion biases the shift
            # (the view expands), so never steer far from where home was taken
            self._homing_turn += self._last_omega * self._dt
            if wall_col is not None and cfg.wall_event_activity_s > 0.0:
                # event frames: the floor-wall lines seen while homing say where the
                # corridor is, as they do while centring (offset-row seed 1: its lights
                # hang 0.8 m right of the walls' centre, so once centred on the walls
                # they stood too far off to end homing; it homed 24 s and drifted 1.1 m)
                omega = -self._k_center * (wall_col - metrics.CENTER_COL)
            elif abs(self._homing_turn) >= cfg.homing_max_turn_rad and \
                    omega * self._homing_turn > 0 and not self._toward_axis(omega) and \
                    not omega * seen < 0.0:
                omega = 0.0
        # a corridor is straight: once the robot has settled in it, lights or a view that
        # would turn it further than corridor_max_turn_rad from that heading are the next
        # corridor's, seen through an opening ahead (a wide lens sees them early). Settled:
        # min_corridor_s driven, and centring on lights has commanded at most
        # corridor_settle_omega for corridor_settle_s in a row (the line-up after a start or
        # a turn is over: it may outlast min_corridor_s, and a budget that counted it then
        # blocked centring on a true offset for good), or corridor_settle_max_s more passed.
        # The sum forgets with time constant corridor_turn_memory_s, but only while it does
        # not block: the slow steady correction of a wheel bias (a few mrad/s for minutes:
        # commanded turns the robot never makes) never reaches the limit, while a swing
        # toward other lights does, and stays blocked as long as they pull.
        steady = self.mode == CENTERING and lights and abs(omega) <= cfg.corridor_settle_omega
        self._settle_s = self._settle_s + self._dt if steady else 0.0
        if self._corridor_s < cfg.min_corridor_s:
            self._corridor_turn = self._heading = 0.0
            self._axis_sum, self._axis_n = 0.0, 0
            self._axis_ema, self._axis_rate = None, 0.0
            self._settled = False
        else:
            self._heading += self._last_omega * self._dt
            if self._settled:
                self._corridor_turn += self._last_omega * self._dt
            self._settled = self._settled or self._settle_s >= cfg.corridor_settle_s or \
                self._corridor_s - cfg.min_corridor_s >= cfg.corridor_settle_max_s
        limit = cfg.corridor_max_turn_rad
        # event frames: the floor-wall lines bringing the robot back from a clear offset
        # (wall_event_budget_offset of the half width) toward the centre line are not the
        # next corridor's lights through an opening (dim seed 2: back from a wrong swing,
        # the budget blocked every turn toward the centre line for 19 s, into the wall)
        back = wall_col is not None and cfg.wall_event_activity_s > 0.0 and \
            self._wall_ema is not None and \
            abs(self._wall_ema[0]) >= cfg.wall_event_budget_offset and \
            omega * self._wall_ema[0] < 0.0
        if limit > 0.0 and abs(self._corridor_turn) >= limit and \
                omega * self._corridor_turn > 0 and not back:
            omega = 0.0
        elif cfg.corridor_turn_memory_s > 0.0:
            self._corridor_turn -= self._corridor_turn * min(
                1.0, self._dt / cfg.corridor_turn_memory_s)
        omega = min(max(omega, -cfg.omega_max), cfg.omega_max)
        return self.mode, event, v, omega, False

    def _turn(self, p: "Percepts") -> tuple[str, str, float, float, bool]:
        cfg = self.config
        self._turn_rad += self._last_omega * self._dt
        angle = self._turn_rad
        lights = p.n_light >= cfg.light_min_pixels
        past_min = abs(angle) >= self._turn_min_rad

        # a new corridor: lights ahead near the centre and a rich view
        centred = lights and p.light_col is not None and \
            abs(p.light_col - metrics.CENTER_COL) <= self._accept_col_px
        if past_min and centred and p.entropy >= cfg.entropy_high:
            self._turn_ok += 1
            if self._turn_ok >= cfg.turn_accept_frames:
                return self._finish_turn(p, CENTERING, "corridor_found")
        else:
            self._turn_ok = 0
        if past_min and p.entropy > self._best_entropy:
            self._best_entropy, self._best_angle = p.entropy, angle

        d = self._turn_dir
        if self._turn_phase == "first" and d * angle >= cfg.turn_search_rad:
            self._turn_phase = "second"
        elif self._turn_phase == "second" and -d * angle >= cfg.turn_search_rad:
            # at the end of a driven corridor (a dead end) the way on is the corridor it
            # came from, not a rich view that may be a corner close by (turn_fallback)
            back = self._stop_after_corridor and cfg.turn_fallback == "back"
            if self._best_entropy >= cfg.entropy_high and not back:
                self._turn_phase, self._turn_target = "back", self._best_angle
            else:  # nothing on either side: turn around and go back
                self._turn_phase, self._turn_target = "back", -d * math.pi
        if self._turn_phase == "back":
            err = self._turn_target - angle
            if abs(err) <= cfg.turn_omega * self._dt:
                return self._finish_turn(p, HOMING, "corridor_guess")
            return TURNING, "", 0.0, math.copysign(cfg.turn_omega, err), False
        sign = d if self._turn_phase == "first" else -d
        return TURNING, "", 0.0, sign * cfg.turn_omega, False

    # --------------------------------------------------------------- helpers
    def _expansion_tests(self, p: "Percepts", ttc_s: float) -> tuple[bool, bool]:
        """(end of corridor, obstacle) from the filtered TTC against the corridor's own.

        Down a corridor the whole-image TTC is set by the side walls, floor and
        ceiling (7-9 s at 0.4 m/s in a 2 m simulated corridor, whatever the
        distance to the end), and it scales with speed and with the lens. The
        corridor's own TTC is the median of the filtered TTC sampled every
        ``corridor_ttc_every`` frames over the last ``corridor_ttc_samples``
        samples (driving frames only), so neither a spike nor the last seconds
        of an approach move it. The end wall shows as a TTC well below it, at
        any speed. The first ten samples come three times as often; until
        ``corridor_ttc_min_samples`` are in (3: 0.3 s after the filter is full) the
        absolute test of the 2008 rule stands in for the end test, and none are taken in
        a corridor's first ``corridor_ttc_skip_s`` of driving.
        """
        cfg = self.config
        tau = p.ttc_median
        if not (p.ttc_frames >= cfg.ttc_window and 0.0 < tau < math.inf):
            self._end_frames = self._obstacle_frames = self._wall_frames = 0
            return False, False
        ring = self._corridor_ring
        self._corridor_tick += 1
        # the first samples come every few frames, so that a short recording gets its
        # corridor TTC within about a second of a full filter
        every = cfg.corridor_ttc_every if ring.count >= 10 else max(1, cfg.corridor_ttc_every // 3)
        if self._corridor_tick >= every and self._corridor_s < cfg.corridor_ttc_skip_s:
            self._corridor_tick = 0  # leaving a start or a turn: not the corridor's own TTC
        elif self._corridor_tick >= every:
            self._corridor_tick = 0
            ring.push(tau)
            if ring.count >= cfg.corridor_ttc_min_samples:
                self._corridor_ttc = ring.median()
            if cfg.light_apex == "foe" and math.isfinite(self._foe_y):
                # driving down a corridor, the motion points at its vanishing point
                self._foe_ring.push(self._foe_y)
                if self._foe_ring.count >= 3:
                    low = int(round(metrics.HEIGHT / 2 + self._foe_ring.median()))
                    self._apex = min(max(low, metrics.HEIGHT // 2),
                                     metrics.HEIGHT // 2 + cfg.light_apex_max_px)
        base = self._corridor_ttc
        safety = ttc_s <= cfg.safety_ttc_s
        if math.isnan(base):  # the first second of driving: the absolute end test
            return p.jeffrey >= cfg.jeffrey_end and ttc_s <= cfg.end_ttc_s, safety
        ratio = tau / base
        self._end_frames = self._end_frames + 1 if ratio <= cfg.end_ttc_ratio else 0
        self._obstacle_frames = self._obstacle_frames + 1 if ratio <= cfg.collision_ttc_ratio \
            else 0
        # event frames (end_wall_texture > 0): a view of a near wall's texture and a TTC
        # that is low, if not low enough for the end test (before a wall 0.5-1 m out the
        # event TTC read 0.2-0.5 of the corridor's, crossings seed 2 drove into it)
        near = cfg.end_wall_texture > 0.0 and p.texture <= cfg.end_wall_texture and \
            ratio <= cfg.end_wall_ratio
        self._wall_frames = self._wall_frames + 1 if near else 0
        return self._end_frames >= cfg.end_confirm_frames or \
            self._wall_frames >= cfg.end_confirm_frames, \
            self._obstacle_frames >= cfg.obstacle_confirm_frames or safety

    def _wall_column(self, img: np.ndarray) -> float | None:
        """With ``wall_centre_gain_px`` > 0 (on event frames, ``homing_vp_gain`` > 0, only
        with ``wall_event_activity_s`` > 0: their lines are fitted to the running activity,
        :func:`lowres_nav.corridor_offset.corridor_offset_events`): the column centring
        should put in the image centre (px), from the floor-wall lines
        (:func:`lowres_nav.corridor_offset.corridor_offset`):
        their vanishing column (where the robot's heading points, whatever its offset) plus
        ``wall_centre_gain_px`` x the lateral offset (fraction of the half width, + left),
        so that a robot left of the centre line steers right until it is back on it, and
        not under the lights, which may hang off the centre line. Both are smoothed
        (``wall_smoothing``), the vanishing column carried along by the turn commanded
        since the last frame. None before ``wall_min_frames`` sightings in this corridor
        or after ``wall_hold_frames`` frames without one: centre on the lights then, but
        not in the first ``wall_lost_hold_s`` after the walls steered (centring holds
        course: the walls are lost where an opening or the corridor's end comes, and the
        lights then in view are the next corridor's: ``offset-row`` seed 1 swung 0.3 rad
        toward them and turned into the inner corner)."""
        cfg = self.config
        events = cfg.wall_event_activity_s > 0.0
        if cfg.wall_centre_gain_px <= 0.0 or (cfg.homing_vp_gain > 0.0 and not events):
            return None
        if events and cfg.wall_event_max_rad > 0.0:
            return self._event_wall_column()
        k = cfg.px_scale
        ema = self._wall_ema
        if ema is not None:  # the last frame's turn moved the vanishing point in the image
            ema[1] += self._last_omega * self._dt * metrics.WIDTH / 2.0 / math.tan(
                math.radians(cfg.camera_hfov_deg) / 2.0)
        self._wall = seen = corridor_offset_events(self._wall_activity) if events else \
            corridor_offset(img)
        if seen.seen:
            if ema is None or self._wall_miss >= cfg.wall_hold_frames:
                self._wall_ema = ema = [seen.offset, seen.vp_col]
            else:
                a = cfg.wall_smoothing
                ema[0] += a * (seen.offset - ema[0])
                ema[1] += a * (seen.vp_col - ema[1])
        if not self._walls_steer(ema, seen.seen):
            return None
        return ema[1] + cfg.wall_centre_gain_px * k * ema[0]

    def _walls_steer(self, ema, seen: bool) -> bool:
        """Count this frame's sighting (``seen``) or miss; then: do the smoothed walls
        (``ema``: offset, column) steer centring? Not before ``wall_min_frames`` sightings
        in the corridor, nor after ``wall_hold_frames`` misses in a row; counts the time
        they have not."""
        cfg = self.config
        if seen:
            self._wall_miss = 0
            self._wall_n += 1
        else:
            self._wall_miss += 1
        if ema is None or self._wall_miss >= cfg.wall_hold_frames or \
                self._wall_n < cfg.wall_min_frames:
            self._wall_lost_s += self._dt
            return False
        self._wall_lost_s = 0.0
        return True

    def _approach(self, p: "Percepts") -> tuple[str, str, float, float, bool]:
        """After an end declared from afar: drive straight on at ``v_homing`` for
        ``end_approach_m`` (commanded speed x time), unless the view goes blank or the
        filtered TTC falls to ``collision_ttc_ratio`` of the corridor's or to
        ``safety_ttc_s``; then stand still.

        The relative rule declares an end wall 0.9-2.4 m away in the simulator; a
        junction's crossing corridor is best turned into from near its centre-line,
        about 1 m from the end wall of a 2 m corridor.
        """
        cfg = self.config
        v = cfg.v_homing
        self._approach_m += v * self._dt
        blank = self._blank(p)
        tau = p.ttc_median
        close = 0.0 < tau < math.inf and (tau * self._dt <= cfg.safety_ttc_s or (
            self._corridor_ttc > 0.0 and tau <= cfg.collision_ttc_ratio * self._corridor_ttc))
        if blank or close or self._approach_m >= cfg.end_approach_m:
            self._approach_m = -1.0
            self._stop_count = 0
            return END_OF_CORRIDOR, "end_reached", 0.0, 0.0, False
        return END_OF_CORRIDOR, "", v, 0.0, False

    def _blank(self, p: "Percepts") -> bool:
        """A view with nothing in it (a wall filling it): entropy at most
        ``entropy_wall_bits`` (bits) or texture at most ``blank_texture`` (1/px)."""
        cfg = self.config
        return p.entropy <= cfg.entropy_wall_bits or p.texture <= cfg.blank_texture

    def _side_saliency(self, img: np.ndarray) -> list[tuple[float, float, float]]:
        """(X bits, Y nats, P) for the left and right strips (see mapping.saliency).

        X is the entropy and Y the Jeffrey divergence to the previous frame of
        each strip's gradient histogram, computed for both strips at once with
        the same tables as :func:`metrics.entropy` and
        :func:`metrics.jeffrey_divergence` (both strips hold the same number of
        samples every frame).
        """
        cfg = self.config
        g = metrics.side_strip_counts(img, self._strip, cfg.grad_bins, cfg.grad_bin_width)
        ln = metrics.LN_SMOOTHED_TABLE.take(g)
        smoothed = metrics.SMOOTHED_TABLE.take(g)
        n, log2n, inv_n_ln2 = self._strip_consts
        sides = self._strip_sides  # (2 * bins, 2): sums the left and the right bins
        s0, s1 = np.dot(g * ln, sides).tolist()  # sum of n ln n per strip
        x0 = max(log2n - s0 * inv_n_ln2, 0.0)
        x1 = max(log2n - s1 * inv_n_ln2, 0.0)
        prev = self._prev_strips
        if prev is None:
            y0 = y1 = 0.0
        else:
            d0, d1 = np.dot((smoothed - prev[0]) * (ln - prev[1]), sides).tolist()
            y0, y1 = max(d0 / n, 0.0), max(d1 / n, 0.0)
        self._prev_strips = (smoothed, ln)
        return [(x0, y0, self._saliency(x0, y0)), (x1, y1, self._saliency(x1, y1))]

    def _enter_stop(self, mode: str, turn_dir: float) -> None:
        self._stop_count = 0
        self._turn_dir = turn_dir
        self._stop_after_corridor = mode == END_OF_CORRIDOR or (
            self._corridor_s >= self.config.min_corridor_s)
        self._turn_min_rad = self._search_min_rad()  # EventRules: the camera's turn_min_rad

    def _start_turn(self) -> None:
        self._turn_phase = "first"
        self._turn_rad = 0.0
        self._turn_ok = 0
        self._best_entropy = -1.0
        self._best_angle = 0.0

    def resume(self, img: np.ndarray) -> None:
        """Follow the corridor ahead from a standstill, after another controller (the
        route follower, :mod:`lowres_nav.network`) has turned the robot: ``img`` (the
        24x32 working image, e.g. :attr:`last_image`) becomes home, the corridor timers
        and filters restart as after a turn of the navigator's own, and the mode is
        homing until lights are found ahead."""
        self._finish_turn(Percepts(img, self._dt, 0.0, math.nan, 0, None, 0.0, math.inf, 0, 0),
                          HOMING, "")
        self._approach_m = -1.0
        self._check = None
        self._end_frames = self._obstacle_frames = 0
        self._started = True
        self.mode = HOMING
        self._last_omega = 0.0

    def executed(self, omega: float) -> None:
        """Another controller (the route follower) drove this frame's yaw rate instead
        of the one :meth:`step` returned: the turn integrators (homing, corridor and
        search turns) count what was driven, not what was asked for."""
        self._last_omega = float(omega)

    def _finish_turn(self, p: "Percepts", mode: str, event: str):
        self.set_home(p.img)
        self._corridor_s = 0.0
        self._corridor_turn = self._heading = 0.0
        self._axis_sum, self._axis_n = 0.0, 0
        self._axis_ema, self._axis_rate = None, 0.0
        self._wall_ema, self._wall_miss, self._wall_n = None, 0, 0
        self._wall_lost_s = math.inf
        self._settle_s = 0.0
        self._lights_lost = 0
        self._lights_found = 0
        self._light_col_smooth = None
        self._shift_smooth = 0.0
        self._ttc.clear()
        self._entropy.clear()
        return mode, event, 0.0, 0.0, False

    @staticmethod
    def _open_side(img: np.ndarray) -> float:
        """+1 (left) if the left half has the richer histogram, else -1 (right); halves
        within ``metrics.OPEN_SIDE_TIE_BITS`` of each other are a tie, which goes left
        (a mirrored ramp has equal entropies that rounding orders either way)."""
        half = img.shape[1] // 2
        left = metrics.entropy(metrics.histogram(img[:, :half]))
        right = metrics.entropy(metrics.histogram(img[:, half:]))
        return 1.0 if left >= right - metrics.OPEN_SIDE_TIE_BITS else -1.0


@dataclass(slots=True)
class Percepts:
    """One frame's percepts as the mode logic sees them."""

    img: np.ndarray  # the 24x32 frame (stored as home when a corridor or homing starts)
    dt: float  # s, current estimate of the frame interval
    entropy: float  # bits
    entropy_median: float  # bits, median of recent frames before this one (NaN: too few)
    n_light: int  # bright pixels in the top triangle
    light_col: float | None  # px
    jeffrey: float  # nats, to home
    ttc_median: float  # frames
    ttc_frames: int  # how many raw TTC values the median is over
    shift: int  # homing shift, px
    texture: float = 1.0  # 1/px, metrics.texture (1: a richly detailed view)
