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
  (``DEAD_END``: the opening seen was false, turn back).

:func:`verdict` is the pure decision; the follower carries it out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BRANCH, NO_BRANCH = "branch", "no branch"
STEM_T, LOOK_SEEN, CORNER, DEAD_END = "stem T", "look at the seen side", "corner", "dead end"


@dataclass
class Peek:
    """A peek under way: ``other`` is the side looked at first, ``seen`` the side whose
    opening was seen (None at a junction's centre or when none was); ``stage`` is
    ``"other"`` for the first look and ``"seen"`` for the second."""

    other: str
    seen: str | None = None
    at_centre: bool = False
    stage: str = "other"
    want: str = ""  # at a corridor end: the action wanted there (instruction or model)
    ahead: list[float] = field(default_factory=list)  # floor_ahead of the standing frames

    @property
    def looked(self) -> str:
        """The side being looked at."""
        return self.seen if self.stage == "seen" else self.other

    def median_ahead(self) -> float:
        """Median rows of floor ahead over the standing frames (NaN: none finite)."""
        vals = [v for v in self.ahead if math.isfinite(v)]
        return float(np.median(vals)) if vals else math.nan


def verdict(peek: Peek, open_rows: float) -> str:
    """What the look found: one of ``BRANCH``, ``NO_BRANCH`` (at a junction's centre),
    ``STEM_T``, ``LOOK_SEEN``, ``CORNER``, ``DEAD_END`` (at a corridor end)."""
    is_open = peek.median_ahead() > open_rows
    if peek.at_centre:
        return BRANCH if is_open else NO_BRANCH
    if peek.stage != "seen":
        return STEM_T if is_open else LOOK_SEEN
    return CORNER if is_open else DEAD_END
