import math

import numpy as np
import pytest

from lowres_nav.column_angle import column_angle
from lowres_nav.metrics import CENTER_COL, WIDTH
from lowres_nav.vanishing import camera_geometry, fisheye_geometry


def _pinhole_column(phi, hfov_deg, tilt_deg, width=32, height=24):
    """Column (px) where a level direction ``phi`` rad to the robot's right vanishes, and
    its row, through a pinhole pitched up by ``tilt_deg``: projected from 3-D."""
    f, cx, cy, _ = camera_geometry(width, height, hfov_deg, tilt_deg)
    t = math.radians(tilt_deg)
    fwd, right, up = math.cos(phi), math.sin(phi), 0.0
    zc = fwd * math.cos(t) + up * math.sin(t)
    down = fwd * math.sin(t) - up * math.cos(t)
    return cx + f * right / zc, cy + f * down / zc


def _fisheye_column(phi, hfov_deg, tilt_deg, k1, k2, width=32, height=24):
    f, cx, cy = fisheye_geometry(width, height, hfov_deg, k1, k2)
    t = math.radians(tilt_deg)
    fwd, right = math.cos(phi), math.sin(phi)
    zc, down = fwd * math.cos(t), fwd * math.sin(t)
    theta = math.acos(zc / math.sqrt(zc * zc + right * right + down * down))
    r = f * theta * (1 + k1 * theta ** 2 + k2 * theta ** 4)
    rho = math.hypot(right, down)
    return cx + r * right / rho, cy + r * down / rho


@pytest.mark.parametrize("tilt_deg", [0.0, 6.0, 15.0])
def test_pinhole_column_gives_back_the_direction(tilt_deg):
    for phi_deg in (-20.0, -3.0, 0.0, 1.5, 12.0):
        col, row = _pinhole_column(math.radians(phi_deg), 64.0, tilt_deg)
        assert row == pytest.approx(camera_geometry(32, 24, 64.0, tilt_deg)[3])
        assert math.degrees(column_angle(col, hfov_deg=64.0, tilt_deg=tilt_deg)) == \
            pytest.approx(phi_deg, abs=1e-9)


def test_the_followers_spelling_is_the_pinhole_at_tilt_zero():
    # Follower._vp_angle: atan((col - CENTER_COL) / f), f from the field of view only
    f = WIDTH / 2.0 / math.tan(math.radians(64.0) / 2.0)
    cols = np.linspace(0.0, 31.0, 12)
    assert np.allclose(column_angle(cols, hfov_deg=64.0), np.arctan((cols - CENTER_COL) / f))
    # at the default tilt it reads 0.5 % less (cos 6 deg), not a different angle
    tilted = column_angle(cols, hfov_deg=64.0, tilt_deg=6.0)
    assert np.allclose(tilted, np.arctan((cols - CENTER_COL) * math.cos(math.radians(6.0)) / f))


def test_fisheye_column_gives_back_the_direction():
    # the wide profile's fisheye: its horizon is bent, so the mapped horizon row is exact at
    # the centre column only; within +-20 deg of it the angle is within 0.003 deg
    for phi_deg in (-20.0, -10.0, -2.0, 0.0, 3.0, 10.0, 20.0):
        col, _ = _fisheye_column(math.radians(phi_deg), 116.0, 6.0, -0.02, 0.0)
        got = math.degrees(column_angle(col, hfov_deg=116.0, tilt_deg=6.0, lens="fisheye",
                                        k1=-0.02))
        assert got == pytest.approx(phi_deg, abs=0.01)


def test_arrays_nan_and_unknown_lenses():
    out = column_angle(np.array([15.5, np.nan]), hfov_deg=64.0)
    assert out[0] == 0.0 and math.isnan(out[1])
    assert isinstance(column_angle(10.0, hfov_deg=64.0), float)
    with pytest.raises(ValueError):
        column_angle(10.0, hfov_deg=64.0, lens="spherical")
