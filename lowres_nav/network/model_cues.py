"""The route follower driven by a route model alone (no instruction list).

:class:`ModelCues` is a mixin of :class:`~lowres_nav.network.follower.RouteFollower`: the
model's answer at a junction (its taught action at this place, or the majority of its
recent frames), its turn as a junction cue where the opening percept saw nothing, the
re-anchoring of its place along the taught route after each turn, and a look into a
branch seen half in view. Distances in metres of wheel-odometry path.
"""

from __future__ import annotations

import math
from typing import Any

from ..navigator import TURNING, FrameRecord
from .peeks import NO_BRANCH, Peek
from .percepts import floor_ahead


class ModelCues:
    """The route model's part of the follower (a mixin of ``RouteFollower``)."""

    def _model_action(self, recall: bool = False) -> str:
        """No instruction list: what the route model says the teach run did at this
        place (its ``junction_action``), else the majority action of its last frames.
        ``recall`` (at a detected junction's centre): a ``forward`` there gives way to a
        turn the model said with confidence within ``cue_memory_m`` before."""
        action = self._model_answer(recall)
        self._cue_asked(action)
        return action

    def _model_answer(self, recall: bool) -> str:
        if hasattr(self.model, "junction_action"):
            action = self.model.junction_action()
            seen = self._cue_seen
            if recall and action == "forward" and seen is not None and \
                    self._s - seen[1] <= self.cfg.cue_memory_m:
                # the model was sure of a turn on the approach, and the centre's match is
                # past it: the odometry's place is off after a detour (wards-1: a dead end
                # and back added 1.2 m of path; the centre's match was then the teach
                # run's "forward" after the turn)
                self.events.append({"s_m": round(self._s, 3), "note": "model: the turn "
                                    "it was sure of on the approach", "side": seen[0]})
                return seen[0]
            return action
        votes = [a for a in self._votes if a != "forward"]
        if len(votes) >= max(3, len(self._votes) // 4):
            return max(("left", "right"), key=votes.count)
        return "forward"

    def _cue_asked(self, action: str) -> None:
        """The model was asked and answered ``action``: no cue for ``cue_quiet_m``, and
        when it answered a turn, the taught turn near here is spent. A ``forward`` does
        not spend it: the junction asked was not the taught turn's (campus-4 seed 2,
        main f43a0a0: a false opening 2.4 m before the taught X answered ``forward``, the
        X's own openings were never seen, and the X's taught turn, spent there, gave no
        cue: the turn was missed and the route lost)."""
        self._cue = None
        self._cue_quiet_until = self._s + self.cfg.cue_quiet_m
        place = getattr(self.model, "turn_place", lambda: None)()
        if place is not None and action != "forward":
            self._cue_used.append(place[1])

    def _model_anchor(self) -> None:
        """Driving by a route model alone: after each turn the follower took into a
        side (a junction's branch, a corner), the model's place along the route is
        re-anchored to where the teach run took that turn
        (:meth:`lowres_nav.network.classifier.RouteModel.anchor_turn`): its odometry
        path otherwise carries every metre driven more or less than the teach run
        (select7's branch: library-2 seed 1 turned at its first X 1 m further on and
        reached the corner after the T 2.1 m ahead of the teach run's path; the cue
        looked 2 m short, the corner's match was past the taught turn: ``forward``,
        lost). A turn back (a dead end), a look, a ``forward`` do not anchor."""
        n = self._anchor_events
        if n == len(self.events):
            return
        self._anchor_events = len(self.events)
        if self.instructions or not hasattr(self.model, "anchor_turn"):
            return
        for e in self.events[n:]:
            if e.get("junction") is None or e.get("action") not in ("left", "right"):
                continue
            moved = self.model.anchor_turn(e["action"])
            if moved is not None:
                e["model_place_m"] = [round(moved[0], 3), round(moved[1], 3)]

    def _cue_side(self) -> str | None:
        """``left`` / ``right`` when at least ``cue_votes`` of the model's last
        ``cue_frames`` frames said that turn at ``cue_confidence`` or more, else None."""
        if len(self._cue_votes) < self.cfg.cue_frames:
            return None
        for side in ("left", "right"):
            n = sum(1 for a, c in self._cue_votes if a == side and c >= self.cfg.cue_confidence)
            if n >= self.cfg.cue_votes:
                return side
        return None

    def _model_cue(self, rec: FrameRecord, odom_theta: float) -> None:
        """Driving by a route model alone, with no opening seen: the model's turn is a
        junction cue. The side-opening percept misses some branches (the far side of an
        X off-centre, a T's branch seen across a wide bar: clinic-2's first X and
        wards-2's T, round 5), and the model was then never asked. When the model says
        one turn with confidence (:meth:`_cue_side`) the follower drives on to the
        taught turn's place along the odometry (:meth:`RouteModel.turn_place`; at once if
        already past it) and there looks to that side as at a one-sided junction's
        centre (:meth:`_peek_at_centre`): a corridor is turned into, a wall sends it back
        to the axis and on, to look once more ``cue_retry_m`` further (the teach run may
        have turned short of the branch's centre: wards-2's T, its look 1 m short found
        floor at the opening's edge, a repeat's there did not). Nothing is turned into
        without a look, and there is no look with a wall close ahead (``floor_ahead`` at
        or below ``blocked_rows``): a turn taught there was at a corridor's end, which
        the navigator's stop decides. A detected
        junction, a corridor end (the navigator's stop), the route's end or any turn
        cancels the cue: those decide as before."""
        cfg = self.cfg
        if self.instructions or not hasattr(self.model, "turn_place"):
            return
        if self.state == "turn" or rec.mode == TURNING:
            self._cue_seen = None  # a new corridor
        elif self.state in ("follow", "approach") and rec.mode in ("centering", "homing"):
            side = self._cue_side()
            if side is not None:
                self._cue_seen = (side, self._s)
        look = self._cue_look
        if look is not None and self.state == "follow":  # the look is over
            self._cue_look = None
            if len(self.taken) == look["taken"] and look["tries"] < 2 and \
                    self._done_at != self._done_at:
                # no corridor there: the teach run may have turned short of the branch's
                # centre (its own look found floor at the opening's edge), so look once
                # more a little further on
                self._cue = {**look["cue"], "target_s": self._s + cfg.cue_retry_m,
                             "tries": look["tries"]}
        if self.state != "follow" or rec.mode == TURNING or self._done_at == self._done_at:
            self._cue = None  # a turn, a stop (a corridor end decides) or the route's end
            self._cue_quiet_until = self._s + cfg.cue_quiet_m
            return
        if self._junction is not None:  # an opening was seen: the junction decides
            self._cue = None
            return
        if rec.mode not in ("centering", "homing"):  # not driving on this frame
            return
        if self._cue is None:
            side = self._cue_side() if self._s >= self._cue_quiet_until else None
            place = self.model.turn_place() if side is not None else None
            if place is None or place[0] != side or \
                    any(abs(place[1] - u) < cfg.cue_same_m for u in self._cue_used):
                return
            self._cue = {"side": side, "place_m": place[1],
                         "target_s": self._s + place[1] - self.model.odometry_m, "tries": 0}
            self.events.append({"s_m": round(self._s, 3), "note": "model cue",
                                "side": side, "at_s_m": round(self._cue["target_s"], 3)})
        if self._s >= self._cue["target_s"]:
            cue, side = self._cue, self._cue["side"]
            self._cue_used.append(cue["place_m"])
            self._cue = None
            ahead = floor_ahead(self.nav.last_image)
            if not ahead > cfg.blocked_rows:
                # a wall close ahead: the taught turn was at a corridor's end (a dead end
                # the teach run turned back from, a T's stem): the navigator's stop there
                # decides (_at_end: creep, look, the model asked), not a look from here
                # (wards-1 seed 2, round 7: a look 0.6 m short of a dead end's wall, then
                # the navigator's own wall stop and turning search; lost for good)
                self.events.append({"s_m": round(self._s, 3), "note": "model cue: a wall "
                                    "ahead, the corridor's end decides", "side": side,
                                    "floor_ahead": round(ahead, 2)})
                self._cue_quiet_until = self._s + cfg.cue_quiet_m
                return
            self._cue_look = {"cue": cue, "tries": cue["tries"] + 1, "taken": len(self.taken)}
            self._cue_quiet_until = self._s + cfg.cue_quiet_m
            self._last_sides = ()
            self._pending = side
            self._peek_at_centre(odom_theta)

    def _model_look_askew(self, pk: Peek, ahead: float, found: str, odom_theta: float,
                          info: dict[str, Any]) -> bool:
        """Driving by a route model alone, a look at a junction's centre for the model's
        turn (a cue look, or the model's answer at a one-sided junction) that found the
        branch only half in view: floor ahead above ``blocked_rows`` (no wall close ahead)
        but not above ``peek_open_rows``. The look is turned 90 degrees from the corridor's
        axis as the odometry's recent headings give it; a robot still crossing toward the
        centre line after its offset start (0.3 m, 5 degrees) had that axis 0.15 rad off,
        so it looked from beside the X's centre at the branch's near wall and read 2.9-3.0
        rows where the branch was (campus-4 seed 1 at its first X, library-2 seed 1 at its
        first X, main f43a0a0: the taught turn missed, lost for good); a side corridor seen
        straight reads 4.4-6, a wall at a centre look 1.7 or less. The model's turn is
        taken there, re-aimed by ``ASKEW_RAD`` toward the side whose outer columns see
        more floor (the branch goes on that way; the robot, past or beside the centre,
        faced the branch's near wall), then the lights of the new corridor re-align it
        (state ``align``, as after a turn) before driving. Taken without the re-aim,
        both runs hit the branch's near wall 1.3-1.5 m in (the navigator holds its
        course while it sees no walls). True when it took the turn."""
        if self.instructions or self.model is None or not pk.at_centre or \
                found != NO_BRANCH or pk.want not in ("left", "right") or \
                pk.other != pk.want or not ahead > self.cfg.blocked_rows:
            return False
        self._take(pk.other, "peeked")
        left, right = self._floor_sides(self.nav.last_image)
        aim = 0.0 if left == right else (self.ASKEW_RAD if left > right else -self.ASKEW_RAD)
        self.events[-1].update(info, note="model's turn: the branch half in view",
                               reaim_rad=aim)
        self._cue_look = None
        self._turn_base, self._pending, self._aligned = math.nan, pk.other, False
        self.state, self._turn_target, self._turn_far = "turn", odom_theta + aim, False
        self._turn_dir = 1.0 if aim >= 0 else -1.0
        return True

    #: rad: the re-aim of a turn into a branch seen half in view (:meth:`_model_look_askew`)
    ASKEW_RAD = 0.2
