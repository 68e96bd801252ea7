"""The route follower: takes the instructed branch at each junction of a path network.

This module is the follower's decisions and state machine; opening detection and the
grouping of openings into junctions are in :mod:`lowres_nav.network.junctions`, the
look into a side before a one-sided junction counts in :mod:`lowres_nav.network.peeks`,
the axis it holds and turns from in :mod:`lowres_nav.network.heading`, what it does where
the robot stands (corridor ends, looks, the wall guard's turn) in
:mod:`lowres_nav.network.stops`, the driving by a route model alone in
:mod:`lowres_nav.network.model_cues`.

It sits beside the reactive :class:`~lowres_nav.navigator.Navigator`, not inside it:
every frame the navigator steps as usual (it keeps the robot centred and finds the
ends of corridors), and the follower

* watches the side-opening percept of the navigator's 24x32 working image (rows of
  floor at the bottom of the outer columns: by default the learned floor-wall boundary
  of :func:`lowres_nav.network.floor_model.learned_floor_rows`, ``side_percept``; else
  the strongest log-grey drop of :func:`lowres_nav.network.percepts.floor_rows`),
  compensated for the heading off the corridor's axis (``k_heading_rows``): an
  opening on a side is a rise of the floor-wall boundary by ``rise_min``..``rise_max``
  rows over that side's lagged running baseline, on ``confirm`` of the last 12 frames
  (none NaN); a rise that lasts longer than ``max_open_m`` is the robot moving across
  its corridor, not an opening;
* groups the openings of both sides that start within ``group_m`` metres into one
  junction and, when they have closed, places the junction's centre
  ``lookahead_m`` beyond the middle of each opening (the outer columns meet a wall
  1 m to the side about 2 m ahead), in wheel-odometry path length;
* through a junction holds the corridor's axis (odometry) instead of letting the
  centring follow the crossing corridor's lights;
* at the junction takes the next instruction: ``forward`` lets the navigator drive
  on; ``left`` / ``right`` (when that side opened) drives to the centre, turns 90
  degrees in place from the corridor's axis on the wheel odometry and hands the
  robot back to the navigator (:meth:`Navigator.resume`); a one-sided opening with
  a wall close ahead at its centre (:func:`~lowres_nav.network.percepts.floor_ahead`)
  is a corner: turned into, no instruction used;
* when the navigator stops at the end of a corridor (mode ``end_of_corridor``,
  standing): it creeps on toward the end wall (``creep_*``: about the crossing
  corridor's centre-line), then: openings on both sides seen within the last
  ``end_memory_m`` metres
  are a T reached from its stem (the next instruction, ``left`` or ``right``); one
  side is a corner (turn that way, no instruction used); none is a dead end: turn
  back into the corridor it came from (180 degrees), never into the richest view;
* after the last instruction, drives ``end_m`` metres on and stops (``done``).

The instructions are a list of ``forward`` / ``left`` / ``right``; ``taken`` lists
what the follower did at each junction it counted. Ground truth scoring (which
branch the robot really took at each junction square) is in
:mod:`lowres_nav.network.score`.
"""

from __future__ import annotations

import math
import operator
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..errors import UsageError
from ..modes import WALL_STOP
from ..navigator import END_OF_CORRIDOR, MODES, TURNING, FrameRecord, Navigator
from .floor_model import learned_floor_rows
from .guard import WallGuard
from .heading import HeadingRules, align_reading  # noqa: F401  (align_reading: re-exported)
from .junctions import Junction, OpeningDetector
from .model_cues import ModelCues
from .peeks import Peek
from .percepts import floor_ahead, floor_rows
from .stops import StopRules

ACTIONS = ("left", "forward", "right")
#: follower states (frames.csv column ``route_state``)
STATES = ("follow", "approach", "creep", "turn", "peek", "align", "guard", "done")


def parse_route(text: str | list[str]) -> list[str]:
    """``"L,F,R"`` or ``"left,forward,right"`` (or a list) -> ``["left", "forward", "right"]``."""
    items = text.split(",") if isinstance(text, str) else list(text)
    words = {"l": "left", "left": "left", "f": "forward", "forward": "forward",
             "r": "right", "right": "right"}
    out = []
    for raw in items:
        key = str(raw).strip().lower()
        if not key:
            continue
        if key not in words:
            raise UsageError(f"--route: unknown instruction {raw!r}; use L, F, R (or left, "
                             "forward, right), comma-separated, e.g. --route L,F,R")
        out.append(words[key])
    if not out:
        raise UsageError("--route needs at least one instruction, e.g. --route L,F,R")
    return out


@dataclass(frozen=True)
class FollowerConfig:
    """The route follower's settings (distances in metres of wheel-odometry path)."""

    strip: int = 5  # px: outer columns searched for the floor-wall boundary
    side_percept: str = "learned"  # the boundary: "learned" (floor_model, trained on the
    #                                simulator's geometry) or "step" (floor_rows' strongest
    #                                drop of log grey, the rules' first percept)
    side_bare_columns: bool = False  # learned: a column whose wall reaches the bottom row
    #                                   counts as 0 rows (False: left out, as the drop does;
    #                                   True won 6 and lost 7 of 92 bench runs: off)
    rise_min: float = 1.0  # rows above the baseline that make an opening
    rise_max: float = 4.0  # rows: above this it is a dark door or object, not an opening
    rise_min_wide: float = 0.7  # ... in a wide corridor (the side's baseline wide_rows or
    wide_rows: float = 3.2  # more) this rise makes an opening when the side reads
    #                         reopen_rows or more (a far wall; 0: off; see
    #                         OpeningDetector._needed)
    rise_release: float = 0.5  # rows: an open side closes below this rise ...
    max_open_m: float = 3.5  # open longer than this (a 2 m opening: ~1.4 m, a 1.8 m one off
    #                          a 2.4 m hall: ~2.5 m): not an opening
    min_open_m: float = 0.35  # ... or shorter than this: not an opening either
    reopen_rows: float = 4.0  # a rise at the end of a stretch open too long opens the side
    #                           again from where it began if it has reached this many rows
    #                           (a side corridor's far wall: 4-5 rows; a side wall after a
    #                           re-centring: ~3), else as any rise does, from the drop on
    hump_fall: bool = True  # a stretch open too long with a side corridor's far wall in
    #                         it (reopen_rows or more, min_open_m..max_open_m, the rows
    #                         falling past it) counts that part as an opening (_hump)
    fall_hold_m: float = 2.0  # a side reading NaN (a door passing it) keeps its last rise
    #                           (a fall: the robot moved across) for this far of travel
    confirm: int = 10  # frames (of the last confirm + 2) that must show the rise, no NaN
    release: int = 4  # consecutive frames without it that close an opening
    baseline_frames: int = 150  # running median of this many closed frames per side ...
    baseline_lag: int = 40  # ... leaving out the newest this many
    baseline_min: int = 20  # samples needed before an opening can be detected
    lookahead_m: float = 2.0  # junction centre beyond the middle of an opening
    group_m: float = 1.0  # an opening starting this soon after the others closed joins
    #                       them; a junction is decided this far after its last one closed
    pass_m: float = 1.0  # "forward" is taken this far past the junction's centre
    end_memory_m: float = 3.0  # at a corridor end: openings this far back count
    early_m: float = 1.0  # a corridor's first this far of rows: its sides' early level ...
    early_check_m: float = 3.0  # ... and a fall below it by here: a side open from the start
    short_look: bool = True  # a short opening on the side of the next turn, alone: looked
    #                          into from its centre, not dropped (see _short_kept) ...
    short_forward_rows: float = 4.5  # ... and with "forward" next, one that read this many
    #                                  rows or more (a far wall through a branch)
    short_shift_m: float = 0.4  # a short opening's centre is placed this much further on
    supersede_look: bool = True  # approaching a one-sided centre to look there, a new
    #                              opening more than group_m / 2 after it (before the centre
    #                              is reached) replaces it: the earlier rise was a near
    #                              object (a lit box, a door's edge), the later the branch
    #                              (see _open_junction)
    centre_ahead_frames: int = 5  # at a centre, the floor ahead is the median of the last
    #                               this many approach frames' (1: that frame's alone)
    centre_weak_step: float = 0.10  # ... each frame's counting a column stepping this
    centre_weak_rows: float = 4.0  # much (log grey, under the usual 0.2) this many rows
    #                                up or more as floor: a far wall's foot on a light
    #                                floor (0: off; see percepts.floor_ahead, weak_step).
    #                                0.14 left count13-xhall's T J1 (a hall going on 15 m,
    #                                its far foot stepping 0.11-0.15) read as a corner
    recount_m: float = 1.0  # a stop this soon after an instruction was used (no opening
    #                         since) is in that junction: not counted again
    quiet_m: float = 1.0  # after a turn: no openings counted for this far
    start_quiet_m: float = 1.0  # ... and after the start (the navigator re-centres first)
    start_learn_m: float = 0.3  # the baselines learn from here on (learning and counting
    #                             from 2.0 m missed library's X 4.5 m from the start)
    open_rows: float = 4.5  # floor rows ahead above this at a corridor end: no wall there
    blocked_rows: float = 2.5  # floor rows ahead at or below this (or none): a wall < ~1.7 m ahead
    corner_light_pixels: int = 5  # at a one-sided junction's centre, this many bright
    #                               ceiling pixels in view or more: no corner (the corridor
    #                               goes on), however short the floor ahead reads
    k_heading_rows: float = 7.0  # floor rows per rad of heading off the corridor axis
    turn_omega: float = 0.7  # rad/s in the follower's own turns
    turn_tol_rad: float = 0.02  # stop turning this close to the target heading
    end_m: float = 2.5  # after the last instruction: drive this far on (or to a wall), stop
    #                     (4.0 until follow8: clinic-2 s1 hit a wall 1.7 m past its last
    #                     junction; 2.5 m leaves the robot ~1.5 m clear of it)
    end_turn_m: float = 0.5  # ... and this much more after a turn (see _end_after)
    axis_frames: int = 60  # driving frames whose median heading is the corridor's axis
    hold_axis_frames: int = 60  # ... and whose median the hold and the turns steer by
    #                             without the walls' axis (240, ~3 m, out-votes the
    #                             centring's swings, ~1 m; opt-in with the horizon check)
    k_hold: float = 1.5  # rad/s per rad: holding the axis through a junction
    hold_omega: float = 0.4  # rad/s at most while holding it
    hold_max_m: float = 4.0  # ... and for at most this far (then the centring steers again)
    wall_axis_frames: int = 60  # driving frames' floor-wall sightings whose median axis ...
    wall_axis_min: int = 20  # ... (at least this many) the hold steers to instead (0: off;
    #                          12 with the horizon check on, which leaves fewer sightings:
    #                          archive-1 s0 kept too few on its first 7 m)
    wall_axis_max_rad: float = 0.3  # ... unless it is this far from the odometry's axis
    wall_cluster_rad: float = 0.05  # the walls' axis is the median of the largest cluster
    #                                 of sightings within +-this of each other (0: off, the
    #                                 ninth session's median of all of them; see
    #                                 HeadingRules._walls_axis) ...
    wall_cluster_min: int = 12  # ... of at least this many ...
    wall_agree_rad: float = 0.2  # ... within this of the odometry's axis; once there is
    wall_join_rad: float = 0.08  # one, a sighting farther than this from it is a rival's
    wall_row_tol_px: float = 0.0  # a sighting whose two lines meet more than this below
    #                               the horizon row is not used (a line on a door or an
    #                               opening's corner; archive: 0.1-0.3 rad off); 0: off (the
    #                               default: 0.6 won archive runs and lost older ones, see
    #                               docs/networks.md, ninth session)
    wall_row_above_px: float = 1.0  # ... or more than this above it (the walls' own lines
    #                                 met up to 1 px above it in archive's pale hall)
    fresh_frames: int = 30  # inside a junction: the last this many sightings on the
    #                         horizon (fresh_row_tol_px) ...
    fresh_min: int = 20  # ... of which at least this many within 2 x fresh_rad of each
    fresh_rad: float = 0.025  # other and within wall_join_rad of the walls' axis correct
    #                           it (the wheels' drift; see HeadingRules._learn_fresh; 0: off)
    fresh_row_tol_px: float = 0.4  # ... a fresh sighting's lines meet at most this below
    #                                the horizon (and wall_row_above_px above it)
    fresh_drift_rad_m: float = 0.03  # ... and within wall_join_rad + this per metre
    #                                  since the walls were last seen (the wheels' drift)
    turn_prior_m: float = 6.0  # after a turn measured from the walls' axis: for this far
    #                            the axis turned to is the new corridor's prior (0: off):
    turn_prior_rad: float = 0.12  # a walls' axis farther than this from it (plus ...
    turn_prior_drift_rad_m: float = 0.015  # ... this per metre since the turn, the
    #                                        wheels' drift) is not the walls', and the hold
    #                                        without one steers to the prior (see
    #                                        HeadingRules._turn_prior)
    turn_prior_doubt: bool = True  # a turn whose lights' alignment was refused (more than
    #                                align_walls_max_rad off the walls' turn: one of the
    #                                two is wrong) sets no prior (see _set_turn_prior)
    prior_own_turn: bool = True  # the navigator's own turn (its turning search at a wall)
    #                              ends a turn's prior: the robot faces another corridor
    #                              (False: the prior outlived it; see step)
    horizon_row: float = math.nan  # px from the top (NaN: the navigator's camera's, 12 deg up)
    peek_frames: int = 6  # standing frames looked at after a peek turn
    peek_open_rows: float = 4.0  # ... whose median floor rows ahead above this: a corridor
    peek_forward_rows: float = 4.5  # ... above this for a "forward" looked at from a
    #                                 one-sided junction's centre (see _peek_end)
    peek_far_rows: float = 6.0  # ... a column floor-dark below the middle row and brighter
    #                             above it, without a step, counts this many (the horizon)
    peek_face_step: float = 0.9  # ... a column stepping this much (log grey) under an upper
    peek_face_range: float = 0.1  # half within this is a lit face's lower edge: no floor
    peek_weak_step: float = 0.14  # ... a column stepping this much (log grey, under 0.2)
    #                               centre_weak_rows up or more: floor, a far wall's foot
    #                               on a light floor (0: off; percepts.floor_ahead). Looks
    #                               re-rendered from eleven worlds' squares: 2418 -> 2590 of
    #                               2664 into a branch read above 4.5 rows (archive 76,
    #                               school 18, library 6, annex 1, count13-xhall 71), 1026
    #                               of 1026 into a wall still 4 or less
    peek_half: bool = True  # a turn's look at a centre and a corner's seen side: the best
    #                         half of the columns above the threshold is a corridor too
    #                         (a look off a branch's centre line; see peeks.py)
    peek_t_both: bool = True  # at a stop with a turn next, floor on the side looked at
    #                           first: the other side is looked at too (a T needs both;
    #                           a wall there: a corner the first way, nothing used)
    peek_later: bool = True  # a turn's look at a centre finding nothing while a later
    #                          opening has begun: one more look at that opening's centre
    peek_forward: bool = True  # a one-sided junction is looked into before it uses a
    #                            "forward" (a door's recess had used one on wards-2)
    peek_forward_other: bool = True  # ... and, a wall on its seen side, on the other side
    stop_forward_m: float = 2.5  # after a "forward" used at a stop: the navigator's own
    #                              stops and turns are driven through (along the axis)
    #                              for this far while the floor ahead is above blocked_rows
    creep_v: float = 0.15  # m/s: at a corridor end, creep toward the end wall ...
    creep_rows: float = 0.5  # ... while floor rows ahead are above this (wall > ~1.15 m) ...
    creep_max_m: float = 2.0  # ... for at most this far, before deciding (T, corner, dead end;
    #                           0.8 m left library's robot 2.9 m short of a corner's far wall)
    creep_look: bool = True  # a creep ending with floor far ahead and a turn next: look at
    #                          the instructed side before driving on (it crept into an X)
    align_frames: int = 6  # after a turn: standing frames whose lights' heading is read ...
    align_seen: int = 5  # ... of which at least this many consecutive must see it ...
    align_spread_rad: float = 0.04  # ... and agree within this (max - min, rad) ...
    align_min_rad: float = 0.03  # ... their median off the axis by more than this is turned
    align_max_rad: float = 0.15  # ... out, unless more than this (0.35 until round 5: wrong
    #                              readings, a crossing corridor's light, turned school's
    #                              turns 0.19-0.29 rad further off)
    align_walls_max_rad: float = 0.08  # ... or this, when the turn was measured from the
    #                                    walls' axis (see _start_turn)
    # the last-resort wall guard (network/guard.py): driving on (follow, approach), a wall
    guard: bool = True  # close beside and ahead (see WallGuard; False: off) stops the
    #                     robot and turns it away in place (state "guard") until ...
    guard_cols: int = 11  # ... (trigger) this many columns from one edge show no floor
    guard_open_rows: float = 3.0  # ... while the other half's median floor is this many rows
    guard_frames: int = 3  # ... on this many frames in a row
    guard_clear_cols: int = 6  # ... until fewer columns from that edge show no floor and
    #                            the floor ahead is above blocked_rows (then: drive on, no
    #                            hold through the junction under way) ...
    guard_omega: float = 0.5  # rad/s, the guard's turn ...
    guard_turn_max_rad: float = 1.2  # ... or, turned this far without it, a corridor end
    guard_branch_turn: bool = True  # a wall on the next instruction's side where that side
    #                                 opened in the junction under way, its centre within
    guard_centre_m: float = 1.0  # this (m of path): no guard's turn, the turn is taken
    #                              there (StopRules._guard_at_branch; False: the guard's)
    # driving by a route model alone, no opening seen: the model's turn is a junction cue
    cue_frames: int = 12  # the model's last this many frames ...
    cue_votes: int = 10  # ... of which this many say the same turn ...
    cue_confidence: float = 0.6  # ... at this confidence or more: look that way at its place
    cue_quiet_m: float = 2.0  # no cue this far after the model was asked or a turn or stop
    cue_same_m: float = 1.5  # one cue per taught turn: not again within this of its place
    cue_retry_m: float = 0.8  # a look finding no corridor: one more look this much further
    cue_memory_m: float = 2.5  # asked at a junction, the model's "forward" gives way to a
    #                            turn it said with confidence within this much path before

    def centre_reading(self) -> dict:
        """:func:`~lowres_nav.network.percepts.floor_ahead`'s keyword arguments for an
        approach frame at a centre (the one-sided centre's corner test): a far wall's weak
        step counted unless ``centre_weak_step`` is 0."""
        if self.centre_weak_step <= 0.0:
            return {}
        return {"weak_step": self.centre_weak_step, "weak_rows": self.centre_weak_rows}

    def look_reading(self) -> dict:
        """:func:`~lowres_nav.network.percepts.floor_ahead`'s keyword arguments for a
        look's standing frame (state "peek"): the far-floor and lit-face rules, and a far
        wall's weak step unless ``peek_weak_step`` is 0."""
        look = {"far_rows": self.peek_far_rows, "face_step": self.peek_face_step,
                "face_range": self.peek_face_range}
        if self.peek_weak_step > 0.0:
            look.update(weak_step=self.peek_weak_step, weak_rows=self.centre_weak_rows)
        return look


#: FollowerConfig.side_percept's choices
SIDE_PERCEPTS = ("learned", "step")


@dataclass(frozen=True, slots=True)
class RouteRecord:
    """A navigator :class:`FrameRecord` plus the follower's columns (frames.csv)."""

    nav: FrameRecord
    route_state: str
    instruction: int  # index of the next instruction (len(instructions) when all used)
    floor_left: float  # rows, the side-opening percept
    floor_right: float
    opening_left: bool
    opening_right: bool
    action: str  # the route model's action ("" without a model)
    action_confidence: float  # 0-1 (NaN without a model)

    MODES = MODES

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return _NAV_FIELDS + _OWN_FIELDS

    def as_row(self) -> tuple:
        return self.nav.as_row() + _OWN_ROW(self)

    def __getattr__(self, name: str) -> Any:  # t, mode, v, omega, step_us, ... of the record
        return getattr(self.nav, name)


_NAV_FIELDS = FrameRecord.fields()
_OWN_FIELDS = tuple(f.name for f in fields(RouteRecord) if f.name != "nav")
_OWN_ROW = operator.attrgetter(*_OWN_FIELDS)


class RouteFollower(HeadingRules, StopRules, ModelCues):
    """``step(frame, t, odom)`` once per frame; ``odom`` is the wheel odometry pose
    (x, y, theta) of this frame. ``instructions`` may be empty (no list: the follower
    then only handles corridor ends: corners and dead ends, and needs ``model``).
    ``model`` (a :class:`lowres_nav.network.classifier.RouteModel`) predicts an action
    per frame; with no instructions, the branch at each junction is the model's majority
    action over its last 30 frames at the junction's centre (or where the corridor
    ends), and ``max_junctions`` (if given) ends the route after that many."""

    def __init__(self, navigator: Navigator, instructions: list[str],
                 config: FollowerConfig | None = None, model=None,
                 max_junctions: int | None = None, view_heading=None) -> None:
        self.nav = navigator
        #: frame -> the robot's heading off the corridor axis seen in the ceiling lights
        #: (rad, > 0 turned left; NaN: not seen), e.g. a partial of
        #: :func:`lowres_nav.vanishing.light_line_heading` with the camera's geometry;
        #: None: turns are on the wheel odometry alone
        self.view_heading = view_heading
        self._align: list[float] | None = None  # lights' headings read after a turn
        self._aligned = False  # the turn under way is the alignment itself
        self.instructions = list(instructions)
        self.cfg = config if config is not None else FollowerConfig()
        if self.cfg.side_percept not in SIDE_PERCEPTS:
            raise UsageError(f"side_percept must be one of {', '.join(SIDE_PERCEPTS)}, "
                             f"got {self.cfg.side_percept!r}")
        self.model = model
        #: without instructions: stop after this many junctions (None: never)
        self.max_junctions = max_junctions
        self.taken: list[str] = []
        self.events: list[dict[str, Any]] = []
        self.state = "follow"
        self._openings = OpeningDetector(self.cfg)
        self._junction: Junction | None = None
        self._last_junction_s = -math.inf
        self._last_sides: tuple[str, ...] = ()
        self._s = 0.0  # m, odometry path length
        self._prev_xy: tuple[float, float] | None = None
        self._prev_pose: tuple[float, float, float] | None = None
        self._quiet_until = self.cfg.start_quiet_m
        self._target_s = math.nan
        self._turn_dir = 0.0
        self._turn_target = 0.0
        self._pending = ""  # the action being carried out
        self._done_at = math.nan
        self._votes: deque = deque(maxlen=30)  # the model's recent actions (no instructions)
        self._anchor_events = 0  # events already looked at by _model_anchor
        self._axis: deque = deque(maxlen=self.cfg.axis_frames)  # odometry headings, driving
        self._axis_long: deque = deque(maxlen=max(1, self.cfg.hold_axis_frames))  # the same,
        #   longer
        self._wall_axis: deque = deque(maxlen=max(1, self.cfg.wall_axis_frames))  # rad, the
        #   walls' axis in odometry (heading minus the vanishing column's angle), driving
        self._wall_rival: deque = deque(maxlen=max(1, self.cfg.wall_axis_frames))  # the
        #   sightings that disagree with the walls' axis (see HeadingRules._learn_axes)
        self._wall_fresh: deque = deque(maxlen=max(1, self.cfg.fresh_frames))  # sightings
        #   inside a junction (see HeadingRules._learn_fresh) ...
        self._fresh_axis = math.nan  # ... and the walls' axis they agree on (NaN: none)
        self._wall_recent: deque = deque(maxlen=max(1, self.cfg.fresh_frames))  # the newest
        #   kept sightings on the horizon (see HeadingRules._newest_walls)
        self._walls_seen_s = 0.0  # path length of the last sighting joining the walls' axis
        self._hold_from = math.nan  # path length where the axis hold began (NaN: none)
        self._turn_base = math.nan  # the axis a turn is measured from (NaN: the corridor's)
        self._turn_on_walls = False  # the turn under way was measured from the walls' axis
        self._lights_refused = False  # ... and its lights' alignment was refused (_end_align)
        self._prior_axis = math.nan  # the axis the last such turn turned to (odometry) ...
        self._prior_s = math.nan  # ... and the path length where it ended
        self._last_take_s = math.nan  # path length of the last instruction used ...
        self._last_take_event = -1  # ... and its event's index
        self._recount_at_stop = False  # the stop under way came just after one
        self._peek: Peek | None = None  # a peek turn under way (see _corner)
        self._approach_peek = False  # approaching a junction to look at its unseen side
        self._approach_short = False  # ... whose one side was short (see _short_kept)
        self._approach_off = math.nan  # ... the path length where its openings closed
        self._approach_ahead: deque = deque(maxlen=max(1, self.cfg.centre_ahead_frames))
        self._creep_from = math.nan  # path length where a creep to an end wall began
        self._same_corridor = False  # the turn under way returns to the corridor's axis
        self._hold_until = -math.inf  # path length to hold the axis to (after such a look)
        self._drive_on_until = -math.inf  # ... and to drive on to after a stop's "forward"
        self._relook: tuple[str, str, float] | None = None  # (the instruction, the later
        #   opening's side, its centre) looked at next
        self._relooking = False  # approaching that look (no third one)
        self._guard = WallGuard(self.cfg.guard_cols, self.cfg.guard_open_rows,
                                self.cfg.guard_frames)
        self._guard_turn: dict[str, Any] | None = None  # the guard's turn under way
        self._hold_off_until = -math.inf  # no axis hold before this path length (a guard)
        # the model cue (see _model_cue): the model's recent (action, confidence), the
        # cue under way, the taught turn places already looked at or asked about
        self._cue_votes: deque = deque(maxlen=self.cfg.cue_frames)
        self._cue: dict[str, Any] | None = None
        self._cue_used: list[float] = []
        self._cue_quiet_until = self.cfg.start_quiet_m
        self._cue_look: dict[str, Any] | None = None  # the cue's look under way
        self._cue_seen: tuple[str, float] | None = None  # last confident turn, path (m)

    # ------------------------------------------------------------------ helpers
    @property
    def finished(self) -> bool:
        return self.state == "done"

    def _next(self) -> str | None:
        if self.instructions:
            k = len(self.taken)
            return self.instructions[k] if k < len(self.instructions) else None
        return None

    def _wanted_at_stop(self) -> str | None:
        """At a one-sided or blind stop: the next instruction, or without a list the
        route model's action (None: the route is finished, or neither is there)."""
        if self._done_at == self._done_at:
            return None
        if self.instructions:
            return self._next()
        return self._model_action() if self.model is not None else None

    def _take(self, action: str, kind: str) -> None:
        self._last_take_s, self._last_take_event = self._s, len(self.events)
        self.taken.append(action)
        self.events.append({"s_m": round(self._s, 3), "junction": kind, "action": action,
                            "sides": list(self._last_sides)})
        limit = len(self.instructions) if self.instructions else self.max_junctions
        if limit is not None and len(self.taken) >= limit:
            self._done_at = self._s + self._end_after(action, kind)

    def _end_after(self, action: str, kind: str) -> float:
        """m of path from the last instruction's use to the route's end. A turn is used at
        the junction's centre (a stop's: about the crossing corridor's centre line) and
        the new corridor leaves the square half a width on: ``end_m``. A "forward" passed
        is used ``pass_m`` past the centre, also ``end_m`` before the end. A "forward"
        counted at the centre (a look into the one side seen) or at a stop inside the
        junction still has the square's far half ahead, and the centre is placed from the
        openings, up to half a metre short: ``pass_m`` more, so every "forward" ends
        ``pass_m`` + ``end_m`` past the centre. With ``end_m`` alone such a route stopped
        0.55 m past the last square, short of the 1 m the scorer needs (the lead's eighth
        session). A turn is made where the follower placed the junction's centre (or
        where a creep to the end wall stopped), and the new corridor leaves the square
        half the crossing corridor's width on: up to 1.3 m (museum's gallery), not the
        1 m ``end_m`` assumes, and the place can be 0.3 m short. The lead's ninth-session
        routes that ended with a turn stopped 0.95-1.35 m past the last square (0.96 m
        failed a route whose branches were all right): ``end_turn_m`` more after a turn."""
        if action == "forward" and kind in ("peeked", "end"):
            return self.cfg.end_m + self.cfg.pass_m
        if action in ("left", "right"):
            return self.cfg.end_m + self.cfg.end_turn_m
        return self.cfg.end_m

    def _update_openings(self, img: np.ndarray, driving: bool,
                         theta: float) -> tuple[float, float]:
        """The side-opening percept of this frame (heading-compensated rows), fed to the
        opening detector; its events open, close and drop the junction's sides."""
        cfg = self.cfg
        if cfg.side_percept == "learned":
            rows = learned_floor_rows(img, strip=cfg.strip, bare=cfg.side_bare_columns)
        else:
            rows = floor_rows(img, cfg.strip)
        if len(self._axis) >= 10:
            # turned left by d rad, the left strip sees the wall nearer (fewer floor rows)
            # and the right one farther: measured 6-8 rows/rad on campus and wards
            d = math.remainder(theta - self._corridor_axis(), 2 * math.pi)
            rows = (rows[0] + cfg.k_heading_rows * d, rows[1] - cfg.k_heading_rows * d)
        counting = driving and self._s >= self._quiet_until
        learning = driving and self._s >= cfg.start_learn_m
        for ev in self._openings.update(rows, counting, learning, self._s, self._step_m):
            j = self._junction
            if ev.kind == "open":
                self._open_junction(ev.side, ev.at_s)
            elif ev.kind == "drop":
                if j is not None and not j.decided and ev.side in j.sides:
                    del j.sides[ev.side]
                    if not j.sides:
                        self._junction = None
            elif j is not None and ev.side in j.sides:  # close (reopened: from the first onset)
                j.sides[ev.side] = (j.sides[ev.side][0], ev.at_s)
                if ev.peak == ev.peak:
                    j.peaks[ev.side] = max(ev.peak, j.peaks.get(ev.side, -math.inf))
        return rows

    def _open_junction(self, side: str, onset: float) -> None:
        j = self._junction
        if self._supersedes(side, onset):
            if j is not None and j.decided and j.pass_s != j.pass_s:
                self._junction = j = None
        if j is not None and j.decided:  # a junction we are passing; this is a new one
            if onset - j.first_s > self.cfg.group_m:
                self._take_deferred()
                j = None
        if j is None or (j.closed() and onset - j.last_offset() > self.cfg.group_m):
            if j is not None and not j.decided:
                self._junction = j
                self._decide(j)
            j = self._junction = Junction(onset)
        # a side that closed and opens again within the junction: one opening, from
        # its first onset (a turn of the robot can interrupt the rise for a few frames)
        j.sides[side] = (j.sides[side][0] if side in j.sides else onset, None)

    def _supersedes(self, side: str, onset: float) -> bool:
        """Approaching a one-sided junction's centre to look there (``_approach_peek``),
        a new opening (``onset``, m of path) more than ``group_m`` / 2 after that
        junction's openings closed, before its centre is reached: the junction looked for
        is given up, no look, and the new opening starts one of its own
        (``supersede_look``). Two
        rises in the 2 m before one centre are a near object and the branch beyond it: in
        rise12's world a lit box by the wall 2.5 m before a T raised the left strip, the
        T's branch rose while the robot drove to the box's centre, the look there found
        the wall and the new baselines after it never saw the T (its rise was over);
        so museum-2 s4's stub T after a false rise (main bfd1b83) and archive-1 s3's X
        after a rise on its right. (An opening after the decision, made ``group_m`` after
        the last one closed, is backdated by ``confirm`` frames: its onset can fall 0.9 m
        after that close; rise-wide s0's T did, 0.94 m.) True when the approach was given
        up."""
        cfg = self.cfg
        if not cfg.supersede_look or self.state != "approach" or not self._approach_peek \
                or not onset - self._approach_off > 0.5 * cfg.group_m \
                or self._s >= self._target_s:
            return False
        self.events.append({"s_m": round(self._s, 3), "note": "a later opening before the "
                            "centre looked for: that one instead", "side": side,
                            "after_m": round(onset - self._approach_off, 2)})
        self.state, self._pending, self._approach_peek = "follow", "", False
        self._target_s = math.nan
        return True

    def _centre_ahead(self, img: np.ndarray) -> float:
        """Rows of floor ahead at a centre: the median of the last ``centre_ahead_frames``
        approach frames' :func:`floor_ahead` (this frame's included; fed by ``step``).
        One frame's read dips: annex-2 s1 (main bfd1b83) read 1.75 rows at the T at
        x = 14 among 2.9-4.5 on the frames around it, took it for a wall ahead of a corner
        and dropped the junction uncounted."""
        if not self._approach_ahead:
            self._approach_ahead.append(self._floor_at_centre(img))
        if all(v != v for v in self._approach_ahead):
            return math.nan
        # a frame with no floor step at all (NaN: a wall within ~1 m) counts as none
        return float(np.median([v if v == v else 0.0 for v in self._approach_ahead]))

    def _floor_at_centre(self, img: np.ndarray) -> float:
        """One approach frame's rows of floor ahead (:func:`floor_ahead`), a far wall's
        weak step counted (``centre_weak_step``, ``centre_weak_rows``): the corner test
        at a one-sided centre said "a wall" to a corridor going on 4-5 m to a corner
        when the far wall's foot stepped 0.18-0.2 in half the columns (annex-2 s0, main
        2f60b22: 2.5 rows at the T J5, dropped, the route's third "forward" went to the
        next T)."""
        return floor_ahead(img, **self.cfg.centre_reading())

    def _decide(self, j: Junction) -> None:
        """What to do at a junction whose openings have all closed."""
        self._approach_short = j.drop_short(self.cfg.min_open_m, keep=self._short_kept(j))
        if self._approach_short:
            self.events.append({"s_m": round(self._s, 3), "note": "short opening on the "
                                "instructed side: looked at" if self._next() != "forward" else
                                "short opening with forward next: looked at",
                                "side": next(iter(j.sides))})
        if not j.sides:  # nothing left: no junction
            if self._junction is j:
                self._junction = None
            return
        shift = self.cfg.short_shift_m if self._approach_short else 0.0
        j.decided = True
        self._approach_off = j.last_offset() if j.closed() else self._s
        self._approach_ahead.clear()
        self._last_junction_s = self._s
        self._last_sides = tuple(sorted(j.sides))
        if self._done_at == self._done_at:  # route finished: nothing more to take
            return
        want = self._next() if self.instructions else "model"
        if want is None:
            return
        if want == "model":  # the classifier decides at the centre, from its last frames
            self._approach_peek = False
            self.state, self._pending = "approach", "model"
            self._end_seen, self._approach_sides = False, tuple(j.sides)
            self._target_s = j.centre(self.cfg.lookahead_m)
            j.pass_s = self._target_s + self.cfg.pass_m
            return
        self._approach_peek = False
        if want == "forward" and len(j.sides) == 1 and self.cfg.peek_forward:
            # one side seen and "forward" next: a door's recess raises one side's rows as a
            # side corridor does (wards-2 seed 2 had used the X's "forward" at a door).
            # Look into the seen side from the centre first (_peek_end): a corridor there
            # uses the "forward", a wall uses nothing; then on along the axis
            self.state, self._pending = "approach", "forward"
            self._end_seen, self._approach_sides = False, tuple(j.sides)
            self._approach_peek = True
            self._target_s = j.centre(self.cfg.lookahead_m) + shift
            return
        if want in j.sides or (want in ("left", "right") and len(j.sides) == 1):
            # turn into that side at the centre; a turn to the side not seen (one seen:
            # the far side of an X is often missed off-centre) is looked at there first
            self.state, self._pending = "approach", want
            self._end_seen, self._approach_sides = False, tuple(j.sides)
            self._approach_peek = want not in j.sides
            self._target_s = j.centre(self.cfg.lookahead_m) + shift
            self._junction = None
        else:  # forward, unless the corridor ends here (a T's stem: the navigator stops)
            j.pass_s = j.centre(self.cfg.lookahead_m) + self.cfg.pass_m

    def _short_kept(self, j: Junction) -> str | None:
        """The side of a junction kept though shorter than ``min_open_m``: the next
        instruction's turn, when that side is all the junction has (``short_look``).
        A side corridor off a wider corridor reads a weak rise for a short stretch:
        hotel-2 (seeds 1-2, main 05defbe), the T's right off the 2.4 m east corridor
        rose by 0.9-1.4 rows for 0.5 m and was open 0.16-0.24 m; it was dropped, the
        instructed right driven past to a dead end. Kept, it is a one-sided junction
        with its turn next: looked into from its centre before the turn counts (a wall
        there: back to the axis, nothing used). None: no side is kept."""
        want = self._next()
        cfg = self.cfg
        if not cfg.short_look or self._done_at == self._done_at:
            return None
        longs = [n for n, (on, off) in j.sides.items()
                 if off is None or off - on >= cfg.min_open_m]
        if longs:
            return None
        if want == "forward" and cfg.peek_forward and len(j.sides) == 1:
            # the same with "forward" next, when the side read as far as a branch's far
            # wall: a stub off a wider corridor. In the lead's ninth-session runs (not
            # depot) 23 lone short openings came with "forward" next; the 21 that read
            # 4.9-6.2 rows were all a T's or a corner's branch, the two that did not
            # (2.4 and 3.2 rows) no junction. Dropped, museum-2's stub T (1.8 m off the
            # 2.6 m gallery, open 0.12-0.21 m) went uncounted in seeds 0, 2 and 3, and
            # the route's last turn came one junction late
            side = next(iter(j.sides))
            return side if j.peaks.get(side, -math.inf) >= cfg.short_forward_rows else None
        return want if want in ("left", "right") and want in j.sides else None

    def _take_deferred(self) -> None:
        j = self._junction
        if j is not None and j.decided and j.pass_s == j.pass_s:
            self._take("forward", "passed")
        self._junction = None

    def _resolve_passing(self) -> None:
        """Decide at a junction once its openings have closed and ``group_m`` passed, so a
        late opening on the other side, or the same side's rise resuming after a dip (the
        centring swings the outer columns), still joins it; take ``forward`` once well
        past."""
        j = self._junction
        if j is None or self.state != "follow":
            return
        if not j.decided:
            # deciding sooner had split one opening, interrupted for 0.5-0.8 m, into two
            # junctions: the first used an instruction meant for the second
            if j.closed() and self._s - j.last_offset() >= self.cfg.group_m:
                self._decide(j)
        elif self._s >= j.pass_s:
            self._take_deferred()

    def _finish_turn_now(self) -> None:
        self._relooking = False
        self.nav.resume(self.nav.last_image)
        self.state = "follow"
        if self._same_corridor:  # back on the axis after a look: the same corridor (its
            # axis kept and held for pass_m, still in the junction), new baselines: the
            # robot re-centres after the stop, and baselines kept from before the junction
            # (0.4 m off-centre on wards-2) had counted that as the next opening's start
            self._same_corridor = False
            self._hold_until = self._s + self.cfg.pass_m
            self._forget_openings(keep_axis=True)
            return
        self._forget_openings()
        self._set_turn_prior()
        if self._relook is not None:  # a later opening to look at (see _peek_end)
            want, side, centre = self._relook
            self._relook = None
            self.state, self._pending = "approach", want
            self._end_seen, self._approach_sides = False, (side,)
            self._approach_peek, self._approach_short = True, False
            self._target_s, self._relooking = centre, True

    def _forget_openings(self, keep_axis: bool = False) -> None:
        """After a turn: new corridor, new baselines; the junction left behind is not
        counted again for ``quiet_m`` metres. ``keep_axis``: the same corridor (back on
        its axis after a look), whose axis stays."""
        self._quiet_until = self._s + self.cfg.quiet_m
        self._junction = None
        if not keep_axis:
            self._axis.clear()
            self._axis_long.clear()
            self._wall_axis.clear()
            self._wall_rival.clear()
            self._wall_recent.clear()
            self._wall_fresh.clear()
            self._fresh_axis = math.nan
        self._openings.forget()

    #: the live loop passes the base's odometry to step()
    needs_odometry = True

    @property
    def last_image(self) -> np.ndarray | None:
        return self.nav.last_image

    # --------------------------------------------------------------------- step
    def step(self, frame: np.ndarray, t: float, odom) -> RouteRecord:
        """``odom``: (x, y, theta) or an object with ``x``, ``y``, ``theta`` (the base's
        odometry); None (a base that could not report) holds the last pose."""
        cfg = self.cfg
        if odom is None:
            odom = self._prev_pose if self._prev_pose is not None else (0.0, 0.0, 0.0)
        elif not isinstance(odom, tuple):
            odom = (float(odom.x), float(odom.y), float(odom.theta))
        self._prev_pose = odom
        x, y, theta = odom
        if self._prev_xy is not None:
            d = math.hypot(x - self._prev_xy[0], y - self._prev_xy[1])
            self._s += d
            self._step_m = 0.8 * getattr(self, "_step_m", d) + 0.2 * d
        else:
            self._step_m = 0.0
        self._prev_xy = (x, y)
        rec = self.nav.step(frame, t)
        img = self.nav.last_image
        if self.state == "follow":
            rec = self._drive_on(rec, img)  # through an X whose "forward" a stop used
        action, conf = "", math.nan
        if self.model is not None:
            self._model_anchor()  # a turn just taken: the model's place is the taught turn's
            action, conf = self.model.predict(img, odom)  # odometry: the place along the route
            self._votes.append(action)
            self._cue_votes.append((action, conf))
            if not self.instructions and self._done_at != self._done_at and \
                    getattr(self.model, "at_end", bool)():  # the taught route ends here
                self._done_at = self._s
        driving = self.state in ("follow", "approach") and rec.mode in ("centering", "homing")
        if rec.mode == TURNING and self.state == "follow":  # the navigator's own turn
            self._forget_openings()
            if cfg.prior_own_turn:
                # the axis a turn of the follower's turned to is not this corridor's:
                # annex-2 s1-s4 (main 30d5662) looked left at a corner (back to its axis,
                # the prior), then the navigator's own turn took the corner; 2 m on, the
                # hold through the T's opening steered to the prior, 90 degrees off, at
                # hold_omega until the wall guard stopped it, and the T went untaken
                self._prior_axis = self._prior_s = math.nan
        rows = self._update_openings(img, driving, theta)
        in_junction = self._junction is not None or self.state == "approach" or \
            self._s < self._hold_until
        if driving and rec.mode == "centering" and not in_junction:
            self._learn_axes(rec, theta)
        elif driving and in_junction:
            self._learn_fresh(rec, theta)
        v, omega, mode, event = rec.v, rec.omega, rec.mode, rec.event
        stopped = rec.mode == END_OF_CORRIDOR and rec.v == 0.0  # standing at a corridor end

        if self.state == "follow":
            self._resolve_passing()
            if self.state == "follow" and stopped and not self.finished:
                if self._done_at == self._done_at:  # route finished: a wall ends it too
                    self._end_stop(img)
                else:
                    self._at_end(theta)
            elif self.state == "follow" and self._done_at == self._done_at and \
                    rec.mode in (WALL_STOP, TURNING):
                # route finished: the navigator's own stop or turning search ends it
                # (a turn in the last square would leave it by another branch)
                self.state = "done"
        self._model_cue(rec, theta)  # driving by a model alone: its turn as a cue
        if self.state == "creep":
            # toward the end wall until the floor ahead ends (a wall ~1.1 m ahead: about
            # a crossing corridor's centre-line) or creep_max_m, holding the axis
            ahead = floor_ahead(img)
            if self._s - self._creep_from >= cfg.creep_max_m or not ahead > cfg.creep_rows:
                self.state = "follow"
                self._at_end(theta, crept=True)
            else:
                err = math.remainder(self._corridor_axis() - theta, 2 * math.pi) \
                    if len(self._axis) >= 10 else 0.0
                v, mode = cfg.creep_v, END_OF_CORRIDOR
                omega = max(-cfg.hold_omega, min(cfg.hold_omega, cfg.k_hold * err))
        if self.state == "approach" and self._pending == "model" and (
                self._s >= self._target_s or stopped):
            # (recall at the centre while driving; a stop decides as a stop does)
            want = self._model_action(recall=not stopped)
            if want != "forward" and (want in self._approach_sides or
                                      len(self._approach_sides) == 1):
                # a turn to the side not seen (one seen) is looked at first, as an
                # instructed one is: the far side of an X is often missed off-centre
                self._pending = want
                self._approach_peek = want not in self._approach_sides
            else:  # forward through it (or the corridor ends: _at_end decides)
                self.state = "follow"
                if stopped:
                    self._at_end(theta)
                else:
                    self._take("forward", "passed")
                    self._junction = None
        if self.state == "approach":
            self._approach_ahead.append(self._floor_at_centre(img))  # (see _centre_ahead)
            # an end ahead of a one-sided opening: a corner, not a junction (no
            # instruction used); otherwise turn at the centre (or where the robot stopped)
            self._end_seen |= rec.end_of_corridor
            corner = self._end_seen and len(self._approach_sides) == 1
            if self._approach_peek and (self._s >= self._target_s or stopped):
                if stopped and self._pending == "forward":  # short of it: the corridor end decides
                    self.state = "follow"
                    self._at_end(theta)
                elif stopped:  # a corridor end: as such
                    self._corner(self._approach_sides[0], theta)
                elif self._pending == "forward" and (
                        corner or not (ahead := self._centre_ahead(img)) > cfg.blocked_rows or
                        self._homing_short(rec, ahead)):
                    # a wall ahead of a one-sided opening: a corner, not a junction; the
                    # corridor's end decides (no instruction used). Looking there had found
                    # the corner's branch and used the "forward" (clinic-2 seed 1). (A short
                    # opening needing open_rows here, as a turn's does below, left annex-2
                    # s0's stub T 4 m before a corner unlooked at: 4.5 rows or less ahead;
                    # with the navigator homing it is a corner's too: _homing_short)
                    self.state = "follow"
                else:  # at the centre: turn to the instructed side and look
                    self._peek_at_centre(theta)
            elif self._s >= self._target_s and not corner:
                # at the centre: a wall close ahead and one side open is a corner (turn,
                # no instruction used); one side open and the corridor going on: turn into
                # it and look before the instruction counts (a door's edge seen off-centre
                # had been turned into: a wall 1 m ahead); both sides: a junction
                ahead = self._centre_ahead(img)
                # ceiling lights in view ahead: the corridor goes on (a corner's end wall
                # has none above it); the floor there was read short by a robot turned
                # toward a side wall (school-2 seed 4: 2.5 rows at the T at x = 14, 11
                # light pixels, taken for a corner: the T's "left" was never used)
                lit = rec.light_pixels >= cfg.corner_light_pixels
                if self._approach_short and not ahead > cfg.open_rows:
                    # a short opening and the corridor not plainly going on: a corner's
                    # branch seen early (its centre placed short of the corner: hotel-2
                    # s4, c92c010, looked into the branch 1.6 m before the end wall and
                    # used the "right" there). Not looked at: the corridor's end decides
                    self.events.append({"s_m": round(self._s, 3), "note": "short opening "
                                        "with a wall ahead: not looked at",
                                        "floor_ahead": round(ahead, 2)})
                    self.state = "follow"
                elif len(self._approach_sides) == 1 and not ahead > cfg.blocked_rows and \
                        not lit:
                    self._corner(self._pending, theta, floor_ahead=round(ahead, 2))
                elif len(self._approach_sides) == 1 and self._homing_short(rec, ahead):
                    # not looked at: the corridor's end decides (see _homing_short)
                    self.events.append({"s_m": round(self._s, 3), "note": "one side, homing, "
                                        "floor short ahead: not looked at",
                                        "floor_ahead": round(ahead, 2)})
                    self.state = "follow"
                elif len(self._approach_sides) == 1:
                    self._peek_at_centre(theta)
                else:
                    self._take(self._pending, "turned")
                    self._start_turn(self._pending, theta)
            elif stopped:  # stopped short of it
                # one side open and a wall ahead: a corner or a T from its stem, however
                # the end was seen (its first frame can come before the junction is
                # decided, 1 m after the opening closed: a corner had been turned into as
                # a junction, using the instruction of the T after it)
                if corner or len(self._approach_sides) == 1:
                    self._corner(self._approach_sides[0], theta)
                else:
                    self._take(self._pending, "turned")
                    self._start_turn(self._pending, theta)
        if self.state == "peek":  # standing after a peek turn: look ahead
            look = cfg.look_reading()
            self._peek.ahead.append(floor_ahead(img, **look))
            self._peek.halves.append(floor_ahead(img, half=True, **look))
            v, omega, mode = 0.0, 0.0, TURNING
            if len(self._peek.ahead) >= cfg.peek_frames:
                self._peek_end(theta)
        if self.state == "align":
            self._align.append(self.view_heading(frame))
            v, omega, mode = 0.0, 0.0, TURNING
            if len(self._align) >= cfg.align_frames:
                self._end_align(theta)
        if self.state == "turn":
            err = math.remainder(self._turn_target - theta, 2 * math.pi)
            if self._turn_far and abs(err) > math.pi / 2:
                err = self._turn_dir * abs(err)  # keep turning the same way round
            if abs(err) <= cfg.turn_tol_rad and self._pending == "peek":
                self.state = "peek"
                v, omega, mode, event = 0.0, 0.0, TURNING, "route_peek"
            elif abs(err) <= cfg.turn_tol_rad and self.view_heading is not None and \
                    not self._aligned:
                # the odometry's 90 degrees came out up to 0.2-0.3 rad off the new corridor
                # (school, library): stand and read its lights' heading (state align)
                self.state, self._align = "align", []
                v, omega, mode = 0.0, 0.0, TURNING
            elif abs(err) <= cfg.turn_tol_rad:
                self._aligned = False
                self._finish_turn_now()
                v, omega, mode, event = 0.0, 0.0, TURNING, f"route_{self._pending}_done"
            else:
                w = min(cfg.turn_omega, max(0.15, 2.0 * abs(err)))
                v, omega, mode = 0.0, math.copysign(w, err), TURNING
                event = event if event else ""
        if self.state == "guard":  # turning away from a wall close beside and ahead
            v, omega, mode = self._guard_step(img, theta)
        if self._done_at == self._done_at and self._s >= self._done_at and \
                self.state == "follow":
            self.state = "done"
        holding = self.state in ("follow", "approach") and in_junction and mode in (
            "centering", "homing") and len(self._axis) >= 10 and \
            self._s >= self._hold_off_until
        if not holding:
            self._hold_from = math.nan
        elif self._hold_from != self._hold_from:
            self._hold_from = self._s
        if holding and self._s - self._hold_from <= cfg.hold_max_m:
            # in a junction the lights of the crossing corridor pull the centring sideways:
            # hold the corridor's axis (odometry) until the junction is passed or turned
            err = math.remainder(self._hold_axis() - theta, 2 * math.pi)
            omega = max(-cfg.hold_omega, min(cfg.hold_omega, cfg.k_hold * err))
        if cfg.guard and self.state in ("follow", "approach") and v > 0.0 and \
                mode in ("centering", "homing"):
            # the last resort: a wall close beside and ahead, whatever put it there
            side = self._guard.update(img, True)
            if side is not None and self._guard_at_branch(side):
                self._guard.clear()  # stand: the approach turns into the branch next frame
                v, omega, mode = 0.0, 0.0, TURNING
            elif side is not None:
                self._start_guard(side, theta)
                v, omega, mode, event = 0.0, 0.0, TURNING, "route_guard"
        elif self.state != "guard":
            self._guard.clear()
        if self.state == "done":
            v, omega = 0.0, 0.0
        if omega != rec.omega:  # the navigator's turn integrators count what was driven
            self.nav.executed(omega)
        if (v, omega, mode, event) != (rec.v, rec.omega, rec.mode, rec.event):
            rec = replace(rec, v=v, omega=omega, mode=mode, event=event)
        return RouteRecord(rec, self.state, len(self.taken), rows[0], rows[1],
                           self._openings.is_open("left"), self._openings.is_open("right"),
                           action, conf)

    def summary(self) -> dict[str, Any]:
        return {"instructions": list(self.instructions), "follower_taken": list(self.taken),
                "follower_events": self.events, "follower_state": self.state,
                "follower_done": self.finished}
