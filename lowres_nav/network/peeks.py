"""Peeks: the route follower's look into a side before a one-sided junction counts.

A peek is a 90-degree turn in place followed by ``peek_frames`` standing frames of
:func:`lowres_nav.network.percepts.floor_ahead` (rows of floor ahead in the 24x32
working image). Their median above ``peek_open_rows`` is a corridor there (a side
corridor seen from its junction reads 4.7-6 rows, a wall 1 m away none, the corner of
an opening half in view 2-3).

Two kinds:

* **at a junction's centre** (``at_centre``): one side was seen and a turn is
  instructed; the follower looks at the instructed side. Floor: the branch is there
  (``BRANCH``: the instruction is used, already facing it). A wall: no branch on that
  side (``NO_BRANCH``: back to the axis, no instruction used).
* **at a corridor end** (a one-sided stop): the follower first looks at the side not
  seen (``other``). Floor: a T reached from its stem (``STEM_T``: the instruction
  decides). A wall: it looks at the side that was seen (``LOOK_SEEN``); floor there is a
  corner (``CORNER``: driven into, no instruction used), a wall a dead end
  (``DEAD_END``: the opening seen was false, turn back). Floor on the side not seen is
  checked on the seen side too (stage ``both``, twelfth session): a T reached from its
  stem has a corridor both ways (``STEM_T``), while floor on the side not seen alone is
  a corner whose branch the rise missed, its opening seen a false one (``OTHER_CORNER``:
  turned into, no instruction used). hotel-2 s0 (eleventh session) spent its ``right``
  at the upper corridor's east corner that way: a false opening on the left, the
  corner's branch on the right read 6.6 rows, the left wall none.

A look may also read the best half of its columns (``half``, :func:`floor_ahead`): a
look standing off a branch's centre line has that branch's near wall across one half of
its view. It is used where a missed corridor costs the route (a turn's look at a
junction's centre, the seen side of a corner, a stop's first look when a T's check of
the seen side follows) and not where a false one does (a ``forward``'s look; in the
lead's eleventh-session runs a poster low on a wall beside such a look read 5 rows in
half its columns).

:func:`verdict` is the pure decision; the follower carries it out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BRANCH, NO_BRANCH = "branch", "no branch"
STEM_T, LOOK_SEEN, CORNER, DEAD_END = "stem T", "look at the seen side", "corner", "dead end"
LOOK_BOTH, OTHER_CORNER = "look at the seen side too", "corner on the side not seen"


@dataclass
class Peek:
    """A peek under way: ``other`` is the side looked at first, ``seen`` the side whose
    opening was seen (None at a junction's centre or when none was); ``stage`` is
    ``"other"`` for the first look and ``"seen"`` for the second, ``"both"`` for the
    seen side looked at after floor on the other (a T needs floor both ways)."""

    other: str
    seen: str | None = None
    at_centre: bool = False
    stage: str = "other"
    want: str = ""  # at a corridor end: the action wanted there (instruction or model)
    ahead: list[float] = field(default_factory=list)  # floor_ahead of the standing frames
    halves: list[float] = field(default_factory=list)  # ... over their best half (rows)
    #: path length (m) where an opening began after the junction looked at was decided
    #: (NaN: none): the junction may be ahead (see RouteFollower._peek_end)
    later_onset: float = math.nan
    later_side: str = ""  # ... and its side
    first_half: float = math.nan  # the first look's best half (rows), once it is over

    @property
    def looked(self) -> str:
        """The side being looked at."""
        return self.seen if self.stage in ("seen", "both") else self.other

    def median_ahead(self) -> float:
        """Median rows of floor ahead over the standing frames (NaN: none finite)."""
        return _median(self.ahead)

    def median_half(self) -> float:
        """Median over the standing frames of the best half's rows (NaN: none finite)."""
        return _median(self.halves)


def _median(values: list[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return float(np.median(vals)) if vals else math.nan


def verdict(peek: Peek, open_rows: float, half: bool = False, both: bool = False) -> str:
    """What the look found: one of ``BRANCH``, ``NO_BRANCH`` (at a junction's centre),
    ``STEM_T``, ``LOOK_SEEN``, ``CORNER``, ``DEAD_END``, ``LOOK_BOTH``, ``OTHER_CORNER``
    (at a corridor end). ``half``: the best half of the columns above ``open_rows``
    counts a corridor too. ``both`` (a stop with a turn wanted): a T needs a corridor
    both ways, so floor on the side not seen asks for a look at the seen side
    (``LOOK_BOTH``): floor there is the T, a wall ``OTHER_CORNER`` (a corner whose
    branch the rise missed, its opening seen a false one). A lower threshold at stops
    (2.5 rows, no wall within ~1.7 m) was tried and not kept: dead ends in the lead's
    eleventh-session runs read up to 3.0 rows (a 2.4 m corridor's end wall looked at
    from off its centre line), as much as a corner's branch (archive's J1: 3.0-3.9)."""
    is_open = peek.median_ahead() > open_rows or (half and peek.median_half() > open_rows)
    if peek.at_centre:
        return BRANCH if is_open else NO_BRANCH
    if peek.stage == "both":
        return STEM_T if is_open else OTHER_CORNER
    if peek.stage != "seen":
        if is_open and both and peek.seen is not None:
            return LOOK_BOTH
        return STEM_T if is_open else LOOK_SEEN
    return CORNER if is_open else DEAD_END
