"""The follower's last-resort wall guard: a side wall filling half the view while driving.

A pure percept (:func:`wall_sides`) and a small counter (:class:`WallGuard`) used by
:class:`~lowres_nav.network.follower.RouteFollower`: whatever the follower or the
navigator got wrong (a walls' axis learnt off, the wheels' drift under the odometry, a
drive started toward a wall), a robot that drives on obliquely toward a side wall
collides within a metre or two, and a collision is worse than a failed route.

With the default camera (0.4 m up, 12 degrees up, 48 degrees over 24 rows) the bottom
row meets the floor about 1.9 m ahead: a column whose lower half shows no floor-wall
step sees wall down to the bottom row, a wall closer than that along its ray. Driving
down a corridor, however close to a side wall (0.4 m off-centre in a 2 m corridor),
such columns reach in from that side's edge 9 columns at most (16 route runs of the
lead's eleventh-session benches, every sixth driving frame re-rendered: the guard's
own scratch study); at a wall straight ahead (an end wall 1.1 m off, before the
navigator stops) they reach 14-15 columns in from one edge, but then the other half
shows a row of floor or none, the wall across the whole view. Only a wall close
*beside and ahead* fills one half while the other half looks down the corridor: the
three collisions of main bfd1b83 on archive-2 and hotel-2 showed 11-24 such columns
from one edge with 4-6 rows of floor in the other half for 1-3 s before the contact.
Images are the 24x32 working image; rows and columns in its pixels.
"""

from __future__ import annotations

import math

import numpy as np

from ..corridor_offset import LOG_OFFSET
from .percepts import _boundary_rows

__all__ = ["WallGuard", "wall_sides"]


def floor_profile(img: np.ndarray, min_step: float = 0.2) -> np.ndarray:
    """Per column: rows of floor under the floor-wall boundary (the strongest drop of log
    grey from a row to the one below it, searched in the lower half, as
    :func:`lowres_nav.network.percepts.floor_rows` finds it); 0 where the drop is under
    ``min_step`` (no boundary: wall down to the bottom row)."""
    a = np.log(np.asarray(img, dtype=np.float32) + LOG_OFFSET)
    if a.ndim != 2 or a.shape[0] < 4 or a.shape[1] < 4:
        raise ValueError(f"floor_profile needs a 2-D image, got {a.shape}")
    rows, ok, _ = _boundary_rows(a[a.shape[0] // 2:], min_step)
    return np.where(ok, rows, 0.0)


def wall_sides(img: np.ndarray, min_step: float = 0.2) -> tuple[int, int, float, float]:
    """(left_cols, right_cols, left_rows, right_rows): how many columns in from the left
    (right) edge of ``img`` show no floor in a row (see :func:`floor_profile`), and the
    median rows of floor over the left (right) half of the columns."""
    prof = floor_profile(img, min_step)
    w = prof.size
    left = int(np.argmax(prof > 0)) if (prof > 0).any() else w
    right = int(np.argmax(prof[::-1] > 0)) if (prof > 0).any() else w
    half = w // 2
    return left, right, float(np.median(prof[:half])), float(np.median(prof[w - half:]))


class WallGuard:
    """Counts consecutive driving frames with a wall close beside and ahead: ``cols`` or
    more columns from one edge without floor (:func:`wall_sides`) while the other half
    shows a median of ``open_rows`` or more rows of floor. :meth:`update` returns the
    side of the wall once that held on ``frames`` frames in a row ("left" / "right"),
    else None; :meth:`clear` clears it (e.g. when the wall is gone)."""

    def __init__(self, cols: int, open_rows: float, frames: int) -> None:
        self.cols, self.open_rows, self.frames = int(cols), float(open_rows), int(frames)
        self._run = 0
        self._side = ""

    def clear(self) -> None:
        self._run, self._side = 0, ""

    def side(self, img: np.ndarray) -> str | None:
        """This frame's wall side (the rule above, one frame), None when neither."""
        left, right, lrows, rrows = wall_sides(img)
        hits = []
        if left >= self.cols and rrows >= self.open_rows:
            hits.append((left, "left"))
        if right >= self.cols and lrows >= self.open_rows:
            hits.append((right, "right"))
        return max(hits)[1] if hits else None

    def update(self, img: np.ndarray, driving: bool) -> str | None:
        side = self.side(img) if driving else None
        if side is None:
            self.clear()
            return None
        self._run = self._run + 1 if side == self._side else 1
        self._side = side
        return side if self._run >= self.frames else None


def turned(start: float, now: float) -> float:
    """rad: how far the heading ``now`` has turned from ``start`` (either way)."""
    return abs(math.remainder(now - start, 2 * math.pi))
