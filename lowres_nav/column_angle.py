"""The angle of a vanishing column: one spelling for the navigator, the follower and the map.

A line on the floor or the ceiling parallel to a corridor's axis is imaged through a point
on the horizon row (the axis's vanishing point) whatever the robot's lateral offset. Its
column tells the robot's heading relative to the axis. Three places turn such a column into
an angle today, each its own way: the navigator's wall centring (``Navigator._wall_column``
shifts the column by ``f * omega * dt`` for the turn since the last frame), the follower's
junction hold (``Follower._vp_angle``: ``atan((col - cx) / f)``, no tilt) and the map's
walls' view (:func:`lowres_nav.mapping.view_heading.wall_headings`: with the camera's
upward tilt and a fisheye lens). :func:`column_angle` is that conversion once, for a
pinhole pitched up by ``tilt_deg`` and for the fisheye of the ``wide`` profile; at the
default tilt (6 degrees) the tilt changes the angle by 0.5 % (``cos(tilt)``), so the
follower's spelling is the pinhole one at tilt 0.
"""

from __future__ import annotations

import math

import numpy as np

from .metrics import HEIGHT, WIDTH
from .vanishing import camera_geometry, fisheye_geometry, fisheye_to_level


def column_angle(col, *, hfov_deg: float, tilt_deg: float = 0.0, lens: str = "pinhole",
                 k1: float = 0.0, k2: float = 0.0, width: int = WIDTH,
                 height: int = HEIGHT):
    """The robot's heading minus the direction whose vanishing point is in column ``col``
    (px of a ``width`` x ``height`` image, 0 = left edge; a float or an array; NaN stays
    NaN), rad: > 0 when the column is right of the centre (the robot faces left of that
    direction). A pinhole pitched up by ``tilt_deg`` images a level direction ``phi`` to
    the robot's right in column ``cx + f tan(phi) / cos(tilt)`` of the horizon row; a
    fisheye's (Kannala-Brandt ``k1``, ``k2``) column on its horizon row is first mapped
    to a level pinhole of the same focal length
    (:func:`lowres_nav.vanishing.fisheye_to_level`). Returns a float for a scalar
    ``col``."""
    c = np.asarray(col, dtype=float)
    if lens == "fisheye":
        f, _, cy = fisheye_geometry(width, height, hfov_deg, k1, k2)
        t = math.radians(tilt_deg)
        horizon = cy + f * t * (1.0 + k1 * t * t + k2 * t ** 4)
        _, x, fl = fisheye_to_level(np.full(c.shape, horizon), c, width=width, height=height,
                                    hfov_deg=hfov_deg, tilt_deg=tilt_deg, k1=k1, k2=k2)
        out = np.arctan2(x, fl)
    elif lens == "pinhole":
        f, cx, _, _ = camera_geometry(width, height, hfov_deg, tilt_deg)
        out = np.arctan((c - cx) * math.cos(math.radians(tilt_deg)) / f)
    else:
        raise ValueError(f"unknown lens {lens!r} (pinhole or fisheye)")
    return float(out) if np.ndim(col) == 0 else out
