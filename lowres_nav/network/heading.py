"""The route follower's heading: the corridor's axis it holds and turns from.

:class:`HeadingRules` is a mixin of :class:`~lowres_nav.network.follower.RouteFollower`
(it uses the follower's state: ``self.cfg``, ``self.nav``, the axis deques, ``self._s``):
the odometry's axis (the median heading of recent centring frames), the walls' axis (the
heading minus the floor-wall lines' vanishing column, from sightings whose lines meet on
the camera's horizon), the hold through a junction, a turn of 90 or 180 degrees measured
from one of them, and the alignment on the ceiling lights after a turn. Angles in rad
(odometry frame, + left), rows and columns in pixels of the 24x32 working image.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..edge_heading import DEFAULT_TILT_DEG
from ..metrics import CENTER_COL, HEIGHT, WIDTH
from ..navigator import FrameRecord
from ..vanishing import camera_geometry

if TYPE_CHECKING:
    from .follower import FollowerConfig


def _median_heading(headings) -> float:
    """rad: the median of ``headings`` (rad, a non-empty sequence), each taken around the
    newest one, so that headings either side of +-pi are not split apart."""
    ref = headings[-1]
    return ref + float(np.median([math.remainder(a - ref, 2 * math.pi) for a in headings]))


def wall_cluster(axes, ref: float, half: float, agree: float) -> tuple[float, int]:
    """(axis, count): the largest cluster of the walls' axes ``axes`` (rad, odometry; each
    a sighting's heading minus its vanishing column's angle) lying within ``2 * half`` of
    each other and whose median is within ``agree`` of ``ref`` (rad, the odometry's
    axis), its median and size; (NaN, 0) when no sighting is that close to ``ref``. Of
    clusters as large, the one closest to ``ref``. The corridor's walls are straight: their
    sightings agree wherever the robot is; a line fitted to a door's foot or an opening's
    far corner gives sightings of its own that agree with each other, not with the walls.
    Taken around ``ref``, so that axes either side of +-pi are not split apart."""
    rel = sorted(math.remainder(a - ref, 2 * math.pi) for a in axes)
    best, best_n, j = math.nan, 0, 0
    for i in range(len(rel)):
        j = max(j, i)
        while j + 1 < len(rel) and rel[j + 1] - rel[i] <= 2.0 * half:
            j += 1
        n = j - i + 1
        h = i + n // 2  # the cluster rel[i..j]'s median, without copying it
        mid = rel[h] if n % 2 else 0.5 * (rel[h - 1] + rel[h])
        if abs(mid) > agree:
            continue
        if n > best_n or (n == best_n and abs(mid) < abs(best)):
            best, best_n = mid, n
    return (ref + best, best_n) if best_n else (math.nan, 0)


def align_reading(headings: list[float], cfg: FollowerConfig) -> float:
    """The correction an alignment after a turn trusts (rad, > 0: the robot is turned left
    of the lights' axis), from the lights' headings read on standing frames (NaN: not
    seen); NaN when none is trusted. The longest run of consecutive frames that saw the
    lights must be at least ``align_seen`` long and agree within ``align_spread_rad``
    (max - min), and its median must lie in ``align_min_rad``..``align_max_rad``: a wrong
    reading (a crossing corridor's light, a single light) flickers between frames or lies
    far off, where an odometry turn's error stays within 0.3 rad and mostly within 0.15."""
    best: list[float] = []
    run: list[float] = []
    for a in list(headings) + [math.nan]:
        if math.isfinite(a):
            run.append(float(a))
            continue
        if len(run) > len(best):
            best = run
        run = []
    if len(best) < cfg.align_seen or max(best) - min(best) > cfg.align_spread_rad:
        return math.nan
    phi = float(np.median(best))
    return phi if cfg.align_min_rad < abs(phi) <= cfg.align_max_rad else math.nan


class HeadingRules:
    """The follower's axis, hold, turn and alignment (a mixin of ``RouteFollower``)."""

    def _start_turn(self, action: str, odom_theta: float) -> None:
        """Turn by 90 (180) degrees from the corridor's axis (corridors are straight and
        meet at right angles): the walls' axis when there is one (:meth:`_hold_axis`),
        else the median odometry heading of the last ``axis_frames`` driving frames, or
        the heading now without them. The odometry's median covers the last 0.8 m and
        follows the centring's swings: annex-1 s0 (follow8) turned back from a look
        0.15 rad off the corridor (the walls' axis was 0.004 rad from the true one) and
        homed 0.6 m off-centre into a corner it then took for a dead end; clinic-2 s1's
        last turn started 0.044 rad off (the walls: 0.008)."""
        self.state, self._pending = "turn", action
        self._lights_refused = False
        angle = {"left": math.pi / 2, "right": -math.pi / 2, "back": math.pi,
                 "ahead": 0.0}[action]
        self._turn_dir = 1.0 if angle > 0 else -1.0
        if self._turn_base == self._turn_base:  # after a peek: from the axis it started on
            axis = self._turn_base
        elif len(self._axis) >= 10:
            walls = self._walls_axis()
            if walls != walls:  # just after a turn from them: the axis it turned to
                walls = self._turn_prior()[0]
            self._turn_on_walls = walls == walls
            axis = walls if self._turn_on_walls else self._odometry_hold_axis()
        else:
            axis = odom_theta
            self._turn_on_walls = False
        self._turn_target = axis + angle
        self._turn_far = abs(math.remainder(self._turn_target - odom_theta, 2 * math.pi)) \
            > math.pi / 2

    def _corridor_axis(self) -> float:
        return _median_heading(self._axis)

    def _vp_angle(self, vp_col: float) -> float:
        """rad, + left: the heading of the floor-wall lines' vanishing column ``vp_col``
        (px) seen from the robot's heading: the corridor's axis is the robot's heading
        minus this (a vanishing column right of the centre: the robot faces left of it)."""
        c = self.nav.config
        f = WIDTH / 2.0 / math.tan(math.radians(c.camera_hfov_deg) / 2.0)
        return math.atan((vp_col - CENTER_COL) / f)

    def _hold_axis(self) -> float:
        """rad (odometry): the heading the hold through a junction steers to. The walls'
        axis (:meth:`_walls_axis`: from the sightings of their vanishing column outside
        junctions, each the heading minus the column's angle, so it does not follow the
        centring's swings) when there is one; else the median odometry heading of the last
        ``hold_axis_frames`` driving frames. The odometry's axis of
        the last ``axis_frames`` follows the swings: wards-2 s0 held the swing of its
        return to the centre line after a look, 0.13 rad toward the right wall, for the
        4 m of ``hold_max_m``, where the walls showed the axis 0.12 rad to the left all
        along."""
        walls = self._walls_axis()
        return walls if walls == walls else self._odometry_hold_axis()

    def _set_turn_prior(self) -> None:
        """A turn into a new corridor has ended: when it was measured from the walls'
        axis, the heading it turned to (its target, after the alignment on the lights) is
        the new corridor's axis to within a few hundredths of a rad (the odometry's error
        over the turn), and the prior of :meth:`_turn_prior`. Not when the lights'
        alignment at its end was refused (``turn_prior_doubt``): of the 29 refused in the
        lead's final runs of main 2f60b22 (worlds not held out), 17 read the robot's true
        error after the turn (0.07-0.18 rad, the walls' axis it turned from was off) and
        12 were wrong: the turn's axis is then in doubt either way. wards-1 s3 turned back
        at a dead end 0.18 rad off (the lights: 0.13), the prior kept the true walls out
        and the hold through the next T steered along it into the guard; the T's right
        went untaken."""
        if self._turn_on_walls and not (self.cfg.turn_prior_doubt and self._lights_refused):
            self._prior_axis, self._prior_s = self._turn_target, self._s
        else:
            self._prior_axis = self._prior_s = math.nan

    def _turn_prior(self) -> tuple[float, float]:
        """(axis, tolerance) in rad (odometry): within ``turn_prior_m`` of path after a
        turn measured from the walls' axis, the axis it turned to and how far from it a
        walls' axis may lie (``turn_prior_rad`` plus ``turn_prior_drift_rad_m`` per metre
        since); (NaN, NaN) otherwise. After a turn the walls' axis is learnt anew, and
        the first sightings of a new corridor can be lines on something else: archive-2
        s1 and s4 (main bfd1b83) turned back at a dead end 0.4 m off-centre to within
        0.03 and 0.10 rad of the true axis, then learnt a walls' axis 0.32 and 0.17 rad
        off the heading turned to within a metre (the odometry's own axis, which had
        bounded it at 0.2 rad, followed the navigator's centring as it swung 0.2 rad
        toward the side wall), and the hold through the next opening steered along it
        into the wall."""
        c = self.cfg
        gone = self._s - self._prior_s
        if c.turn_prior_m <= 0.0 or not gone <= c.turn_prior_m:
            return math.nan, math.nan
        return self._prior_axis, c.turn_prior_rad + c.turn_prior_drift_rad_m * max(0.0, gone)

    def _odometry_hold_axis(self) -> float:
        """rad (odometry): the hold's axis without the walls: the axis a turn just
        turned to (:meth:`_turn_prior`), else the median heading of the
        last ``hold_axis_frames`` driving frames (the last ``axis_frames``, 0.8 m, take in
        the centring's swings: archive-1 s4 held a swing 0.07-0.09 rad off for 4 m past its
        X, the T after it lost in the drift)."""
        prior = self._turn_prior()[0]
        if prior == prior:
            return prior
        return _median_heading(self._axis_long) if self._axis_long else self._corridor_axis()

    def _walls_axis(self) -> float:
        """rad (odometry): the walls' axis of :meth:`_hold_axis`, NaN when there is none.
        With ``wall_cluster_rad`` > 0 (the default): the median of :func:`wall_cluster`
        of the kept sightings, at least ``wall_cluster_min`` of them within
        ``wall_agree_rad`` of the odometry's axis; archive-1 s2 (main fcceff1) had its 41
        sightings from the start's first metre, a third reading 0.38 rad off, a third
        0.01-0.03 rad, their median 0.15 rad off: the hold and the turn after it steered
        along that into the side wall. Otherwise (the ninth session's rule): the median
        of all of them, at least ``wall_axis_min``, within ``wall_axis_max_rad`` of the
        odometry's axis."""
        if self.cfg.wall_axis_min <= 0 or not self._axis:
            return math.nan
        if self._fresh_axis == self._fresh_axis:  # corrected inside this junction
            return self._fresh_axis
        if self.cfg.wall_cluster_rad > 0.0:
            kept = self._wall_consensus(self._wall_axis)[0]
            return self._newest_walls(kept) if kept == kept else kept
        if len(self._wall_axis) < self.cfg.wall_axis_min:
            return math.nan
        walls = _median_heading(self._wall_axis)
        if abs(math.remainder(walls - self._corridor_axis(), 2 * math.pi)) > \
                self.cfg.wall_axis_max_rad:
            return math.nan
        return walls

    def _newest_walls(self, kept: float) -> float:
        """rad (odometry): the walls' axis as seen lately: the median of the newest
        ``fresh_frames`` kept sightings whose lines met on the horizon as a fresh one's
        must (:meth:`_fresh_row`; the lines seen as an opening comes into view meet
        lower: clinic-1 s1's X, 0.5-0.7 px, 0.02-0.09 rad off) when at least
        ``fresh_min`` of them lie within
        ``2 * fresh_rad`` of each other and within ``wall_join_rad`` of ``kept`` (the
        consensus of all of them), else ``kept``. The wheels drift under the odometry at
        up to 0.015 rad per metre (the simulator's seeds 0, 2, 4 on archive, museum,
        hotel: their true heading minus the odometry's, linear in path length): 60 kept
        sightings, gathered over several metres, lag the walls by a few hundredths;
        archive-1 s2 entered its T with the walls' axis 0.035 rad off, where its last
        30 sightings read the true axis within 0.02."""
        c = self.cfg
        if c.fresh_rad <= 0.0 or len(self._wall_recent) < c.fresh_min:
            return kept
        axis, n = wall_cluster(self._wall_recent, kept, c.fresh_rad, c.wall_join_rad)
        return axis if n >= c.fresh_min else kept

    def _wall_consensus(self, axes) -> tuple[float, int]:
        """(axis, count) of :func:`wall_cluster` on ``axes`` around the odometry's axis
        (just after a turn measured from the walls: around the axis turned to, within
        its tolerance, :meth:`_turn_prior`); (NaN, count) when fewer than
        ``wall_cluster_min`` agree."""
        c = self.cfg
        ref, agree = self._turn_prior()  # just after a turn: near the axis turned to
        if ref != ref:
            ref, agree = self._corridor_axis(), c.wall_agree_rad
        axis, n = wall_cluster(axes, ref, c.wall_cluster_rad, agree)
        return (axis if n >= c.wall_cluster_min else math.nan), n

    def _join_walls(self, wall: float) -> None:
        """A sighting's walls' axis ``wall`` (rad, odometry) joins the kept sightings, or
        the rivals' when there is a walls' axis and it is more than ``wall_join_rad`` off
        it: corridors are straight, their axis does not move. The rivals take over when
        their own cluster is at least as large as the kept one's and closer to the
        odometry's axis by ``wall_join_rad`` (the walls' axis had been read from wrong
        lines; the navigator's centring follows the wrong lines too, so the odometry's
        axis leans toward them: archive-1 s2 had its right axis replaced by one 0.2 rad
        off when the margin was 0, the odometry's axis 0.14 from one, 0.15 from the
        other). archive-1 s1
        (main fcceff1): 29 sightings made the walls' axis 0.02 rad off the true one; past
        the X, 1.5 m of lines on an opening's far corner read 0.13-0.3 rad off, filled the
        60 kept sightings and moved it 0.22 rad off; the hold through the next T steered
        along that into the side wall."""
        kept, n = self._wall_consensus(self._wall_axis)
        if kept != kept or abs(math.remainder(wall - kept, 2 * math.pi)) <= \
                self.cfg.wall_join_rad:
            self._wall_axis.append(wall)
            self._walls_seen_s = self._s
            if self._fresh_row():
                self._wall_recent.append(wall)
            return
        self._wall_rival.append(wall)
        rival, n_rival = self._wall_consensus(self._wall_rival)
        ref = self._corridor_axis()
        if rival == rival and n_rival >= n and abs(math.remainder(rival - ref, 2 * math.pi)) \
                + self.cfg.wall_join_rad < abs(math.remainder(kept - ref, 2 * math.pi)):
            self.events.append({"s_m": round(self._s, 3), "note": "walls' axis replaced",
                                "rad": round(math.remainder(rival - kept, 2 * math.pi), 3)})
            self._wall_axis, self._wall_rival = self._wall_rival, self._wall_axis
            self._wall_rival.clear()
            self._wall_recent.clear()

    def _learn_axes(self, rec: FrameRecord, theta: float) -> None:
        """A centring frame outside junctions: its odometry heading ``theta`` (rad) joins
        the odometry's axis; its floor-wall sighting (the lines' vanishing column,
        ``rec.wall_vp_col``) joins the walls' axis when :meth:`_on_horizon` (see
        :meth:`_join_walls`)."""
        self._axis.append(theta)
        self._axis_long.append(theta)
        self._rebase_walls()
        if rec.wall_vp_col is None:
            return
        lines = getattr(self.nav, "wall_lines", None)  # this frame's lines (None: unknown)
        row = lines.vp_row if lines is not None else math.nan
        if not self._on_horizon(row):
            return
        wall = theta - self._vp_angle(rec.wall_vp_col)
        if self.cfg.wall_cluster_rad > 0.0:
            self._join_walls(wall)
        else:
            self._wall_axis.append(wall)

    def _learn_fresh(self, rec: FrameRecord, theta: float) -> None:
        """A driving frame inside a junction (the hold): its floor-wall sighting, when
        its lines meet on the horizon within ``fresh_row_tol_px`` below and
        ``wall_row_above_px`` above, joins the fresh sightings; when at least
        ``fresh_min`` of the last ``fresh_frames`` lie within ``2 * fresh_rad`` of each
        other and within ``wall_join_rad`` of the walls' axis (the fresh one once there
        is one; else the odometry's hold axis), their median is the walls' axis for the
        rest of the junction (:meth:`_walls_axis`: the hold, a turn made there) and
        after it (:meth:`_rebase_walls`). The kept sightings are the walls seen before
        the junction in odometry, and the wheels drift under the odometry: archive-1 s2
        (main c07841b) held an axis 0.063 rad off the true one through its X, 0.05 of
        it drift since the sightings were made, while 80 fresh sightings there read
        the true axis within 0.03 (their lines met 16.3-17.1 px down, the horizon at
        16.9; the wrong lines at the X's corners met 17.3-18.0 px down and 0.1-0.17
        rad off). The kept axis, 0.06 off, then took in those wrong lines past the X
        and the hold through the next opening drove along it into the right wall."""
        c = self.cfg
        if c.fresh_rad <= 0.0 or rec.wall_vp_col is None or not self._axis:
            return
        if not self._fresh_row():
            return
        self._wall_fresh.append(theta - self._vp_angle(rec.wall_vp_col))
        if len(self._wall_fresh) < c.fresh_min:
            return
        ref = self._fresh_axis
        if ref != ref:
            ref = self._walls_axis()
        if ref != ref:
            ref = self._odometry_hold_axis()
        # the wheels drift under the odometry (up to 0.015 rad/m): the reference, seen
        # last fresh_seen_s ago, may be off by that much more
        tol = c.wall_join_rad + c.fresh_drift_rad_m * max(0.0, self._s - self._walls_seen_s)
        axis, n = wall_cluster(self._wall_fresh, ref, c.fresh_rad, tol)
        if n < c.fresh_min:
            return
        if self._fresh_axis != self._fresh_axis:
            self.events.append({"s_m": round(self._s, 3), "note": "walls' axis corrected "
                                "in the junction", "rad": round(math.remainder(
                                    axis - ref, 2 * math.pi), 3)})
        self._fresh_axis = axis
        self._walls_seen_s = self._s

    def _fresh_row(self) -> bool:
        """Whether this frame's floor-wall lines meet on the horizon within
        ``fresh_row_tol_px`` below and ``wall_row_above_px`` above it (a row known)."""
        lines = getattr(self.nav, "wall_lines", None)
        row = lines.vp_row if lines is not None else math.nan
        return row == row and -self.cfg.wall_row_above_px <= row - self._horizon_row() \
            <= self.cfg.fresh_row_tol_px

    def _rebase_walls(self) -> None:
        """A centring frame outside junctions after one: a walls' axis corrected inside
        it (:meth:`_learn_fresh`) replaces the kept sightings by the fresh ones that
        agree with it (within ``2 * fresh_rad``) and clears the rivals; the fresh
        sightings are cleared either way."""
        if self._fresh_axis == self._fresh_axis:
            lim = 2.0 * self.cfg.fresh_rad
            agree = [a for a in self._wall_fresh
                     if abs(math.remainder(a - self._fresh_axis, 2 * math.pi)) <= lim]
            self._wall_axis.clear()
            self._wall_axis.extend(agree)
            self._wall_recent.clear()
            self._wall_recent.extend(agree)
            self._wall_rival.clear()
            self._fresh_axis = math.nan
        self._wall_fresh.clear()

    def _on_horizon(self, row: float) -> bool:
        """Whether floor-wall lines meeting at ``row`` (px; NaN: not known, counts) can
        be the corridor's walls: lines parallel to the corridor's axis meet on the
        camera's horizon whatever the heading, here at most ``wall_row_tol_px`` below
        :meth:`_horizon_row` and ``wall_row_above_px`` above it. A line fitted to
        something else (a door's foot, an opening's far corner) meets the other
        elsewhere: in archive's pale hall, past its X, the lines met 0.6-1.8 rows below
        the horizon on 1.5 m of frames, their vanishing column 0.13-0.34 rad off the
        true heading; those sightings, 60 in a row, had made the walls' axis 0.21 rad
        off, and the hold through the next opening drove the robot along it toward a
        side wall (archive-1 s1, s4). The walls' own lines met 15.9-17.0 rows down
        there, 16.5-18.0 on campus and wards (17.0 most often; the default camera's
        horizon: 16.9); with 0.6 px either way archive-1 s0 kept too few of its first
        corridor's sightings for a walls' axis and held the navigator's 0.09 rad drift
        through the X. A horizon learned from the sightings was no better: in
        archive-1's first corridor the wrong lines outnumbered the walls' 3 to 1."""
        tol = self.cfg.wall_row_tol_px
        if tol <= 0.0 or row != row:
            return True
        return -self.cfg.wall_row_above_px <= row - self._horizon_row() <= tol

    def _horizon_row(self) -> float:
        """px from the top: ``horizon_row``, or the horizon of a pinhole camera with the
        navigator's ``camera_hfov_deg`` tilted up by the default 12 degrees."""
        if self.cfg.horizon_row == self.cfg.horizon_row:
            return self.cfg.horizon_row
        return camera_geometry(WIDTH, HEIGHT, self.nav.config.camera_hfov_deg,
                               DEFAULT_TILT_DEG)[3]

    def _end_align(self, odom_theta: float) -> None:
        """After ``align_frames`` standing frames at a turn's end: the median heading the
        lights show is turned out (a short turn to ``odom_theta - phi``) when at least
        ``align_seen`` consecutive frames saw it, they agree within ``align_spread_rad``
        and it is off the axis by ``align_min_rad``..``align_max_rad`` (at most
        ``align_walls_max_rad`` when the turn was measured from the walls' axis);
        otherwise the turn ends as the odometry made it."""
        phi = align_reading(self._align, self.cfg)
        self._align = None
        if math.isfinite(phi) and self._turn_on_walls and \
                abs(phi) > self.cfg.align_walls_max_rad:
            # the turn was measured from the walls' axis (its error: the odometry's over
            # 90 degrees, a few hundredths of a rad): a larger reading is the lights'
            # error. clinic-2 s1 (main c748bba) read -0.148 rad where the robot stood
            # 0.116 rad the other way, turned it out and hit the wall 1.7 m on
            self.events.append({"s_m": round(self._s, 3), "note": "lights' alignment "
                                "not trusted: the turn was on the walls' axis",
                                "rad": round(-phi, 3), "after": self._pending})
            phi = math.nan
            self._lights_refused = True
        self._aligned = True
        self.state = "turn"
        if math.isfinite(phi):
            self.events.append({"s_m": round(self._s, 3), "note": "aligned on the lights",
                                "rad": round(-phi, 3), "after": self._pending})
            self._turn_target = odom_theta - phi
            self._turn_far = False
            self._turn_dir = -1.0 if phi > 0 else 1.0
        else:
            self._turn_target = odom_theta
