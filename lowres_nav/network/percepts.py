"""Side-opening percept: is there a corridor opening to the left or right?

A pure function of one 24x32 working image, in the style of :mod:`lowres_nav.metrics`.

Down a corridor, the outer columns of a camera near the floor see the side wall
close by, and the wall meets the floor low in the image: only the last two or
three rows of the outer columns show floor. Where a side corridor opens, the
outer columns look through the opening at the far wall of the side corridor,
two or more metres further away, so the floor-wall boundary there rises by one
to three rows.

:func:`floor_rows` finds that boundary per column as the strongest step of the
*logarithm* of the grey level from a brighter row above to a darker row below,
in the lower half of the image, and counts the rows under it. A ratio does not
change when both sides of the boundary are lit alike, and at the foot of a wall
the wall and the floor beside it get the same light: pools of light on the floor
under the fixtures (``lighting = "lights"``) and scallops on the walls move the
grey levels but not the step, where a threshold between "floor" and "wall" grey
levels (the first version of this percept) read noise. A side needs the wall
brighter than the floor (a step of ``min_step`` in log grey, 1.22 x) in at least
3 of its columns; otherwise, or when a column's boundary is ``door_rows`` or more
up (something dark from the floor up: a door as dark as the floor), it is NaN.
"""

from __future__ import annotations

import math

import numpy as np

# the floor-wall boundary: the strongest drop of ln(grey + LOG_OFFSET) down a column
from ..corridor_offset import LOG_OFFSET, strongest_drops

__all__ = ["floor_ahead", "floor_rows"]


def _boundary_rows(a: np.ndarray, min_step: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of ``a`` (log grey, rows top to bottom): rows below the strongest
    bright-above/dark-below step, whether that step is at least ``min_step``, and the
    step itself (log grey)."""
    k, best = strongest_drops(a)
    return (a.shape[0] - 1 - k).astype(np.float64), best >= min_step, best


def floor_rows(img: np.ndarray, strip: int = 5, min_step: float = 0.2,
               top_row: int | None = None, door_rows: int = 7,
               min_columns: int = 3) -> tuple[float, float]:
    """(left, right): rows of floor seen at the bottom of the outer ``strip`` columns.

    ``img`` is a grey image (the 24x32 working image); only rows from ``top_row``
    (default: the middle row) down are searched. Per column, the floor-wall boundary
    is the strongest drop of log grey level from one row to the next below it; the
    side's value is the mean over its columns whose drop is at least ``min_step``.
    NaN with fewer than ``min_columns`` such columns, or when one of them has its
    boundary ``door_rows`` or more rows up.
    """
    a = np.asarray(img, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] < 2 * strip + 2 or a.shape[0] < 4:
        raise ValueError(f"floor_rows needs a 2-D image wider than two strips, got {a.shape}")
    h = a.shape[0]
    r0 = h // 2 if top_row is None else int(top_row)
    lg = np.log(a[r0:] + LOG_OFFSET)
    out = []
    for cols in (slice(0, strip), slice(a.shape[1] - strip, a.shape[1])):
        rows, ok, _ = _boundary_rows(lg[:, cols], min_step)
        if ok.sum() < min(min_columns, strip) or rows[ok].max() >= door_rows:
            out.append(math.nan)
        else:
            out.append(float(rows[ok].mean()))
    return out[0], out[1]


def floor_ahead(img: np.ndarray, width: int = 8, min_step: float = 0.2,
                far_rows: float | None = None, face_step: float | None = None,
                face_range: float = 0.1, half: bool = False,
                weak_step: float | None = None, weak_rows: float = 4.0) -> float:
    """Rows of floor seen at the bottom of the central ``width`` columns (a fraction of
    a row: the mean over the columns with a boundary), by the same log-step boundary as
    :func:`floor_rows`, searched in the lower half; a column without a step of
    ``min_step`` counts as no floor (wall to the bottom row), and NaN when no column has
    one. A wall 1 m ahead (a corner, the cross wall of a T reached from its stem) shows
    none, 1.5 m ahead about two rows, a corridor open ahead about six.

    ``far_rows`` (rows, None: off) tells the two kinds of column without a step apart:
    a wall close ahead fills the whole column alike, while down a long corridor the far
    wall's foot lies at or above the middle row (the horizon of the default camera, 12
    degrees up with 48 degrees over 24 rows, is 6 rows from the bottom) and is too dim
    and distant to give a step: the column is floor below and wall or ceiling above. A
    column without a step whose upper half is brighter than its lower half by
    ``min_step`` (mean log grey) counts as ``far_rows`` rows of floor. Looking from a T
    along a 16 m corridor on ``school`` read 3.0-3.4 rows without it (four of the eight
    columns "wall"), under the 4 a peek needs.

    ``face_step`` (log grey, None: off) tells a floor-wall boundary from the lower edge of
    a lit face (a vending or ticket machine: a self-lit panel over its dark dispenser bay,
    on or by a wall about a metre ahead). Both are a step from bright above to dark below
    in the lower half, but a floor-wall step is the ratio of two surfaces under the same
    light, while a lit face gives its own: a column whose step is ``face_step`` or more
    *and* whose upper half is one surface (log grey within ``face_range`` from its least
    to its most: a face filling the view, where a far corridor shows its end wall,
    ceiling and lights there) counts no floor. Rendered looks: a lit box 0.7-1.3 m ahead
    stepped 1.0-1.5 with an upper half within 0.08; 261 looks into real branches of seven
    worlds stepped at most 0.71 with upper halves spanning 0.13 or more.

    ``half`` (twelfth session): the larger of the means over the left and the right half
    of the columns instead of the mean over all of them: a look standing off a branch's
    centre line has the branch's near side wall across one half of its view (hotel's X,
    looked into 0.2 m inside the south branch's west wall: five columns 5 rows, three
    1-2, a mean of 4.0), while a wall facing the look fills both halves.

    ``weak_step`` (log grey, None: off; thirteenth session) also takes a column whose
    strongest step is under ``min_step`` but ``weak_step`` or more as floor when that
    step lies ``weak_rows`` or more up: the foot of a far wall (3 m or more ahead), which
    a light floor and the distance leave a small step, where a near wall's foot is low in
    the image and steps strongly. Re-rendered at the squares of eleven worlds (each arm's
    approach, -1.2..+0.4 m from the centre, 0 and +-0.25 m off the centre-line; main
    30d5662's tuned and older worlds and count13-xhall): of 1920 poses where the corridor
    goes on, the plain reading put 1855 above 2.5 rows (annex-2 s0's T 4 m before a corner
    read 2.5, dropped as a corner, uncounted), 1910 with 0.14 and 4 rows, 1919 with 0.10;
    none of the 1200 poses facing a wall changed its verdict with either.
    """
    a = np.asarray(img, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] < width + 2 or a.shape[0] < 4:
        raise ValueError(f"floor_ahead needs a 2-D image wider than its columns, got {a.shape}")
    h, w = a.shape
    c0 = (w - width) // 2
    lg = np.log(a[:, c0:c0 + width] + LOG_OFFSET)
    rows, ok, step = _boundary_rows(lg[h // 2:], min_step)
    if weak_step is not None:  # a far wall's foot: a small step high in the column
        ok |= (step >= weak_step) & (rows >= weak_rows)
    face = np.zeros_like(ok)
    if face_step is not None:  # a lit face's lower edge: no floor (nor far floor)
        upper = lg[:h // 2]
        face = (step >= face_step) & (upper.max(axis=0) - upper.min(axis=0) < face_range)
        ok &= ~face
    far = np.zeros_like(ok)
    if far_rows is not None:
        far = ~ok & ~face & (lg[:h // 2].mean(axis=0) - lg[h // 2:].mean(axis=0) >= min_step)
    if not ok.any() and not far.any() and not face.any():
        return math.nan
    # a column without a step shows wall down to the bottom row (a wall closer than the
    # bottom row's floor point): no floor. Averaging only the columns with floor read a
    # corridor open ahead when half the view was the corner of an opening 1 m away.
    per_col = np.where(ok, rows, np.where(far, far_rows or 0.0, 0.0))
    if half:
        k = per_col.size // 2
        return float(max(per_col[:k].mean(), per_col[k:].mean()))
    return float(per_col.mean())
