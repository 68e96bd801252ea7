"""Side-opening percept: is there a corridor opening to the left or right?

A pure function of one 24x32 working image, in the style of :mod:`lowres_nav.metrics`.

Down a corridor, the outer columns of a camera near the floor see the side wall
close by, and the wall meets the floor low in the image: only the last one or two
rows of the outer columns show floor. Where a side corridor opens, the outer
columns look through the opening at the far wall of the side corridor, two or
more metres further away, so the floor-wall boundary there rises by one to four
rows. (A dark door, by contrast, darkens the outer columns from the floor far
up: it makes the floor look 7 or more rows high in some column, and that side
reads NaN.)

:func:`floor_rows` measures, per side, how many rows up from the bottom the
outer columns show floor: for each column of the strip, the count of contiguous
rows from the bottom that are darker than the midpoint between that side's floor
level (median of the strip's bottom row) and its wall level (median of the
strip's middle rows), averaged over the strip's columns (so a fraction of a row). It needs the floor
darker than the walls by ``min_contrast`` grey levels (every network world and
most buildings); otherwise that side is NaN.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["floor_ahead", "floor_rows"]


def floor_rows(img: np.ndarray, strip: int = 5, min_contrast: float = 20.0,
               top_row: int | None = None, door_rows: int = 7) -> tuple[float, float]:
    """(left, right): rows of floor seen at the bottom of the outer ``strip`` columns.

    ``img`` is a grey image (the 24x32 working image); only rows from ``top_row``
    (default: the middle row) down are searched. A side is NaN when its floor is
    not darker than its wall by ``min_contrast`` grey levels, or when any of its
    columns shows ``door_rows`` or more dark rows (a dark door or object from the
    floor up: no clean view of where the wall meets the floor).
    """
    a = np.asarray(img, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] < 2 * strip + 2 or a.shape[0] < 4:
        raise ValueError(f"floor_rows needs a 2-D image wider than two strips, got {a.shape}")
    h = a.shape[0]
    r0 = h // 2 if top_row is None else int(top_row)
    out = []
    for cols in (slice(0, strip), slice(a.shape[1] - strip, a.shape[1])):
        side = a[:, cols]
        floor = float(np.median(side[-1]))
        wall = float(np.median(side[max(0, r0 - h // 4): r0 + h // 8]))
        if wall - floor < min_contrast:
            out.append(math.nan)
            continue
        dark = side[r0:][::-1] < 0.5 * (floor + wall)  # rows from the bottom up
        n = dark.shape[0]
        # contiguous dark rows from the bottom: the first bright row's index (all dark: n)
        first_bright = np.where(dark.all(axis=0), n, np.argmin(dark, axis=0))
        out.append(math.nan if first_bright.max() >= door_rows else float(first_bright.mean()))
    return out[0], out[1]


def floor_ahead(img: np.ndarray, width: int = 8, strip: int = 5,
                min_contrast: float = 20.0) -> float:
    """Rows of floor seen at the bottom of the central ``width`` columns (a fraction of a
    row: the mean over the columns); NaN without ``min_contrast`` between floor and wall.

    The floor level is that of the outer ``strip`` columns' bottom row (beside the robot
    there is always floor), the wall level the median of the image's middle rows. With
    the default camera a corridor open ahead shows 4-6 rows of floor; a wall 1 m ahead
    (a corner, the cross wall of a T reached from its stem) none to one, 2 m ahead 3.
    """
    a = np.asarray(img, dtype=np.float32)
    if a.ndim != 2 or a.shape[1] < max(width, 2 * strip) + 2 or a.shape[0] < 4:
        raise ValueError(f"floor_ahead needs a 2-D image wider than its columns, got {a.shape}")
    h, w = a.shape
    floor = float(np.median(np.concatenate([a[-1, :strip], a[-1, w - strip:]])))
    wall = float(np.median(a[h // 4: h // 2 + h // 8]))
    if wall - floor < min_contrast:
        return math.nan
    c0 = (w - width) // 2
    dark = a[h // 2:, c0:c0 + width][::-1] < 0.5 * (floor + wall)
    n = dark.shape[0]
    return float(np.where(dark.all(axis=0), n, np.argmin(dark, axis=0)).mean())
