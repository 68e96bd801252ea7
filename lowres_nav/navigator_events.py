"""The navigator's rules for event frames (docs/events.md), mixed into
:class:`lowres_nav.navigator.Navigator` as :class:`EventRules`.

Every rule here acts only with a field the event-frame settings switch on
(:mod:`lowres_nav.events.tuning`); at the camera's defaults each is off, so the camera's
drive does not pass through them (or passes with the camera's values):

* the heading hold's axis (``homing_heading_gain``, ``homing_axis_memory_s``,
  ``wall_event_rate_max``): the corridor's heading by the commanded turns, learned on lights
  ahead, from the axis seen in the edges (``homing_vp_gain``, :meth:`EventRules._seen_heading`)
  or from the floor-wall lines' own vanishing column;
* the floor-wall lines on event frames (``wall_event_max_rad``):
  :meth:`EventRules._event_wall_column`;
* the turn search's least angle after a stop with the lines seen
  (``wall_event_turn_min_rad``): :meth:`EventRules._search_min_rad`;
* the end check (``end_check_m``, ``wall_event_light_check``): an end or obstacle from the
  TTC ratio is checked by a short drive before the robot stops.

The methods read and write the navigator's state (``self._heading``, ``self._axis_ema``, ...,
set up in ``Navigator.reset``); angles in rad (> 0 turned left), rates in rad/s, distances
in m, columns in px of the 32 x 24 working image.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from . import metrics
from .corridor_offset import NOT_SEEN, corridor_offset_events, corridor_offset_events_through
from .edge_heading import DEFAULT_TILT_DEG, edge_heading
from .modes import CENTERING, END_OF_CORRIDOR
from .vanishing import camera_geometry

if TYPE_CHECKING:
    from .navigator import Percepts


class EventRules:
    """The event-frame rules of :class:`lowres_nav.navigator.Navigator` (a mixin)."""

    def _seen_heading(self, img: np.ndarray) -> float:
        """With ``homing_vp_gain`` > 0: the heading off the corridor axis (rad, > 0 turned
        left) seen in this frame's axis-parallel edges
        (:func:`lowres_nav.edge_heading.edge_heading`), as the median of the sightings
        of the last ``homing_vp_window_s`` (each carried to now by the turns commanded
        since; sightings beyond ``homing_vp_max_rad`` dropped): one frame's edges are
        off by more than 0.2 rad about a tenth of the time (a side opening's edges, a
        wall seen from close by). NaN with fewer than ``homing_vp_min_seen`` sightings in the window."""

        cfg = self.config
        now = self._vp_clock
        phi = edge_heading(img, min_grad=cfg.homing_vp_min_grad)
        if math.isfinite(phi) and abs(phi) <= cfg.homing_vp_max_rad:
            self._vp_seen.append((now, self._vp_turn, phi))
        while self._vp_seen and now - self._vp_seen[0][0] > cfg.homing_vp_window_s:
            self._vp_seen.popleft()
        if len(self._vp_seen) < max(1, cfg.homing_vp_min_seen):
            return math.nan
        return float(np.median([h + self._vp_turn - turn for _, turn, h in self._vp_seen]))

    def _see_axis(self, seen: float) -> None:
        """With ``homing_axis_memory_s`` > 0 and a seen heading (``homing_vp_gain`` > 0):
        the heading hold's axis learns the commanded heading at which the robot would
        face the axis seen in the edges (``_heading - seen``), forgotten over the same
        memory, in place of the heading on which lights ahead were followed (a stray
        "light" near the centre taught it a wrong axis: ``no-lights``, ``straight``)."""
        if math.isfinite(seen) and self._corridor_s >= self.config.min_corridor_s:
            self._learn_axis(self._heading - seen, None)

    def _toward_axis(self, omega: float) -> bool:
        """With the heading hold on (``homing_heading_gain`` > 0, event frames): ``omega``
        turns the robot back toward the corridor's heading, so the homing limit (which
        guards against steering away from home) must not block it. Off: always False."""
        if self.config.homing_heading_gain <= 0.0 or \
                self._corridor_s < self.config.min_corridor_s:
            return False
        return omega * (self._axis() - self._heading) > 0.0

    def _follow_axis(self) -> None:
        """On a frame that follows lights ahead: update the forgetting mean of the heading
        and of the commanded turn rate (``homing_axis_memory_s`` > 0)."""
        self._learn_axis(self._heading, self._last_omega)

    def _learn_axis(self, heading: float, rate: float | None) -> None:
        """With ``homing_axis_memory_s`` > 0: move the heading hold's axis toward
        ``heading`` (rad, commanded since ``min_corridor_s``) and, unless ``rate`` is None,
        its ramp rate toward ``rate`` (rad/s), both forgetting over that memory."""
        memory = self.config.homing_axis_memory_s
        if memory <= 0.0:
            return
        a = min(1.0, self._dt / memory)
        if self._axis_ema is None:
            self._axis_ema, self._axis_rate = heading, (0.0 if rate is None else rate)
        else:
            self._axis_ema += a * (heading - self._axis_ema)
            if rate is not None:
                self._axis_rate += a * (rate - self._axis_rate)
        bound = self.config.wall_event_rate_max
        if bound > 0.0 and self.config.wall_event_max_rad > 0.0:
            self._axis_rate = min(max(self._axis_rate, -bound), bound)
        self._axis_t = self._corridor_s

    def _axis(self) -> float:
        """The corridor's heading for the heading hold (rad, commanded turns since
        ``min_corridor_s``). By default the mean heading of the frames that followed lights
        ahead (after 15 of them; else 0, the heading once settled). With
        ``homing_axis_memory_s`` > 0: their forgetting mean, which lags a steady ramp
        (the commands that correct a wheel bias: heading that changes although the robot
        does not turn) by ramp x memory, carried forward at the ramp's rate to now. The
        plain mean would send the robot back to the middle of that ramp: into a side wall
        by the corridor's end (`distractor`, `dim`, `clinic` seed 2)."""
        memory = self.config.homing_axis_memory_s
        if memory > 0.0:
            if self._axis_ema is None:
                return 0.0
            ahead = memory + (self._corridor_s - self._axis_t)
            return self._axis_ema + self._axis_rate * ahead
        return self._axis_sum / self._axis_n if self._axis_n >= 15 else 0.0

    def _event_wall_column(self) -> float | None:
        """:meth:`_wall_column` on event frames with ``wall_event_max_rad`` > 0. The
        heading off the corridor's axis is the heading hold's (``_heading - _axis()``, rad,
        > 0 turned left: the turns commanded since the axis was last seen in the edges or
        followed on lights ahead), not the lines' own vanishing column: over the activity's
        window that column lags and under-reads a turn (facing 0.1 rad off, 15.9 px for the
        true 18.1). The lines are fitted through the vanishing point of that heading
        (:func:`lowres_nav.corridor_offset.corridor_offset_events_through`); their offset,
        plus ``wall_event_lean`` x the heading, is a sighting only while the heading and the
        turn commanded over the activity's window (``_wall_swing``) are both within
        ``wall_event_max_rad`` (facing further off, or just after a turn, the activity's
        boundary leans: 0.2-0.4 of the half width at 0.1 rad), in a corridor driven
        ``min_corridor_s`` (the heading is counted from there), and, with
        ``wall_event_jump`` > 0, within that of the smoothed offset (an opening on one side
        moves that side's line) unless ``wall_hold_frames`` sightings in a row were not.
        The column to centre: the heading's vanishing column plus ``wall_centre_gain_px``
        x the smoothed offset, as the camera's rule; None as there."""
        cfg = self.config
        self._wall = NOT_SEEN
        if self._corridor_s < cfg.min_corridor_s:
            self._wall_miss += 1
            self._wall_lost_s += self._dt
            return None
        f, cx, _, horizon = camera_geometry(metrics.WIDTH, metrics.HEIGHT, cfg.camera_hfov_deg,
                                            DEFAULT_TILT_DEG)
        steady = self._wall_swing <= cfg.wall_event_max_rad
        if steady and self.mode == CENTERING and not math.isfinite(self._vp_heading):
            # while centring, where no edges are seen, the lines' own vanishing column
            # teaches the heading hold's axis (forgotten over homing_axis_memory_s): one
            # window's reads a heading short, but it is unbiased facing the axis, so the
            # hold settles on it. Not while homing: with no lights to hold the heading,
            # the short reads let the axis follow a drift (night seed 0: 0.2 rad off
            # into the side wall)
            free = corridor_offset_events(self._wall_activity)
            if free.seen:
                self._learn_axis(self._heading - math.atan((free.vp_col - cx) / f), None)
        phi = self._heading - self._axis()
        vp_col = cx + f * math.tan(phi)
        seen = corridor_offset_events_through(self._wall_activity, vp_col, horizon)
        ema = self._wall_ema
        fresh = ema is None or self._wall_miss >= cfg.wall_hold_frames
        ok = seen.seen and abs(phi) <= cfg.wall_event_max_rad and steady
        offset = seen.offset + cfg.wall_event_lean * phi if ok else math.nan
        if ok and cfg.wall_event_jump > 0.0 and not fresh and \
                abs(offset - ema[0]) > cfg.wall_event_jump:
            ok = False
        if ok:
            self._wall = replace(seen, offset=float(offset))
            if fresh:
                self._wall_ema = ema = [offset, vp_col]
            else:
                ema[0] += cfg.wall_smoothing * (offset - ema[0])
        if not self._walls_steer(ema, ok):
            return None
        ema[1] = vp_col
        return vp_col + cfg.wall_centre_gain_px * cfg.px_scale * ema[0]

    def _search_min_rad(self) -> float:
        """The least turn (rad) at which the turn search about to begin accepts a corridor:
        ``turn_min_rad``, or with ``wall_event_turn_min_rad`` > 0 (event frames, walls on)
        and the floor-wall lines seen within the last ``wall_event_activity_s``, at least
        ``wall_event_turn_min_rad``. Stopped facing the corridor's axis (within
        ``wall_event_max_rad``), a new corridor of a right-angle plan lies near a quarter
        turn or more; lights centred well short of that are the end wall's or a corner's
        (``crossings`` seed 0: 0.93 rad at a dead end, into the corner)."""
        cfg = self.config
        walls = cfg.wall_event_turn_min_rad > 0.0 and cfg.wall_event_max_rad > 0.0 and \
            self._wall_lost_s <= cfg.wall_event_activity_s
        return max(cfg.turn_min_rad, cfg.wall_event_turn_min_rad) if walls else cfg.turn_min_rad

    def _checks_end(self, ttc_s: float, texture: float, lights_far: bool = False) -> bool:
        """With ``end_check_m`` > 0 (event frames): an end or obstacle from the TTC ratio
        on this frame is checked before the robot stops (:meth:`_check_drive`) when the
        view's texture (1/px) is not a near wall's (at least ``end_check_texture``), or,
        with ``lights_far`` (:meth:`_lights_far`), lights are in view: a TTC and a view
        that agree stop the robot at once, as does the safety TTC."""
        cfg = self.config
        return cfg.end_check_m > 0.0 and cfg.end_rule == "relative" and \
            (texture >= cfg.end_check_texture or lights_far) and \
            not 0.0 < ttc_s <= cfg.safety_ttc_s

    def _lights_far(self, p: "Percepts") -> bool:
        """Event frames, walls on (``wall_event_light_check`` and ``wall_event_max_rad`` >
        0): ceiling lights in view (``light_min_pixels``) say the view is not a near wall's
        whatever its texture: a light is in view only while it is more than ~3 m ahead (the
        ceiling 2.3 m over the lens, the view's top ~36 deg up), so no wall stands nearer.
        Every end of the walls-on suite within 2.6 m of the wall was declared with no
        light in view; ``textureless`` seed 1 stopped 7.4 m short (a light passing out of
        view dipped the TTC to 0.16 of the corridor's; its blank walls' texture, 0.06, read
        as a near wall's, so the end was not checked) and ran out of time."""
        cfg = self.config
        return cfg.wall_event_light_check and cfg.wall_event_max_rad > 0.0 and \
            p.n_light >= cfg.light_min_pixels

    def _begin_check(self, event: str, end: bool) -> tuple[str, str, float, float, bool]:
        """Start the check drive of the end (``end``) or obstacle that ``event`` names."""
        self._check = (self.mode, [])
        self._approach_m = 0.0
        self._check_m = 0.0
        self._check_lit = False
        return END_OF_CORRIDOR, event, self.config.v_homing, 0.0, end

    def _check_drive(self, p: "Percepts") -> tuple[str, str, float, float, bool]:
        """An end or obstacle declared from the TTC ratio: drive straight on at
        ``v_homing`` for ``end_check_m`` (commanded speed x time), then decide. On event
        frames the filtered TTC dips 4-10 m before a wall as deep and as long as at a
        true end 1-2 m out (an edge entering the view, a light's mirror image in a glass
        door, a ceiling light passing overhead) and then recovers, while before a wall it
        stays low. The end is cancelled and the mode before it resumes (``end_cancelled``)
        if over the check's second half the filtered TTC was back at ``end_check_ratio`` of
        the corridor's or above (the median of those frames; no expansion or a receding view
        counts as back) and the view is not a wall close ahead: its texture at least
        ``end_check_texture`` (event frames within 1 m of a wall: 0.05-0.06, further than
        1.5 m: 0.12-0.17) or lights seen (:meth:`_lights_far`); else the robot stands
        still as after an approach (``end_reached``). A blank view or the safety TTC stops
        it at once.

        With ``end_check_lit_m`` > 0 the check's ``end_check_m`` counts from the last
        frame with ceiling lights in view (:meth:`_lights_far`), for at most
        ``end_check_lit_m`` of driving in all; on those frames the TTC ratio need only be
        above the obstacle test's ``collision_ttc_ratio``, and a check that saw lights ends
        with the view judged clear. A light close ahead is the nearest thing in an event
        frame's view: its own expansion holds the whole view's TTC at 0.4-0.6 of the
        corridor's while it passes out through the top (``offset-row`` seed 0, 10.8 m from
        the wall), and its leaving takes the view's texture with it (0.18 to 0.08 per px:
        ``straight`` seed 0, 6.3 m out); a light is in view only while more than ~3 m ahead,
        so no wall is near. A ratio at the obstacle test's held under a light is still an
        end."""
        cfg = self.config
        v = cfg.v_homing
        self._approach_m += v * self._dt
        self._check_m += v * self._dt
        if cfg.homing_vp_gain > 0.0:  # the sightings' window goes on
            self._vp_heading = self._seen_heading(p.img)
        tau, base = p.ttc_median, self._corridor_ttc
        mode, ratios = self._check
        ratio = tau / base if 0.0 < tau < math.inf and base > 0.0 else math.inf
        lit = self._lights_far(p)
        if cfg.end_check_lit_m > 0.0 and lit:
            self._check_lit = True
            self._approach_m = 0.0
            # under a light the ratio is judged against the obstacle test's own
            # (collision_ttc_ratio): back at end_check_ratio once scaled by their quotient
            low = cfg.collision_ttc_ratio
            ratio = ratio * cfg.end_check_ratio / low if low > 0.0 else math.inf
        ratios.append(ratio)
        blank = self._blank(p)
        safety = 0.0 < tau < math.inf and tau * self._dt <= cfg.safety_ttc_s
        long = cfg.end_check_lit_m > 0.0 and self._check_m >= cfg.end_check_lit_m
        if not (blank or safety or long) and self._approach_m < cfg.end_check_m:
            return END_OF_CORRIDOR, "", v, 0.0, False
        self._check = None
        self._approach_m = -1.0
        self._stop_count = 0
        recovered = float(np.median(ratios[len(ratios) // 2:])) >= cfg.end_check_ratio
        clear = p.texture >= cfg.end_check_texture or lit or self._check_lit
        if not (blank or safety) and recovered and clear:
            self._end_frames = self._obstacle_frames = 0
            return mode, "end_cancelled", v, 0.0, False
        return END_OF_CORRIDOR, "end_reached", 0.0, 0.0, False
