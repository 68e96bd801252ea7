"""The robot's heading relative to the corridor axis, seen in one 32x24 frame.

A percept: pure computation on a frame, beside :mod:`lowres_nav.saliency` (the map's
reading of recorded run folders is :mod:`lowres_nav.mapping.view_heading`).

The ceiling lights of a corridor hang in rows parallel to its axis (a centre row,
two rows, or a row beside the centre). A pinhole camera images every line parallel
to the axis as a line through one point, the axis's vanishing point, which lies on
the horizon row ``cy + f tan(tilt)`` (``tilt`` > 0 looks up; the simulator's pinhole
is tilted by shifting its principal point, so vertical edges stay vertical) and in the
column ``cx + f tan(phi)``, where ``phi`` is the robot's heading minus the axis (rad,
> 0 turned left, ROS REP 103: the scene then moves right in the image; a camera truly
pitched by ``tilt`` divides by ``cos(tilt)``, 2 % at 12 degrees, not modelled).
The vanishing column does not depend on where across the corridor the robot is:
that only changes the line's slope. The mean column of the light pixels, which
the navigator centres on, depends on both (a robot 0.13 m off the centre line and
turned 1.5 degrees toward it sees its lights in the middle), so it cannot tell the
heading from the lateral offset; the line through the light pixels can.

:func:`light_line_heading`: the light pixels of one frame (the navigator's own
peak-light detector, default configuration; the lights it keeps, each with all its
pixels: see the comment on its outward test in the code); every two of them define a line and the
column where it crosses the horizon row; the vanishing column is where those crossings
are densest (:func:`line_heading`: pairs within one row of lights all cross there,
pairs across two rows, or with a crossing corridor's light, anywhere), and
``phi = atan((column - cx) / f)``. NaN when the pixels give no such spot (one light
alone, lights all in one image row). A fisheye bends the rows of lights: its light
pixels are first mapped to a level pinhole (:func:`fisheye_to_level`), where they are
straight again.
"""

from __future__ import annotations

import math

import numpy as np

from . import metrics
from .config import NavigatorConfig

DEFAULT_HFOV_DEG = 64.0


def light_params(cfg: NavigatorConfig | None = None) -> dict:
    """The navigator's peak-light detector settings (as it passes them to
    :func:`lowres_nav.metrics.peak_lights`)."""
    return (cfg if cfg is not None else NavigatorConfig()).peak_light_params()


def camera_geometry(width: int, height: int, hfov_deg: float, tilt_deg: float
                    ) -> tuple[float, float, float, float]:
    """(f px, cx px, cy px, horizon row px) of a pinhole camera with square pixels."""
    f = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
    cx, cy = 0.5 * (width - 1), 0.5 * (height - 1)
    return f, cx, cy, cy + f * math.tan(math.radians(tilt_deg))


def line_heading(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, *, f: float,
                 cx: float, horizon_row: float, min_pixels: int = 3, min_rows: int = 2,
                 min_pairs: int = 1, bandwidth_px: float = 0.3, window_px: float = 0.6,
                 max_offset_px: float | None = None, anchor=None, rectify=None) -> float:
    """Heading (rad) from the pixels of lines parallel to the corridor axis (see the
    module docstring); NaN when the pixels do not give one.

    The pixels are first merged into runs of adjacent columns within a row (a troffer's
    width is then one point per row). Every two runs at least ``min_rows`` rows apart
    define a line and the column where
    it crosses the horizon row; two pixels of one row of lights put it at the vanishing
    column, a pair from two rows (two rows of troffers) or with a crossing corridor's
    light anywhere. The vanishing column is the densest spot of those crossings (a
    histogram smoothed by ``bandwidth_px``, each pair weighted by its pixels' strengths
    and its row span), refined to the weighted mean of the crossings within
    ``window_px`` of it; fewer than ``min_pairs`` pairs in all gives NaN. ``anchor``
    (booleans, one per pixel): only the runs holding an anchor pixel count. ``rectify``:
    a function mapping the runs' (rows, cols) to the image of a pinhole (a fisheye's
    pixels, :func:`fisheye_to_level`), applied after the runs are merged on the pixel grid;
    ``f``, ``cx`` and ``horizon_row`` are then that pinhole's."""
    rows = np.asarray(rows, dtype=float)
    cols = np.asarray(cols, dtype=float)
    w = np.asarray(weights, dtype=float)
    if rows.size < min_pixels or not np.all(w > 0):
        return math.nan
    rows, cols, w = _row_runs(rows, cols, w, anchor)
    if rectify is not None:
        rows, cols = rectify(rows, cols)
        ok = np.isfinite(rows) & np.isfinite(cols)
        rows, cols, w = rows[ok], cols[ok], w[ok]
    if rows.size < 2:
        return math.nan
    i, j = np.triu_indices(rows.size, 1)
    dr = rows[j] - rows[i]
    ok = np.abs(dr) >= min_rows
    if ok.sum() < min_pairs:
        return math.nan
    i, j, dr = i[ok], j[ok], dr[ok]
    cross = cols[i] + (cols[j] - cols[i]) * (horizon_row - rows[i]) / dr - cx
    pw = w[i] * w[j] * np.abs(dr)
    span = max_offset_px if max_offset_px is not None else f * math.tan(math.radians(30.0))
    inside = np.abs(cross) <= span
    if inside.sum() < min_pairs:
        return math.nan
    cross, pw = cross[inside], pw[inside]
    near = densest_crossings(cross, pw, span, bandwidth_px, window_px)
    if near.sum() < min_pairs:
        return math.nan
    vp = float(np.average(cross[near], weights=pw[near]))
    return math.atan(vp / f)


def densest_crossings(cross: np.ndarray, weights: np.ndarray, span: float,
                      bandwidth_px: float, window_px: float) -> np.ndarray:
    """Where lines cross the horizon row most densely: the crossings ``cross`` (px from the
    principal column, all within ``+-span``) weighted by ``weights`` are binned at a third
    of ``bandwidth_px``, smoothed with a Gaussian of that width (px), and the mask of the
    crossings within ``window_px`` of the peak is returned (shared by the light-row and
    the event-edge headings)."""
    step = bandwidth_px / 3.0
    edges = np.arange(-span, span + step, step)
    hist, _ = np.histogram(cross, bins=edges, weights=weights)
    k = np.arange(-9, 10) * step
    smooth = np.convolve(hist, np.exp(-0.5 * (k / bandwidth_px) ** 2), mode="same")
    peak = 0.5 * (edges[:-1] + edges[1:])[int(np.argmax(smooth))]
    return np.abs(cross - peak) <= window_px


def _row_runs(rows, cols, w, anchor=None):
    """Pixels merged into runs of adjacent columns within one row: (row, strength-weighted
    mean column, summed strength) per run, only the runs holding an ``anchor`` pixel
    when given. A light wider than a pixel (a troffer) is then one point per row, on the
    line its centre follows."""
    order = np.lexsort((cols, rows))
    rows, cols, w = rows[order], cols[order], w[order]
    start = np.concatenate(([True], (np.diff(rows) != 0) | (np.diff(cols) > 1.5)))
    g = np.cumsum(start) - 1
    sw = np.bincount(g, weights=w)
    out = rows[start], np.bincount(g, weights=w * cols) / sw, sw
    if anchor is None:
        return out
    ok = np.bincount(g, weights=np.asarray(anchor, dtype=float)[order]) > 0
    return tuple(a[ok] for a in out)


def fisheye_geometry(width: int, height: int, hfov_deg: float, k1: float, k2: float
                     ) -> tuple[float, float, float]:
    """(f px per rad of distorted angle, cx px, cy px) of a Kannala-Brandt fisheye
    (``r = f theta (1 + k1 theta^2 + k2 theta^4)``) whose ``hfov_deg`` spans ``width``."""
    half = math.radians(hfov_deg) / 2.0
    f = 0.5 * width / (half * (1.0 + k1 * half ** 2 + k2 * half ** 4))
    return f, 0.5 * (width - 1), 0.5 * (height - 1)


def fisheye_to_level(rows, cols, *, width: int, height: int, hfov_deg: float, tilt_deg: float,
                     k1: float, k2: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Image points (rows, cols px) of a fisheye pitched up by ``tilt_deg`` -> the same
    directions in a level pinhole with its principal point at (0, 0) and the fisheye's
    focal length ``f`` (returned third, px), so pixel-sized tolerances keep their size
    near the image centre. Lines parallel to the floor and to the corridor's axis are
    straight there and meet on row 0 (the horizon) in column ``f tan(phi)``."""
    f, cx, cy = fisheye_geometry(width, height, hfov_deg, k1, k2)
    du = np.asarray(cols, dtype=float) - cx
    dv = np.asarray(rows, dtype=float) - cy
    r = np.hypot(du, dv)
    theta_d = r / f
    theta = theta_d.copy()
    for _ in range(20):  # Newton on theta (1 + k1 theta^2 + k2 theta^4) = theta_d
        t2 = theta * theta
        theta -= ((theta * (1 + k1 * t2 + k2 * t2 * t2) - theta_d)
                  / (1 + 3 * k1 * t2 + 5 * k2 * t2 * t2))
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(r > 0, np.sin(theta) / r, 0.0)
    fwd, left, up = np.cos(theta), -s * du, -s * dv  # camera frame: x forward, y left, z up
    c, sn = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    fwd, up = c * fwd - sn * up, sn * fwd + c * up  # pitched up by the tilt: the robot frame
    with np.errstate(invalid="ignore", divide="ignore"):
        return -f * up / fwd, -f * left / fwd, f


def light_line_heading(img: np.ndarray, *, hfov_deg: float = 64.0, tilt_deg: float = 0.0,
                       params: dict | None = None, lens: str = "pinhole", k1: float = 0.0,
                       k2: float = 0.0, **kw) -> float:
    """Heading of the robot relative to the lights' rows (rad, > 0 turned left) in one
    frame of any size (downsampled to 32x24 as the navigator does); NaN when not seen.

    ``lens``: ``pinhole`` (tilted by a principal-point shift, as the simulator's webcam)
    or ``fisheye`` (Kannala-Brandt ``k1``, ``k2``, truly pitched up by ``tilt_deg``, as
    the simulator's wide profile): its light pixels are first mapped into a level pinhole
    (:func:`fisheye_to_level`), where the lights' rows are straight again."""
    small = metrics.downsample(img)
    h, w = small.shape[:2]
    if lens == "fisheye":
        f_fish, _, cy = fisheye_geometry(w, h, hfov_deg, k1, k2)
        t = math.radians(tilt_deg)
        horizon = cy + f_fish * t * (1.0 + k1 * t * t + k2 * t ** 4)
    elif lens == "pinhole":
        f, cx, _, horizon = camera_geometry(w, h, hfov_deg, tilt_deg)
    else:
        raise ValueError(f"lens must be pinhole or fisheye, got {lens!r}")
    # the lights' top triangle reaching down to the horizon row: the navigator's, with its
    # apex at the image centre, cuts off the far lights as soon as the view turns a degree
    # or two away from the axis (their vanishing point moves sideways, under the apex)
    apex = min(h - 1, max(h // 2, int(math.ceil(horizon))))
    params = params if params is not None else light_params()
    lights, _, _ = metrics.peak_lights(small, apex=apex, **params)
    if lights.size == 0:
        return math.nan
    # the outward test tells a light from a wall's scallop, but it also drops the inner
    # pixels of a light three or more pixels wide, which moves the light outward (on
    # rendered frames 0.5 m off the centre line that made the seen heading 4.7 degrees
    # per metre of offset wrong, 0.2 without it): the pixels come from the detector
    # without it, and only the runs holding a pixel it kept count
    keep, weight, _ = metrics.peak_lights(small, apex=apex, **{**params, "outward_px": 0})
    anchor = np.isin(keep, lights)
    if lens == "fisheye":
        def level(rows, cols):
            r, c, _ = fisheye_to_level(rows, cols, width=w, height=h, hfov_deg=hfov_deg,
                                       tilt_deg=tilt_deg, k1=k1, k2=k2)
            return r, c

        return line_heading(keep // w, keep % w, weight, f=f_fish, cx=0.0, horizon_row=0.0,
                            anchor=anchor, rectify=level, **kw)
    return line_heading(keep // w, keep % w, weight, f=f, cx=cx, horizon_row=horizon,
                        anchor=anchor, **kw)
