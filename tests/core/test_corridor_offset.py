"""The percept: the robot's lateral offset in the corridor and the floor-wall lines'
vanishing column, on constructed images and on rendered frames of known pose (the truth
is the corridor's walls and the pose the frame was rendered at)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav import metrics
from lowres_nav.corridor_offset import corridor_offset, floor_wall_points

F = 16.0 / math.tan(math.radians(32.0))  # px, the 64 deg lens at 32 columns


def _drawn(vp_col=15.5, vp_row=17.0, slope_left=0.4, slope_right=0.4):
    """A 24x32 image: bright walls above two floor-wall lines through (vp_row, vp_col)
    falling ``slope_*`` rows per column toward each side, a dark floor below them."""
    rows, cols = np.mgrid[0:24, 0:32] + 0.5
    left = vp_row + slope_left * (vp_col - cols)
    right = vp_row + slope_right * (cols - vp_col)
    floor = rows > np.where(cols < vp_col, left, right)
    return np.where(floor, 60, 130).astype(np.uint8)


def test_equal_slopes_are_the_centre_line_and_unequal_ones_an_offset():
    assert corridor_offset(_drawn()).offset == pytest.approx(0.0, abs=0.05)
    # the left line steeper: the left wall is nearer, the robot left of the centre line
    o = corridor_offset(_drawn(slope_left=0.6, slope_right=0.2))
    assert o.offset == pytest.approx(0.5, abs=0.1)  # d_l / d_r = 1 / 3: a quarter of the width
    assert corridor_offset(_drawn(slope_left=0.2, slope_right=0.6)).offset == \
        pytest.approx(-0.5, abs=0.1)


def test_the_vanishing_column_follows_the_lines():
    o = corridor_offset(_drawn(vp_col=20.0))
    assert o.vp_col == pytest.approx(20.0, abs=0.6)
    assert o.vp_row == pytest.approx(17.0, abs=0.6)


def test_no_lines_no_offset():
    assert not corridor_offset(np.full((24, 32), 100, np.uint8)).seen
    # a wall close ahead: one level boundary across the whole width
    img = np.full((24, 32), 130, np.uint8)
    img[20:] = 60
    assert not corridor_offset(img).seen
    # an opening on one side: only the right line
    img = _drawn()
    img[:, :14] = 60
    assert not corridor_offset(img).seen


def test_floor_wall_points_are_the_drop_to_the_floor():
    rows, ok = floor_wall_points(_drawn())
    assert ok[0] and ok[31]
    assert rows[0] == pytest.approx(17.0 + 0.4 * 15.0, abs=1.0)
    with pytest.raises(ValueError):
        floor_wall_points(np.zeros(5))


def _corridor(width: float):
    from lowres_nav.sim.world import parse_world

    seg = {"name": "A", "start": [0.0, 0.0], "end": [30.0, 0.0], "width": width,
           "lights": [{"first_m": 1.5, "spacing_m": 2.5}]}
    return parse_world({"segments": [seg], "goal": {"distance_m": 5.0}}, "test.toml")


@pytest.mark.parametrize("width", [1.9, 2.4, 3.0])
def test_rendered_frames_give_the_offset(width):
    """Through the webcam profile, offsets -0.6..0.6 m (within the walls) and headings
    -0.3..0.3 rad. Facing along the axis the offset is within 0.2 m of the truth; turned
    up to 0.15 rad it still orders the offsets (it is biased toward the side the robot
    faces, about 1 m per rad in a 2.4 m corridor: steering on it only adds to the
    heading's gain) and the vanishing column gives the heading within 0.08 rad; turned
    0.3 rad, one line is mostly out of view and most poses give nothing."""
    from lowres_nav.sim.render import Renderer

    half = width / 2.0
    r = Renderer(_corridor(width), "webcam", seed=1)
    ys = [y for y in (-0.6, -0.3, 0.0, 0.3, 0.6) if abs(y) <= half - 0.3]
    for phi in (-0.15, 0.0, 0.15):
        got = []
        for y in ys:
            for _ in range(4):  # the auto-exposure settles
                frame = r.render(5.0, y, phi, 0.0, 0.0)
            o = corridor_offset(metrics.downsample(frame))
            assert o.seen, (width, y, phi)
            assert math.atan((o.vp_col - 15.5) / F) == pytest.approx(phi, abs=0.08)
            got.append(o.offset * half)
        err = np.abs(np.subtract(got, ys))
        assert np.all(np.diff(got) > 0), (phi, got)
        assert err.max() <= (0.2 if phi == 0.0 else 0.4), (phi, got)
