"""The route follower's stops and looks: what it does where the robot stands.

:class:`StopRules` is a mixin of :class:`~lowres_nav.network.follower.RouteFollower` (it
uses the follower's state: ``self.cfg``, ``self.nav``, the junction under way, the path
length ``self._s``; split out in the twelfth session, no change to a drive): the end of a
corridor the navigator stopped at (drive on through a junction it stopped inside, creep to
the end wall, then T, corner or dead end), the look into a side before a one-sided
junction counts (a turn in place, the verdict of :mod:`~lowres_nav.network.peeks`, the turn
back or on), the rules that drive on where the navigator would stop, and the last-resort
wall guard's turn (:mod:`~lowres_nav.network.guard`). Angles in rad (odometry frame, +
left), rows and columns in pixels of the 24x32 working image, path lengths in m.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ..modes import HOMING, WALL_STOP
from ..navigator import END_OF_CORRIDOR, TURNING, FrameRecord
from .guard import turned, wall_sides
from .junctions import other_side
from .peeks import (BRANCH, CORNER, LOOK_BOTH, LOOK_SEEN, NO_BRANCH, OTHER_CORNER, STEM_T,
                    Peek, verdict)
from .percepts import floor_ahead, floor_rows


class StopRules:
    """Corridor ends, looks into a side and the guard's turn (a mixin: see the module)."""

    def _at_end(self, odom_theta: float, crept: bool = False) -> None:
        """The navigator stands at the end of a corridor: a junction it stopped inside
        (drive on), else creep toward the end wall, then: T, corner or dead end."""
        img = self.nav.last_image
        ahead = floor_ahead(img) if img is not None else math.nan
        recount = self._just_counted()
        if self._next() == "forward" and ahead > self.cfg.blocked_rows and recount:
            # the stop is in the junction just counted (no opening since): not a second
            # one; drive on
            self.events.append({"s_m": round(self._s, 3), "note": "stop in the junction "
                                "just counted: driving on", "floor_ahead": round(ahead, 2)})
            self.nav.resume(img)
            return
        if self._next() == "forward" and ahead > self.cfg.blocked_rows and \
                (crept or ahead > self.cfg.open_rows):
            # "forward" next and no wall close ahead: the navigator stopped in a junction
            # (the end wall it saw is further on): forward it is. With the floor ahead
            # short of open_rows it creeps on first and decides after: a wall ~2 m ahead
            # reads 3.0-3.1 rows, and the navigator's stop there (hotel-1 s2, annex-2 s1,
            # main 05defbe) was a corner, whose "forward" taken at once was one
            # instruction used too many
            self._take("forward", "end")
            self.events[-1]["floor_ahead"] = round(ahead, 2)
            self.nav.resume(img)
            # the square's far half is still ahead: along the axis through it, whatever
            # the navigator makes of the crossing (see _drive_on)
            self._drive_on_until = self._s + self.cfg.stop_forward_m
            self._hold_until = max(self._hold_until, self._drive_on_until)
            return
        want = self._next()
        if ahead > self.cfg.open_rows and crept and self.cfg.creep_look and \
                want in ("left", "right") and self._done_at != self._done_at:
            # crept its whole creep_max_m with floor still far ahead and a turn next: the
            # stop was no wall, and the creep (no openings counted while it lasts) may
            # have carried the robot into a crossing. hotel-2 s0 (look12's first runs):
            # the navigator stopped 2.5 m short of the last X, the creep ended at its
            # centre and the robot drove on through it, the `left` unused. Look at the
            # instructed side first, as at a junction's centre (a wall there: back on
            # the axis and on, nothing used)
            self.events.append({"s_m": round(self._s, 3), "note": "crept on with floor "
                                "ahead: looking at the instructed side",
                                "floor_ahead": round(ahead, 2)})
            self._pending, self._approach_sides = want, (want,)
            self._peek_at_centre(odom_theta)
            return
        if ahead > self.cfg.open_rows:
            # floor far ahead: the navigator's end was not a wall (lights of a crossing
            # corridor, an X); drive on
            self.events.append({"s_m": round(self._s, 3), "note": "end with floor ahead: "
                                "driving on", "floor_ahead": round(ahead, 2)})
            self.nav.resume(img)
            return
        if not crept:
            self._recount_at_stop = recount
            # the navigator stops 0.3-1.8 m short of the end wall; a crossing corridor's
            # centre-line is about 1 m from it. Turning where it stopped left the robot up
            # to 0.8 m off the new corridor's centre, and a peek from there looks at its
            # own corridor's side wall: creep on first (see the "creep" state in step)
            self.state, self._creep_from = "creep", self._s
            return
        j = self._junction
        if j is None and self._recount_at_stop and self.events and \
                self.events[self._last_take_event].get("junction") == "passed":
            # a "forward" counted as passed just before a stop with a wall ahead (no
            # opening since): the robot was still in that junction, and the corridor ends
            # there (a corner, a T's stem): the pass was wrong. Counting the stop as well
            # had counted one junction twice (a "passed" and an "end" 0.25 m apart): the
            # route ran one instruction ahead. The "forward" is given back; the stop
            # decides with the junction's sides
            self.taken.pop()
            self._done_at = math.nan
            self.events.append({"s_m": round(self._s, 3), "note": "the pass just counted "
                                "was this corridor end: forward given back",
                                "sides": list(self._last_sides)})
        if j is not None:
            j.drop_short(self.cfg.min_open_m)
        recent = set(j.sides) if j is not None else set()
        if j is None and self._s - self._last_junction_s <= self.cfg.end_memory_m:
            recent |= set(self._last_sides)
        self._junction = None
        self._last_sides = tuple(sorted(recent))
        finished = self._done_at == self._done_at
        if len(recent) == 2 and not finished and self.instructions and \
                self._next() not in ("left", "right"):
            # both sides seen, a wall ahead and "forward" next: forward is impossible at a
            # T's stem, and the two sides were a corner's branch and a door or recess
            # across it (or a pass counted early, given back above): look both ways, a
            # corridor either way is the corner (turning left blindly had used the
            # "forward" at a corner)
            self._look_both_ways(img, odom_theta)
        elif len(recent) == 2 and not finished:
            want = self._next() if self.instructions else self._model_action()
            if want not in ("left", "right"):
                want = want or "left"  # forward is impossible at a T's stem
                self.events.append({"s_m": round(self._s, 3), "note": "forward impossible "
                                    "at a corridor end; turning left"})
                want = "left"
            self._take(want, "end")
            self._start_turn(want, odom_theta)
        elif len(recent) == 1:
            self._corner(next(iter(recent)), odom_theta)
        elif self._wanted_at_stop() in ("left", "right"):
            # no opening seen, but a turn is next: a T reached from its stem whose openings
            # were both missed (the centring pulled toward one of them) would be taken for
            # a dead end; peek to the instructed side first, then the other; walls both
            # ways: a dead end after all (see _peek_end)
            want = self._wanted_at_stop()
            self._corner(other_side(want), odom_theta, openings_seen=0)
        elif self.instructions and not finished:
            # no opening seen and no turn next ("forward"): a corner whose branch the
            # outer columns never saw (they meet the end wall, not the branch, when the
            # robot comes in off-centre or turned) would be a dead end and turned back
            # from (annex-1 s0, follow8: the corner at the main corridor's end, 0.55 m
            # off-centre). Look both ways first, the side with more floor in view first:
            # a corridor either way is the corner (no instruction used), walls both
            # ways a dead end (_peek_end)
            self._look_both_ways(img, odom_theta)
        else:
            self.events.append({"s_m": round(self._s, 3), "junction": "dead end",
                                "action": "back"})
            self._start_turn("back", odom_theta)

    def _drive_on(self, rec: FrameRecord, img: np.ndarray) -> FrameRecord:
        """Within ``stop_forward_m`` of a "forward" used at a stop (the navigator stopped
        inside an X): the navigator's own stop or turn there, with floor ahead above
        ``blocked_rows``, is not a corridor end. The crossing's lights or its open sides
        end or blank the navigator's view again, and its stop had ended the route in the
        square (a "forward" that was the last instruction) or started its own turning
        search there. The navigator resumes and the robot creeps on, holding the axis
        (``_hold_until``); a wall close ahead still stops it."""
        if not (self._s < self._drive_on_until and (
                rec.mode in (WALL_STOP, TURNING) or
                (rec.mode == END_OF_CORRIDOR and rec.v == 0.0))):
            return rec
        ahead = floor_ahead(img)
        if not ahead > self.cfg.blocked_rows:
            return rec
        if not self.events or self.events[-1].get("note") != "driving on through the square":
            self.events.append({"s_m": round(self._s, 3), "note": "driving on through the "
                                "square", "floor_ahead": round(ahead, 2)})
        self.nav.resume(img)
        return replace(rec, mode=HOMING, v=self.cfg.creep_v, omega=0.0, event="")

    def _homing_short(self, rec: FrameRecord, ahead: float) -> bool:
        """At a one-sided junction's centre: the navigator homing (no lights ahead to
        centre on, fewer than ``corner_light_pixels`` in view) and no more than
        ``open_rows`` of floor ahead (``ahead``, rows: :func:`floor_ahead`; a wall within
        about 3 m): the corridor does not go
        on. A corner whose end wall the navigator has not stopped at yet (or a T reached
        from its stem): looking into the seen side there finds the corner's branch and
        uses the instruction (hotel-2 s2-s4, tenth session: 2.75-3.0 rows at an L, its
        `right` used there). Of the lead's tenth-session looks from one-sided centres
        (the worlds not held out) the 17 with 2.5-4.5 rows ahead, 15 at T's and X's,
        were all centring on lights; the 3 homing ones were hotel-2's L. Not looked at
        there, the corridor's end decides (its stop peeks at a corner); deciding at the
        centre as a stop does (both sides looked at) had turned back as from a dead
        end at a false opening in a corridor going on (hotel-1 s0, s2)."""
        return rec.mode == HOMING and rec.light_pixels < self.cfg.corner_light_pixels and \
            not ahead > self.cfg.open_rows

    def _end_stop(self, img: np.ndarray) -> None:
        """The navigator stops after the route's last instruction, short of ``_done_at``:
        a wall ends the route there, but with more than ``open_rows`` of floor ahead the
        stop was no wall (the lights of a crossing just passed ended the navigator's
        view) and the robot drives on to the route's end. clinic-1 s1 (tenth session):
        a "forward" passed at the last X, the navigator's end 0.5 m on with the wing's end
        wall 4.4 m away, and the route ended 0.90 m past the square, short of the 1 m
        the scorer needs."""
        ahead = floor_ahead(img) if img is not None else math.nan
        if ahead > self.cfg.open_rows and self._s < self._done_at:
            self.events.append({"s_m": round(self._s, 3), "note": "end with floor ahead "
                                "after the last instruction: driving on",
                                "floor_ahead": round(ahead, 2)})
            self.nav.resume(img)
            return
        self.state = "done"

    def _floor_sides(self, img: np.ndarray) -> tuple[float, float]:
        """(left, right) rows of floor in view in the outer strips (:func:`floor_rows`),
        a side without a reading as -inf: which side sees more floor."""
        left, right = floor_rows(img, self.cfg.strip)
        return (left if math.isfinite(left) else -math.inf,
                right if math.isfinite(right) else -math.inf)

    def _look_both_ways(self, img: np.ndarray, odom_theta: float) -> None:
        """At a stop with a wall ahead and "forward" next: look to the side with more
        floor in view, then the other (:meth:`_peek_end`): a corridor either way is a
        corner (turned into, no instruction used); walls both ways a dead end."""
        left, right = self._floor_sides(img)
        first = "left" if left >= right else "right"
        self._start_peek(Peek(other=first, seen=other_side(first), want="forward"),
                         odom_theta)

    def _just_counted(self) -> bool:
        """A "forward" was counted within ``recount_m`` of path and no opening was seen
        since (instructed runs): a stop now is in that junction."""
        return bool(self.instructions) and self._junction is None and \
            self.taken[-1:] == ["forward"] and self._s - self._last_take_s <= self.cfg.recount_m

    def _corner(self, side: str, odom_theta: float, **info: Any) -> None:
        """One opening seen (``side``) and a wall ahead: a corner, or a T reached from its
        stem whose other opening was missed. The percepts cannot tell them apart from
        here, and the difference matters only when the next instruction is a turn (a
        corner uses no instruction, a T's stem does). Then peek: turn 90 degrees to the
        side not seen and look for floor ahead (:meth:`_peek_end`); otherwise turn into
        ``side`` as a corner. Driving by a route model alone, the model's action
        (:meth:`_model_action`) stands for the instruction, as at a junction."""
        want = self._wanted_at_stop()
        if want in ("left", "right"):
            self._start_peek(Peek(other=other_side(side), seen=side, want=want), odom_theta)
            return
        self.events.append({"s_m": round(self._s, 3), "junction": "corner", "action": side,
                            **info})
        self._start_turn(side, odom_theta)

    def _peek_at_centre(self, odom_theta: float) -> None:
        """At a junction's centre: turn to the instructed side (for a "forward", to the
        one side seen) and look there before the instruction counts (:meth:`_peek_end`)."""
        side = self._pending if self._pending != "forward" else self._approach_sides[0]
        later, later_side = math.nan, ""  # an opening begun since the junction was
        j = self._junction  # decided (see _peek_end)
        if j is not None and not j.decided and j.sides and not self._relooking:
            later_side, (later, _) = min(j.sides.items(), key=lambda kv: kv[1][0])
        self._junction = None
        self._relooking = False
        self._start_peek(Peek(other=side, at_centre=True, want=self._pending,
                              later_onset=later, later_side=later_side), odom_theta)

    def _start_peek(self, peek: Peek, odom_theta: float) -> None:
        """Turn 90 degrees to ``peek.other`` from the corridor's axis, then stand and look
        (state ``peek``); later turns of this peek are measured from the same axis."""
        self._peek = peek
        self._start_turn(peek.other, odom_theta)
        self._turn_base = self._turn_target - (math.pi / 2 if peek.other == "left"
                                               else -math.pi / 2)
        self._pending = "peek"

    def _peek_end(self, odom_theta: float) -> None:
        """After a peek turn and ``peek_frames`` standing frames: carry out what the look
        found (:func:`lowres_nav.network.peeks.verdict`).

        At a junction's centre a wall on the instructed side means the one side seen
        was not confirmed. A junction with a branch on the seen side only cannot be the
        one a turn the other way was meant for, so the opening was false (a door's edge
        seen off-centre: wards) or the centre was placed short of a T reached from its
        stem. Either way back to the axis and on, no instruction used (the next opening,
        or the corridor's end, decides). Taking "forward" there had used up the
        instruction of the junction after a door."""
        pk, self._peek = self._peek, None
        ahead = pk.median_ahead()
        # a "forward" looked at from a one-sided junction's centre needs more floor: a
        # door's recess or a corner's branch seen short of its centre read 4.1 rows there
        # (hotel-1 s0, main 05defbe: two such looks each used a "forward", the route
        # ended two junctions early), the 62 branches looked at in the lead's eighth
        # benches 4.9-5.8
        forward_look = pk.at_centre and pk.want == "forward"
        cfg = self.cfg
        # the best half counts where a missed corridor costs the route: a turn's look at
        # a centre, the seen side of a stop (a corner, or the T's check), and with a T's
        # check to follow (peek_t_both) the stop's first look too (a wrong corridor there
        # is a corner's other side: the check finds the seen side's wall or branch)
        both = cfg.peek_t_both and pk.want in ("left", "right")
        half = cfg.peek_half and not forward_look and (
            pk.at_centre or pk.stage in ("seen", "both") or both)
        found = verdict(pk, cfg.peek_forward_rows if forward_look else cfg.peek_open_rows,
                        half=half, both=both)
        info = {"peek": pk.looked, "peek_floor_ahead": round(ahead, 2)}
        if self._model_look_askew(pk, ahead, found, odom_theta, info):
            return
        if pk.at_centre and pk.want == "forward":
            # a "forward" at a one-sided junction: a corridor on the seen side is the
            # junction (the "forward" is used); a wall is a door's recess (nothing used).
            # Back to the axis either way (:meth:`_finish_turn_now`)
            if found == BRANCH:
                self._take("forward", "peeked")
                self.events[-1].update(info)
            elif pk.stage == "other" and self.cfg.peek_forward_other:
                # a wall on the seen side: the branch may be on the other one (a rise
                # read on the wrong side; 5 of the 9 real T junctions such a look turned
                # down in the lead's tenth-session runs): look there too, from the
                # same axis, before the junction is dropped
                self.events.append({"s_m": round(self._s, 3), "note": "nothing on the "
                                    "seen side: looking at the other", **info})
                pk.stage, pk.seen, pk.ahead, pk.halves = "seen", other_side(pk.other), [], []
                self._peek = pk
                self._start_turn(pk.seen, odom_theta)
                self._pending = "peek"
                return
            else:
                self.events.append({"s_m": round(self._s, 3), "note": "nothing on "
                                    + ("the seen side" if pk.stage == "other" else
                                       "either side") + ": not a junction", **info})
            self._start_turn("ahead", odom_theta)
            self._turn_base, self._same_corridor = math.nan, True
            return
        if found == BRANCH:  # a corridor on the instructed side: the instruction
            self._take(pk.other, "peeked")
            self.events[-1].update(info)
            self._turn_base, self._pending = math.nan, pk.other
            self._finish_turn_now()
            return
        if found == NO_BRANCH:
            self.events.append({"s_m": round(self._s, 3), "note": "nothing on the "
                                "instructed side: not a junction", **info})
            centre = pk.later_onset + cfg.lookahead_m + cfg.short_shift_m
            if cfg.peek_later and centre > self._s + cfg.pass_m / 2:
                # an opening had begun before the look (after the junction was decided):
                # the junction may be just ahead, its opening not closed yet, and the
                # baselines learnt after the look would take its rows as the corridor's
                # (archive-1 s3, eleventh session: a door's recess decided 2 m short of
                # an X whose right arm was rising; the look found the wall, the X went
                # uncounted). One more look at the later opening's centre, placed as a
                # short one's (its end not seen)
                self._relook = (pk.want, pk.later_side, centre)
                self.events[-1]["looking again at_m"] = round(centre, 3)
            self._start_turn("ahead", odom_theta)
            self._turn_base = math.nan
            return
        if found == LOOK_BOTH:  # floor on the side not seen: the seen side too?
            self.events.append({"s_m": round(self._s, 3), "note": "floor on the side not "
                                "seen: looking at the seen side", **info})
            pk.stage, pk.ahead, pk.halves = "both", [], []
            self._peek = pk
            self._start_turn(pk.seen, odom_theta)
            self._pending = "peek"
            return
        if found == OTHER_CORNER:  # a wall on the seen side: a corner the other way
            self.events.append({"s_m": round(self._s, 3), "junction": "corner",
                                "action": pk.other, **info})
            self._start_turn(pk.other, odom_theta)
            self._turn_base = math.nan
            return
        if found == STEM_T and pk.want == "forward" and self.instructions:
            # a blind stop with "forward" next (see _at_end): the first side looked at
            # has a corridor: a corner (forward is impossible at a T's stem)
            found = CORNER
        if found == STEM_T:  # the instruction (or the model's action) decides which way
            want = pk.want
            self._last_sides = ("left", "right")
            self._take(want, "end")
            self.events[-1].update(info)
            if want == pk.looked:  # already facing it
                self._turn_base, self._pending = math.nan, want
                self._finish_turn_now()
                return
            self._start_turn(want, odom_theta)
        elif found == LOOK_SEEN:
            self.events.append({"s_m": round(self._s, 3), "note": "nothing on the side not "
                                "seen", **info})
            pk.first_half = pk.median_half()
            pk.stage, pk.ahead, pk.halves = "seen", [], []
            self._peek = pk
            self._start_turn(pk.seen, odom_theta)
            self._pending = "peek"
            return
        elif found == CORNER:
            self.events.append({"s_m": round(self._s, 3), "junction": "corner",
                                "action": pk.looked, **info})
            self._turn_base, self._pending = math.nan, pk.looked
            self._finish_turn_now()
            return
        elif cfg.peek_half and pk.first_half > cfg.peek_open_rows:
            # walls both ways by the means, but the first side's best half saw a
            # corridor: a corner's branch looked into from off its centre line, not a
            # dead end (archive-2 s4, eleventh session: "forward" next, the corner J1's
            # branch read 3.88 rows, five columns of floor; turned back from, the run
            # collided later). Where a false corridor costs an instruction the first
            # look's half already counted (see half above); here it costs a turn toward
            # a wall instead of a turn back, so only as the last resort
            self.events.append({"s_m": round(self._s, 3), "junction": "corner",
                                "action": pk.other, "note": "the first side's best half",
                                "first_half": round(pk.first_half, 2), **info})
            self._start_turn(pk.other, odom_theta)
        else:  # DEAD_END: the opening seen was false
            self.events.append({"s_m": round(self._s, 3), "junction": "dead end",
                                "action": "back", **info})
            self._start_turn("back", odom_theta)
        self._turn_base = math.nan

    def _guard_at_branch(self, side: str) -> bool:
        """The wall guard fired on ``side``: is that wall the far corner of the branch the
        next instruction turns into? True (and the turn is made at once: the junction
        under way decided, its centre moved to here) when ``side`` is the next
        instruction's, and the approach to that turn is under way or, undecided, the
        junction under way has an opening on ``side`` that has closed, and its centre
        (or the approach's) is within ``guard_centre_m`` ahead or behind. hotel-2 s4
        (main 30d5662) came into its last X 0.25 rad off its axis toward the instructed
        left, whose opening had closed 0.6 m before (the right one still open: the X
        undecided); the guard turned 0.44 rad away, the right side then read open for
        3 m more and the X was never decided: its "left" was driven past."""
        cfg = self.cfg
        if not cfg.guard_branch_turn or not self.instructions or self._next() != side or \
                self._done_at == self._done_at:
            return False
        j = self._junction
        if self.state == "approach" and self._pending == side:
            centre = self._target_s
        elif self.state == "follow" and j is not None and not j.decided and \
                side in j.sides and j.sides[side][1] is not None:
            on, off = j.sides[side]
            centre = 0.5 * (on + off) + cfg.lookahead_m
        else:
            return False
        if not abs(self._s - centre) <= cfg.guard_centre_m:
            return False
        if self.state == "follow":
            self._decide(j)
            if self.state != "approach" or self._pending != side:
                return False
        self._target_s = min(self._target_s, self._s)
        self.events.append({"s_m": round(self._s, 3), "note": "wall guard on the instructed "
                            "side at its junction: turning there", "side": side,
                            "centre_m": round(centre, 3)})
        return True

    def _start_guard(self, side: str, odom_theta: float) -> None:
        """The wall guard fired (a wall close on ``side`` and ahead, see
        :class:`~lowres_nav.network.guard.WallGuard`): stand and turn away from it. The
        walls' sightings (and a turn's prior) are dropped and the axis is not held
        through the junction under way: whatever steered the robot there (a walls'
        axis learnt off, the hold along it) is not trusted."""
        self.events.append({"s_m": round(self._s, 3), "note": "wall guard: a wall close "
                            "beside and ahead", "side": side, "state": self.state})
        self._guard_turn = {"side": side, "from": odom_theta, "back_to": self.state}
        self.state = "guard"
        self._hold_off_until = self._s + self.cfg.hold_max_m
        self._wall_axis.clear()
        self._wall_rival.clear()
        self._wall_recent.clear()
        self._wall_fresh.clear()
        self._fresh_axis = math.nan
        self._prior_axis = self._prior_s = math.nan

    def _guard_step(self, img: np.ndarray, odom_theta: float) -> tuple[float, float, str]:
        """One frame of the guard's turn: (v, omega, mode). Away from the wall until
        fewer than ``guard_clear_cols`` columns from its edge show no floor and the floor
        ahead is above ``blocked_rows``: then the state it interrupted drives on (the
        navigator resumed). Turned ``guard_turn_max_rad`` without that: a wall all round
        that side, a corridor's end (:meth:`_at_end`, as after a creep)."""
        cfg, g = self.cfg, self._guard_turn
        left, right, _, _ = wall_sides(img)
        cols = left if g["side"] == "left" else right
        ahead = floor_ahead(img, far_rows=cfg.peek_far_rows)
        if cols < cfg.guard_clear_cols and ahead > cfg.blocked_rows:
            self._guard_turn = None
            self._guard.clear()
            self.state = g["back_to"]
            self.events.append({"s_m": round(self._s, 3), "note": "wall guard: clear",
                                "rad": round(math.remainder(odom_theta - g["from"],
                                                            2 * math.pi), 3)})
            self.nav.resume(img)
            return 0.0, 0.0, TURNING
        if turned(g["from"], odom_theta) >= cfg.guard_turn_max_rad:
            self._guard_turn = None
            self._guard.clear()
            self.state = "follow"
            self.events.append({"s_m": round(self._s, 3), "note": "wall guard: no way on "
                                "that side, a corridor end"})
            self._at_end(odom_theta, crept=True)
            return 0.0, 0.0, TURNING
        w = -cfg.guard_omega if g["side"] == "left" else cfg.guard_omega
        return 0.0, w, TURNING
