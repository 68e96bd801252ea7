"""Junction detection for the route follower: side openings and their grouping.

Two parts, both free of the follower's state machine:

* :class:`OpeningDetector` turns the side-opening percept of each frame
  (:func:`lowres_nav.network.floor_model.learned_floor_rows` or
  :func:`lowres_nav.network.percepts.floor_rows`, in rows, already compensated for
  the heading off the corridor's axis) into openings: a side opens when its rows
  rise ``rise_min``..``rise_max`` over its lagged running baseline on ``confirm`` of
  the last 12 frames (none NaN), counted beyond the other side's fall; it closes
  after ``release`` frames below ``rise_release``; a side open for longer than
  ``max_open_m`` is the robot moving across its corridor and is dropped, its level
  over the stretch's first half the new baseline (a side corridor's rise at the end of
  such a stretch opens the side again). Each call of
  :meth:`OpeningDetector.update` returns what happened this frame as
  :class:`OpeningEvent` s, in the order the sides were looked at (left, then right).
* :class:`Junction` collects the openings (path length at onset and at offset, in
  metres of wheel-odometry path) that belong to one junction and places its centre
  ``lookahead_m`` beyond the middle of each opening.

Distances are metres of wheel-odometry path length; rows are image rows of the 24x32
working image.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .follower import FollowerConfig

SIDES = ("left", "right")


def other_side(side: str) -> str:
    """``"left"`` <-> ``"right"``."""
    return "right" if side == "left" else "left"


@dataclass(slots=True)
class SideState:
    """One side's baseline (rows of closed frames), its last hits and whether it is open."""

    base: deque = field(default_factory=lambda: deque(maxlen=45))
    recent: deque = field(default_factory=lambda: deque(maxlen=12))
    open: bool = False
    onset_s: float = 0.0  # m: path length where the open side's rise began
    closed: int = 0  # consecutive frames below rise_release while open
    last_rise: float = math.nan  # rows: the last finite rise over the baseline ...
    last_rise_s: float = -math.inf  # ... and the path length (m) where it was seen
    trace: list = field(default_factory=list)  # (path m, rows) of the finite frames while open
    early: list = field(default_factory=list)  # rows of the first early_m of a corridor
    early_level: float = math.nan  # ... their median, once the first early_m is driven
    early_done: bool = False  # the early check of this corridor is over


@dataclass
class Junction:
    """The openings of one junction: side -> (onset, offset) in metres of path length
    (offset None while the side is still open)."""

    first_s: float
    sides: dict[str, tuple[float, float | None]] = field(default_factory=dict)

    decided: bool = False
    pass_s: float = math.nan  # path length at which an undecided "forward" is taken
    peaks: dict[str, float] = field(default_factory=dict)  # side -> highest rows while open

    def closed(self) -> bool:
        return all(off is not None for _, off in self.sides.values())

    def last_offset(self) -> float:
        return max(off for _, off in self.sides.values() if off is not None)

    def centre(self, lookahead: float) -> float:
        mids = [0.5 * (on + off) for on, off in self.sides.values() if off is not None]
        return float(np.mean(mids)) + lookahead

    def drop_short(self, min_open_m: float, keep: str | None = None) -> bool:
        """Sides open for less than ``min_open_m`` (a 2 m side corridor keeps the rows up
        for ~1.4 m) were a turn of the robot or a door's edge: not openings. A short side
        named ``keep`` stays (the follower looks into it before it counts); True when it
        did."""
        kept = False
        for name, (on, off) in list(self.sides.items()):
            if off is not None and off - on < min_open_m:
                if name == keep:
                    kept = True
                    continue
                del self.sides[name]
        return kept


@dataclass(frozen=True, slots=True)
class OpeningEvent:
    """``kind``: ``"open"`` (``at_s``: the onset), ``"close"`` (``at_s``: the offset;
    ``peak``: the highest rows the side read while open, NaN when not known) or
    ``"drop"`` (risen too long: not an opening) on ``side``."""

    kind: str
    side: str
    at_s: float = math.nan
    peak: float = math.nan


def _early_level(side: SideState) -> float:
    """The median of ``side``'s early rows, computed once: called only past the first
    ``early_m`` of a corridor, when no more are added (:meth:`OpeningDetector._early_fall`)."""
    if side.early_level != side.early_level:
        side.early_level = float(np.median(side.early))
    return side.early_level


class OpeningDetector:
    """Per side: the lagged running baseline of the floor rows and the open/closed state."""

    def __init__(self, cfg: "FollowerConfig") -> None:
        self.cfg = cfg
        self.sides = {s: SideState(deque(maxlen=cfg.baseline_frames)) for s in SIDES}
        self._fresh_from: float | None = None  # path length where this corridor's rows began
        self._fall_hits: dict[str, deque] = {}  # per side: the early fall's last hits
        self._bases: dict[str, float] = {}  # per side: this frame's baseline (rows)

    def is_open(self, side: str) -> bool:
        return self.sides[side].open

    def any_open(self) -> bool:
        return any(sd.open for sd in self.sides.values())

    def forget(self) -> None:
        """A new corridor (after a turn): new baselines, nothing open."""
        for side in self.sides.values():
            side.base.clear()
            side.recent.clear()
            side.open = False
            side.last_rise, side.last_rise_s = math.nan, -math.inf
            side.early, side.early_level, side.early_done = [], math.nan, False
        self._fresh_from = None
        self._fall_hits = {}

    def _baseline(self, side: SideState) -> float:
        # the baseline lags: the median of closed frames from baseline_lag frames back
        # (an opening's floor rises over ~0.5 m, which a fresh median would follow)
        cfg = self.cfg
        older = list(side.base)[:-cfg.baseline_lag] if cfg.baseline_lag else side.base
        return float(np.median(older)) if len(older) >= cfg.baseline_min else math.nan

    def rises(self, rows: tuple[float, float]) -> dict[str, float]:
        """Each side's rows over its baseline (NaN without a value or a baseline)."""
        out = {}
        self._bases = {}
        for name, value in zip(SIDES, rows):
            base = self._bases[name] = self._baseline(self.sides[name])
            out[name] = value - base if math.isfinite(value) and math.isfinite(base) \
                else math.nan
        return out

    def _needed(self, name: str, value: float) -> float:
        """Rows of rise that make a hit on side ``name`` this frame (``rows`` read
        ``value``): ``rise_min``, or ``rise_min_wide`` in a wide corridor (the side's
        baseline ``wide_rows`` or more) when the side reads ``reopen_rows`` or more (a far
        wall's level). The outer columns of a wide corridor see its wall farther off and
        a branch's far wall raises them less: in rise12's 2.5 m hall (baseline 3.6 rows)
        the T's branch read 4.1-4.5 rows for 0.5 m while the robot drove to a lit box's
        centre (a rise of 0.5-0.9: never open, the T uncounted); down a 2 m corridor
        (2.6 rows) a branch rises by 1.5-2.5."""
        cfg = self.cfg
        base = self._bases.get(name, math.nan)
        if cfg.rise_min_wide > 0.0 and base >= cfg.wide_rows and value >= cfg.reopen_rows:
            return min(cfg.rise_min, cfg.rise_min_wide)
        return cfg.rise_min

    def _other_rise(self, name: str, raw: dict[str, float], s: float) -> float:
        """The other side's rise, for telling an opening from moving across the
        corridor. A side that reads NaN (a door beside it: its foot as dark as the
        floor) keeps its last finite rise for ``fall_hold_m`` of travel: on wards-2 the
        robot, re-centring 0.2 m after a turn, passed a door on one side while the other
        side's rows rose by as much as this side's fell; with that side blind the rise
        was counted as an opening and used up the route's last ``forward``."""
        other = self.sides[other_side(name)]
        value = raw[other_side(name)]
        if math.isfinite(value):
            return value
        if s - other.last_rise_s <= self.cfg.fall_hold_m:
            return other.last_rise
        return math.nan

    def _restart(self, side: SideState, level: float) -> None:
        """Close ``side`` and make ``level`` (rows) its baseline at once."""
        cfg = self.cfg
        side.trace = []
        side.open = False
        side.base.clear()
        side.base.extend([level] * (cfg.baseline_lag + cfg.baseline_min))
        side.recent.clear()

    def _hump(self, trace: list) -> tuple[float, float, float] | None:
        """In a side's stretch open too long (``trace``: (path m, rows) of its finite
        frames): a side corridor seen within it, as (onset, offset, peak) in m of path
        and rows, or None. A side corridor's far wall reads ``reopen_rows`` or more for
        ``min_open_m``..``max_open_m`` of travel and the rows fall again past it; the
        robot moving across its corridor raises a side to a level that stays. The hump
        is the longest run of frames at ``reopen_rows`` or more, with the median of the
        stretch's last ``confirm`` frames ``rise_min`` or more below its peak: the fall
        past the branch (only with ``hump_fall``). On wards-1 s1 (main c07841b) the
        robot came back from a look 0.31 m off-centre, the baselines learnt the
        re-centring (left 1.8 rows), the X's left read 4.2-4.6 rows for 1.4 m, then
        3.0, still a rise over that baseline: open 3.5 m, dropped, the X never
        counted; so were archive's first X (both routes' seed 0: a drift rise joined
        the X's left, 5.4 rows, then 4.0) and museum-2 s4's T after a look 0.4 m
        off-centre (5.5 rows, then 3.9). Replayed on the lead's tenth-session rows (100
        runs, not depot or terminal) the rule adds these four openings, all at a
        junction's square, and no other."""
        cfg = self.cfg
        if not cfg.hump_fall or len(trace) < 2 * cfg.confirm:
            return None
        best: tuple[int, int] | None = None
        k = 0
        while k < len(trace):
            if trace[k][1] < cfg.reopen_rows:
                k += 1
                continue
            end = k
            while end + 1 < len(trace) and trace[end + 1][1] >= cfg.reopen_rows:
                end += 1
            if best is None or end - k > best[1] - best[0]:
                best = (k, end)
            k = end + 1
        if best is None:
            return None
        on, off = trace[best[0]][0], trace[best[1]][0]
        peak = max(v for _, v in trace[best[0]:best[1] + 1])
        tail = [v for _, v in trace[best[1] + 1:]][-cfg.confirm:]
        if not cfg.min_open_m <= off - on <= cfg.max_open_m or len(tail) < cfg.confirm \
                or float(np.median(tail)) > peak - cfg.rise_min:
            return None
        return on, off, peak

    def _rebase(self, side: SideState, s: float) -> float | None:
        """A side risen for longer than ``max_open_m``: its new baseline at once (no
        blind stretch while a new one fills) is its level over the first half of the
        stretch, the level the robot moved to; a rise over it opens the side again as
        any rise does. If the newest frames have already risen over that level as an
        opening does (by ``rise_min`` or more, to ``reopen_rows`` rows or more: the far
        wall of a side corridor), the side opens again at once, from where that rise
        began (returned, m of path; None: closed for now). On wards-2 (seeds 2
        and 4) the re-centring after a look raised the right side's rows by a row for
        2 m, the annex T's rise (4.4-5 rows) joined it, and the level at the drop, the
        T's own, became the baseline: the T was never counted."""
        cfg = self.cfg
        trace = side.trace
        half = side.onset_s + 0.5 * (s - side.onset_s)
        first = [v for at, v in trace if at <= half] or [v for _, v in trace]
        level = float(np.median(first))
        self._restart(side, level)
        k = len(trace)
        while k > 0 and trace[k - 1][1] - level >= cfg.rise_min and \
                trace[k - 1][1] >= cfg.reopen_rows:
            k -= 1
        if len(trace) - k < cfg.confirm or trace[-1][1] - level > cfg.rise_max:
            return None
        side.open, side.closed = True, 0
        side.onset_s = trace[k][0]
        side.trace = trace[k:]
        return side.onset_s

    def _early_fall(self, rows: tuple[float, float], counting: bool, learning: bool,
                    s: float) -> list[OpeningEvent]:
        """A side already open where a corridor's rows begin (after a turn, or the start):
        a junction 3-4 m after a corner is in the outer columns' view at once, its
        baseline learns the open side's rows and no rise is ever seen (annex-1 s1: the T's
        right 3.5 m after a corner read 5.0-5.5 rows from the turn on, then 2.4-3 past
        it; driven past). The median of a side's first ``early_m`` of rows at
        ``reopen_rows`` or more (a far wall, an opening's), followed within
        ``early_check_m`` by a fall of ``rise_min`` or more below it on ``confirm`` of the
        last 12 frames (beyond the other side's rise: moving across the corridor), is an
        opening that ended at the fall: its onset is placed ``lookahead_m`` before it,
        which puts the junction's centre ``lookahead_m`` / 2 beyond the fall (the outer
        columns leave the branch's far edge about 2 m before it); the side's baseline
        starts again from the fallen level."""
        cfg = self.cfg
        out: list[OpeningEvent] = []
        if cfg.early_m <= 0.0 or not learning:
            return out
        if self._fresh_from is None:
            self._fresh_from = s
        into = s - self._fresh_from
        levels = {}
        for name, value in zip(SIDES, rows):
            side = self.sides[name]
            if side.early_done:
                continue
            if into <= cfg.early_m:
                if math.isfinite(value):
                    side.early.append(value)
                continue
            if len(side.early) < cfg.baseline_min or into > cfg.early_check_m or \
                    _early_level(side) < cfg.reopen_rows:
                side.early_done = True
                continue
            levels[name] = _early_level(side)
        for name, level in levels.items():
            side = self.sides[name]
            value = rows[SIDES.index(name)]
            other = self.sides[other_side(name)]
            ov = rows[1 - SIDES.index(name)]
            orise = ov - _early_level(other) if other.early and \
                math.isfinite(ov) else 0.0
            fall = level - value - max(0.0, orise) if math.isfinite(value) else math.nan
            hits = self._fall_hits.setdefault(name, deque(maxlen=12))
            hits.append(bool(fall >= cfg.rise_min) if math.isfinite(fall) else False)
            if counting and sum(hits) >= cfg.confirm and not side.open:
                side.early_done = True
                # the baseline had learnt the open side's rows: it starts again from here
                side.base.clear()
                side.base.extend([value] * (cfg.baseline_lag + cfg.baseline_min))
                side.recent.clear()
                out.append(OpeningEvent("open", name, s - cfg.lookahead_m))
                out.append(OpeningEvent("close", name, s))
        return out

    def update(self, rows: tuple[float, float], counting: bool, learning: bool,
               s: float, step_m: float) -> list[OpeningEvent]:
        """One frame. ``rows``: (left, right) floor rows, heading-compensated;
        ``counting``: openings may be detected (driving, not in a quiet stretch);
        ``learning``: while not counting, finite rows still feed the baselines
        (driving, past the start's re-centring); ``s``: path length now, ``step_m``:
        the recent path length per frame (both m)."""
        cfg = self.cfg
        events: list[OpeningEvent] = self._early_fall(rows, counting, learning, s)
        # while a side is open, neither side's baseline moves: both rises are measured
        # from the corridor before the junction (the other side's fall cancels drift)
        frozen = self.any_open()
        raw = self.rises(rows)
        others = {name: self._other_rise(name, raw, s) for name in SIDES}
        for name in SIDES:
            if math.isfinite(raw[name]):
                self.sides[name].last_rise, self.sides[name].last_rise_s = raw[name], s
        for name, value in zip(SIDES, rows):
            side = self.sides[name]
            ok = math.isfinite(value)
            rise = raw[name]
            other = others[name]
            if math.isfinite(rise) and math.isfinite(other) and other < 0.0:
                # moving across the corridor raises one side and lowers the other by as
                # much; an opening raises one side only: count the rise beyond the fall
                rise += other
            need = self._needed(name, value)
            hit = bool(need <= rise <= cfg.rise_max) if math.isfinite(rise) else False
            side.recent.append(hit)
            if not ok:  # a door or no contrast: no opening can be confirmed across it
                side.recent.clear()
            if not counting:
                side.open = False
                # (not during the re-centring after the start: a transient, not the wall)
                if ok and learning:
                    side.base.append(value)
                continue
            if not side.open:
                if sum(side.recent) >= cfg.confirm:
                    side.open, side.closed = True, 0
                    side.onset_s = s - cfg.confirm * step_m
                    side.trace = [(s, value)]
                    events.append(OpeningEvent("open", name, side.onset_s))
                elif ok and not hit and not frozen and (not math.isfinite(rise) or
                                                        rise < need):
                    side.base.append(value)
            elif ok:  # while open, a NaN frame (a door beside the opening) is skipped
                side.trace.append((s, value))
                low = not math.isfinite(rise) or rise < cfg.rise_release
                side.closed = side.closed + 1 if low else 0
                if s - side.onset_s > cfg.max_open_m and side.closed < cfg.release:
                    # risen for longer than any side corridor: the robot moved across its
                    # corridor (e.g. re-centring), not an opening, no junction
                    events.append(OpeningEvent("drop", name))
                    hump = self._hump(side.trace)
                    if hump is not None:  # a side corridor within it: that opening
                        tail = [v for _, v in side.trace[-cfg.confirm:]]
                        self._restart(side, float(np.median(tail)))
                        events.append(OpeningEvent("open", name, hump[0]))
                        events.append(OpeningEvent("close", name, hump[1], hump[2]))
                        continue
                    again = self._rebase(side, s)
                    if again is not None:
                        events.append(OpeningEvent("open", name, again))
                    continue
                if side.closed >= cfg.release:
                    side.open = False
                    peak = max(v for _, v in side.trace)
                    events.append(OpeningEvent("close", name, s - cfg.release * step_m,
                                               peak))
        return events
