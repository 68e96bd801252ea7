"""Where across the corridor the robot is, seen in one 32x24 frame: the floor-wall lines.

A percept: pure computation on the 24x32 working image (rows x columns), beside
:mod:`lowres_nav.vanishing` (the heading from the ceiling lights' rows).

The lights' mean column, on which the navigator centres, mixes the robot's heading with
its offset from the lights' row, and the lights' row need not lie on the corridor's centre
line (one row beside a wall, two unequal rows). The corridor's own centre line is set by
its walls. Where a side wall meets the floor, a pinhole camera sees a line through the
corridor axis's vanishing point. For a wall ``d`` m to the side of a camera ``h`` m above
the floor, turned ``phi`` from the axis, that line falls ``h cos(phi) / d`` rows per column
of image (its slope ``b``, px/px): the near wall's line is steep, the far wall's flat. The
camera height and the heading cancel in the ratio of the two sides' slopes, so

    e = (|b_right| - |b_left|) / (|b_right| + |b_left|) = (d_left - d_right) / (d_left + d_right)

and the robot's lateral offset from the centre line, as a fraction of the half width
(+ left of it, ROS REP 103), is ``-e``: 0 on the centre line, +1 against the left wall.
The two lines meet at the vanishing point, whose column gives the heading (``phi``: the
column is ``cx + f tan(phi)``, > 0 turned left).

:func:`floor_wall_points`: per column, the floor-wall boundary is the strongest drop of log
grey level from one row to the next down the lower half (walls lit by the ceiling above a
darker floor; :func:`lowres_nav.network.percepts.floor_rows` reads the same boundary at the
image's edges only). :func:`corridor_offset`: a line fitted to each half's points, points
more than ``max_residual_row`` off it dropped and the line fitted again; the offset when
both lines hold at least ``min_points`` columns, lean the right way and meet near the
image's middle; NaN otherwise (an opening on one side, an end wall close ahead, a blank
view). Units: rows and columns in px of the 24x32 working image (0 = top/left edge).

Event frames (:func:`corridor_offset_events`): the same lines, found in the running mean
of the frames' activity (:func:`event_activity`), where the floor fires more than the walls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LOG_OFFSET = 8.0  # grey levels added before the log, so that black noise is no step


@dataclass(frozen=True, slots=True)
class CorridorOffset:
    """The floor-wall lines of one frame (NaN fields: not seen)."""

    offset: float  # lateral offset from the centre line, fraction of the half width, + left
    vp_col: float  # px, column where the two lines meet (the axis's vanishing column)
    vp_row: float  # px, row where they meet
    slope_left: float  # rows per column of the left line (|b|)
    slope_right: float  # rows per column of the right line (|b|)
    points_left: int  # columns the left line was fitted to after dropping the outliers
    points_right: int

    @property
    def seen(self) -> bool:
        return math.isfinite(self.offset)


NOT_SEEN = CorridorOffset(math.nan, math.nan, math.nan, math.nan, math.nan, 0, 0)


def floor_wall_points(img: np.ndarray, top_row: int | None = None, min_step: float = 0.15
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(rows px, ok) per column: the floor-wall boundary (between a row and the one below
    it, so ``r + 0.5`` for a drop from row ``r`` to ``r + 1``) found as the strongest drop of
    ln(grey + 8) from ``top_row`` (default: the middle row) down; ``ok`` where that drop is
    at least ``min_step`` (ln units: 0.15 is a 14 % darker floor)."""
    a = np.asarray(img, dtype=np.float32)
    if a.ndim != 2 or a.shape[0] < 4:
        raise ValueError(f"floor_wall_points needs a 2-D image, got shape {a.shape}")
    r0 = a.shape[0] // 2 if top_row is None else int(top_row)
    k, best = strongest_drops(np.log(a[r0:] + LOG_OFFSET))
    return r0 + k.astype(float) + 0.5, best >= min_step


def strongest_drops(lg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per column of ``lg`` (log grey, rows top to bottom): the row above its strongest
    drop to the next row down (index into ``lg``) and that drop (ln units, > 0: darker
    below). The floor-wall boundary of :func:`floor_wall_points` and of
    :func:`lowres_nav.network.percepts.floor_rows`."""
    drop = lg[:-1] - lg[1:]
    k = np.argmax(drop, axis=0)
    return k, drop[k, np.arange(lg.shape[1])]


def _fit(cols: np.ndarray, rows: np.ndarray, max_residual: float, rounds: int = 2):
    """Least-squares line rows = a + b cols, refitted ``rounds`` times without the points
    more than ``max_residual`` rows off the last fit: (a, b, kept mask) or None."""
    keep = np.ones(cols.size, dtype=bool)
    for _ in range(rounds + 1):
        n = int(keep.sum())
        if n < 2:
            return None
        c, r = cols[keep], rows[keep]
        cm, rm = c.sum() / n, r.sum() / n
        var = float(((c - cm) ** 2).sum())
        if var == 0.0:
            return None
        b = float(((c - cm) * (r - rm)).sum()) / var
        a = rm - b * cm
        new = np.abs(rows - (a + b * cols)) <= max_residual
        if np.array_equal(new, keep):
            break
        keep = new
    return a, b, keep


def _fit_through(c: np.ndarray, r: np.ndarray, max_residual: float, min_points: int,
                 rounds: int = 2):
    """:func:`_fit` for a line through the origin (``r = b c``: columns and rows taken
    from a known point), refitted ``rounds`` times without the points more than
    ``max_residual`` rows off; (slope, points kept) or None when fewer than
    ``min_points`` are left at any fit."""
    keep = np.ones(c.size, dtype=bool)
    for _ in range(rounds + 1):
        if keep.sum() < min_points:
            return None
        b = float((c[keep] * r[keep]).sum() / (c[keep] ** 2).sum())
        new = np.abs(r - b * c) <= max_residual
        if np.array_equal(new, keep):
            break
        keep = new
    if keep.sum() < min_points:
        return None
    return b, int(keep.sum())


def corridor_offset(img: np.ndarray, *, min_points: int = 4, max_residual_row: float = 0.75,
                    min_slope: float = 0.05, vp_rows: tuple[float, float] = (12.0, 21.0),
                    vp_cols: tuple[float, float] = (4.0, 27.0), min_step: float = 0.15
                    ) -> CorridorOffset:
    """The robot's lateral offset in the corridor (fraction of the half width, + left) and
    the vanishing point of the floor-wall lines of a 24x32 working image; fields NaN when
    the lines are not both seen (see the module docstring).

    Columns left of the middle give the left line, right of it the right line; only
    boundaries below the middle row and at least ``min_slope`` rows per column steep, leaning
    down toward their side, count (``min_slope`` keeps an end wall's foot, a level line,
    out). The lines must meet within ``vp_rows`` x ``vp_cols`` (px)."""
    rows, ok = floor_wall_points(img, min_step=min_step)
    return _offset_from_points(rows, ok, min_points, max_residual_row, min_slope, vp_rows,
                               vp_cols)


def _offset_from_points(rows, ok, min_points, max_residual_row, min_slope, vp_rows, vp_cols
                        ) -> CorridorOffset:
    """The two lines through the boundary points ``rows`` (px, per column; ``ok``: found)
    and the offset and vanishing point they give (see :func:`corridor_offset`)."""
    cols = np.arange(rows.size, dtype=float)
    out = _lines(cols, rows, ok, rows.size // 2, min_points, max_residual_row, min_slope)
    if out is not None:  # again with the halves split at the vanishing column found
        split = int(round(min(max(out[0], vp_cols[0]), vp_cols[1])))
        out = _lines(cols, rows, ok, split, min_points, max_residual_row, min_slope)
    if out is None:
        return NOT_SEEN
    vp_col, vp_row, sl, sr, n_l, n_r = out
    if not (vp_rows[0] <= vp_row <= vp_rows[1] and vp_cols[0] <= vp_col <= vp_cols[1]):
        return NOT_SEEN
    e = (sr - sl) / (sr + sl)
    return CorridorOffset(float(-e), float(vp_col), float(vp_row), float(sl), float(sr),
                          n_l, n_r)


def _lines(cols, rows, ok, split, min_points, max_residual, min_slope):
    """The two lines with the halves split at column ``split``: (vanishing column, row,
    left slope, right slope, points left, points right) or None."""
    fits = []
    for side in (slice(0, split), slice(split, cols.size)):
        c, r, m = cols[side], rows[side], ok[side]
        if m.sum() < min_points:
            return None
        fit = _fit(c[m], r[m], max_residual)
        if fit is None or fit[2].sum() < min_points:
            return None
        fits.append(fit)
    (a_l, b_l, k_l), (a_r, b_r, k_r) = fits
    if b_l > -min_slope or b_r < min_slope:  # left must fall toward the left, right right
        return None
    vp_col = (a_r - a_l) / (b_l - b_r)
    return vp_col, a_l + b_l * vp_col, -b_l, b_r, int(k_l.sum()), int(k_r.sum())


# ---------------------------------------------------------------- event frames
#: grey level of a silent cell of an event frame (lowres_nav.events.frames: 128 + 127 x value)
EVENT_SILENT = 128.0


def event_activity(activity: np.ndarray | None, img: np.ndarray, weight: float) -> np.ndarray:
    """The running mean of an event frame's activity ``|grey - 128|`` (grey levels): the
    last ``activity`` (None: start from this frame) moved ``weight`` (0..1, 1/frames of
    its time constant) toward this frame's."""
    a = np.abs(np.asarray(img, dtype=np.float32) - np.float32(EVENT_SILENT))
    if activity is None:
        return a
    return activity + np.float32(weight) * (a - activity)


def floor_wall_points_events(activity: np.ndarray, top_row: int | None = None,
                             min_step: float = 0.5, floor: float = 2.0
                             ) -> tuple[np.ndarray, np.ndarray]:
    """(rows px, ok) per column: the floor-wall boundary in an event frame's running
    activity (:func:`event_activity`). Driving along a corridor, its floor-wall lines run
    through the focus of expansion, so they move along themselves and fire no events of
    their own; but the floor's texture flows past fast and close while the walls above
    the lines are seen further off and fire less: the boundary is the strongest *rise* of
    ln(activity + ``floor``) from one row to the next down from ``top_row`` (default: the
    middle row), ``r + 0.5`` for a rise from row ``r`` to ``r + 1``; ``ok`` where it is at
    least ``min_step`` (ln units: 0.5 is a floor 1.65 times as active)."""
    a = np.asarray(activity, dtype=np.float32)
    if a.ndim != 2 or a.shape[0] < 4:
        raise ValueError(f"floor_wall_points_events needs a 2-D map, got shape {a.shape}")
    r0 = a.shape[0] // 2 if top_row is None else int(top_row)
    k, best = strongest_drops(-np.log(a[r0:] + np.float32(floor)))
    return r0 + k.astype(float) + 0.5, best >= min_step


def corridor_offset_events(activity: np.ndarray, *, min_points: int = 4,
                           max_residual_row: float = 0.75, min_slope: float = 0.05,
                           vp_rows: tuple[float, float] = (12.0, 21.0),
                           vp_cols: tuple[float, float] = (4.0, 27.0), min_step: float = 0.5,
                           floor: float = 2.0) -> CorridorOffset:
    """:func:`corridor_offset` for event frames: the same two lines, fitted to the
    boundary points of :func:`floor_wall_points_events` in the running activity of the
    event frames (about 1 s of them: a single 32x24 event frame shows the lines in under a
    fifth of its frames, docs/events.md)."""
    rows, ok = floor_wall_points_events(activity, min_step=min_step, floor=floor)
    return _offset_from_points(rows, ok, min_points, max_residual_row, min_slope, vp_rows,
                               vp_cols)


def corridor_offset_events_through(activity: np.ndarray, vp_col: float, vp_row: float, *,
                                   min_points: int = 4, max_residual_row: float = 0.75,
                                   min_slope: float = 0.05, min_step: float = 0.5,
                                   floor: float = 2.0) -> CorridorOffset:
    """:func:`corridor_offset_events` with the vanishing point given (px: the column of
    a heading known from elsewhere, ``cx + f tan(phi)``, and the camera's horizon row):
    each side's line is fitted through it (its slope only, points more than
    ``max_residual_row`` off dropped and the slope fitted again), the columns left of
    ``vp_col`` giving the left line. The free fit's vanishing column follows the mean of
    the activity's window and reads a heading 0.1 rad off the axis short by a fifth or
    more (docs/events.md); through a known point the two slopes, and so the offset, rest
    on one unknown each. NaN fields when a side has fewer than ``min_points`` points
    left or a slope under ``min_slope`` rows per column (or leaning the wrong way)."""
    rows, ok = floor_wall_points_events(activity, min_step=min_step, floor=floor)
    cols = np.arange(rows.size, dtype=float)
    slopes, kept = [], []
    for side in (cols < vp_col, cols > vp_col):
        m = side & ok
        fit = _fit_through(cols[m] - vp_col, rows[m] - vp_row, max_residual_row, min_points)
        if fit is None:
            return NOT_SEEN
        slopes.append(fit[0])
        kept.append(fit[1])
    sl, sr = -slopes[0], slopes[1]
    if sl < min_slope or sr < min_slope:
        return NOT_SEEN
    return CorridorOffset(float(-(sr - sl) / (sr + sl)), float(vp_col), float(vp_row),
                          float(sl), float(sr), kept[0], kept[1])

