"""The robot's heading relative to the corridor axis, seen in one 32x24 event frame.

A percept (made for event frames), beside :mod:`lowres_nav.vanishing` (which finds the
vanishing point of the rows of ceiling lights in camera frames). Event frames show
lights poorly once they have passed, but they show every edge of the corridor well: the
ceiling-wall and floor-wall edges, the skirting, a handrail. Those lines are parallel
to the corridor's axis, so a pinhole images all of them as lines through one point,
the axis's vanishing point, on the horizon row ``cy + f tan(tilt)`` (the simulator's
pinhole is tilted by a principal-point shift) in column ``cx + f tan(phi)``; ``phi``
is the robot's heading minus the axis (rad, > 0 turned left, REP 103). The column does
not depend on where across the corridor the robot stands.

:func:`edge_heading`: the image gradient (3x3 Sobel, grey levels per px) of the frame;
every pixel whose gradient is strong (the ``top`` fraction of the frame, at least
``min_grad`` grey levels per px) and whose edge runs diagonally (between ``min_angle_deg``
and ``90 - min_angle_deg`` from the vertical: vertical door frames and horizontal
end-wall edges are not axis lines, and an almost horizontal line's crossing is
ill-conditioned) gives the line along its edge and the column where that line
crosses the horizon row. Each edge pixel is weighted by its gradient. The vanishing
column is the densest spot of the crossings (a histogram smoothed by
``bandwidth_px``), refined to their weighted mean within ``window_px``. One straight
edge alone puts all its crossings at one column wherever it points, so the support
near the peak must come from lines of both slopes (the left and the right walls'
edges), each at least ``min_side_fraction`` of it, and hold at least
``min_support`` of all the weight; else NaN.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .vanishing import camera_geometry, densest_crossings

DEFAULT_HFOV_DEG = 64.0
DEFAULT_TILT_DEG = 12.0


def edge_heading(img: np.ndarray, *, hfov_deg: float = DEFAULT_HFOV_DEG,
                 tilt_deg: float = DEFAULT_TILT_DEG, top: float = 0.2,
                 min_grad: float = 40.0, min_angle_deg: float = 15.0,
                 min_row_gap_px: float = 2.0, bandwidth_px: float = 0.6,
                 window_px: float = 1.5, max_offset_px: float | None = None,
                 min_support: float = 0.25, min_side_fraction: float = 0.2,
                 min_side_pixels: int = 1, max_level_fraction: float = 0.5) -> float:
    """Heading (rad, > 0 turned left of the axis) from the axis-parallel edges of a
    24x32 grey frame (module docstring); NaN when the frame does not give one.

    ``min_row_gap_px``: pixels closer than this to the horizon row are skipped (their
    line's crossing is an extrapolation over less than a pixel's height)."""
    a = np.asarray(img, dtype=np.float32)
    h, w = a.shape[:2]
    f, cx, _, horizon = camera_geometry(w, h, hfov_deg, tilt_deg)
    gx = cv2.Sobel(a, cv2.CV_32F, 1, 0, ksize=3) / 8.0  # grey levels per px
    gy = cv2.Sobel(a, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    # the border rows and columns see the replicated edge: no gradient there
    gx[[0, -1], :] = gx[:, [0, -1]] = 0.0
    gy[[0, -1], :] = gy[:, [0, -1]] = 0.0
    mag = np.hypot(gx, gy)
    floor = max(min_grad, float(np.quantile(mag, 1.0 - top)))
    rows, cols = np.nonzero(mag >= floor)
    if rows.size < 4:
        return math.nan
    gxs, gys, m = gx[rows, cols], gy[rows, cols], mag[rows, cols]
    # the edge runs along (dc, dr) = (-gy, gx); its angle from the vertical
    dc, dr = -gys / m, gxs / m
    sin_min = math.sin(math.radians(min_angle_deg))
    diagonal = (np.abs(dc) >= sin_min) & (np.abs(dr) >= sin_min)
    if float(m[np.abs(dr) < sin_min].sum()) > max_level_fraction * float(m.sum()):
        return math.nan
    far = np.abs(horizon - rows) >= min_row_gap_px
    ok = diagonal & far
    if ok.sum() < 4:
        return math.nan
    rows, cols, dc, dr, m = rows[ok], cols[ok], dc[ok], dr[ok], m[ok]
    cross = cols + dc * (horizon - rows) / dr - cx
    slope = np.sign(dc * dr)  # the image's left and right walls' edges lean opposite ways
    span = max_offset_px if max_offset_px is not None else f * math.tan(math.radians(30.0))
    inside = np.abs(cross) <= span
    if inside.sum() < 4:
        return math.nan
    cross, slope, m = cross[inside], slope[inside], m[inside]
    near = densest_crossings(cross, m, span, bandwidth_px, window_px)
    support = float(m[near].sum())
    if support < min_support * float(m.sum()):
        return math.nan
    for side in (-1.0, 1.0):
        mine = near & (slope == side)
        if float(m[mine].sum()) < min_side_fraction * support or mine.sum() < min_side_pixels:
            return math.nan
    vp = float(np.average(cross[near], weights=m[near]))
    return math.atan(vp / f)
