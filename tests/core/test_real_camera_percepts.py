"""The percepts that must hold on real cameras: peak lights and the FOE time to contact.

Constructed 32x24 frames with known answers, plus the shared real sequences (skipped with the
reason when ../shared/data is absent).
"""

import csv
import math

import cv2
import numpy as np
import pytest

import lowres_nav
from lowres_nav import metrics

from ..conftest import REPO, shared_data_or_skip

TRI = metrics.top_triangle_mask()


def corridor(ceiling=90, wall=120, floor=60):
    """A plain 24x32 corridor-like frame: ceiling on top, walls at the sides, floor below."""
    img = np.full((24, 32), ceiling, np.uint8)
    img[12:] = floor
    img[:, :6] = wall
    img[:, 26:] = wall
    return img


# ------------------------------------------------------------------ peak lights
def test_a_small_light_below_any_fixed_threshold_is_found():
    img = corridor()
    img[3, 15] = 170  # a downlight averaged with its surround: far below 230
    img[6, 16] = 150
    n, col = metrics.peak_light_stats(img)
    assert n == 2 and col == pytest.approx((15 * 60 + 16 * 40) / 100)  # weights above 170 - 60
    assert metrics.ceiling_light_stats(img, 230)[0] == 0  # the 2008 test sees nothing


def test_white_walls_brighter_than_the_lights_are_not_lights():
    img = corridor(wall=250)  # white walls, brighter than the light, in the triangle's corners
    img[4, 14:16] = 180
    mask, level = metrics.peak_light_mask(img)
    assert set(zip(*np.nonzero(mask))) == {(4, 14), (4, 15)}
    assert level == pytest.approx(120)


@pytest.mark.parametrize("gain", [0.6, 1.0, 1.4])
def test_lights_survive_an_exposure_change(gain):
    img = corridor()
    img[2, 20] = img[3, 20] = 175
    scaled = np.clip(img.astype(np.float32) * gain, 0, 255).astype(np.uint8)
    n, col = metrics.peak_light_stats(scaled)
    assert n == 2 and col == pytest.approx(20.0)


def test_a_lit_box_reaching_below_the_centre_is_rejected():
    img = corridor()
    img[4:20, 8:13] = 240  # a vending machine: wide, bright from above the centre to the floor
    img[2, 22] = 200  # and a real light elsewhere
    n, col = metrics.peak_light_stats(img)
    assert n == 1 and col == pytest.approx(22.0)
    n_plain, _ = metrics.peak_light_stats(img, reject_low=False, streak_rows=0)
    assert n_plain > 1


def test_sky_filling_the_top_is_not_a_light():
    img = corridor()
    img[:9] = 255  # a saturated band wider than any light
    img[9:20, :] = np.maximum(img[9:20, :], 200)  # bright all the way down
    assert metrics.peak_light_stats(img)[0] == 0


def test_only_lights_near_the_brightest_count():
    img = corridor(floor=20)
    img[2, 10] = 250
    img[5, 22] = 150  # 100 levels below the brightest: a poster corner, not a light
    n, col = metrics.peak_light_stats(img)
    assert n == 1 and col == pytest.approx(10.0)
    n_wide, _ = metrics.peak_light_stats(img, spread=120)
    assert n_wide == 2


def test_white_walls_filling_most_of_the_triangle_leave_the_ceiling_level_on_the_ceiling():
    img = np.full((24, 32), 90, np.uint8)
    img[12:] = 60
    img[:, :12] = img[:, 20:] = 200  # a narrow corridor's white walls: most of the triangle
    img[3, 15] = img[3, 16] = 175
    assert np.median(img[TRI]) == 200  # the triangle's median is wall...
    assert metrics.peak_light_stats(img, ceiling_quantile=0.5) == (0, None)  # ...hiding the light
    n, col = metrics.peak_light_stats(img, ceiling_quantile=0.25)
    assert n == 2 and col == pytest.approx(15.5)


def test_a_bright_spot_beside_a_lit_wall_is_wall_not_light():
    img = corridor(ceiling=90, wall=170)  # walls in columns 0-5 and 26-31
    img[2, 8] = 210  # glare where the ceiling meets the wall, 3 px in from it
    img[3, 15] = img[3, 16] = 200  # the real light
    n_off, col_off = metrics.peak_light_stats(img, outward_px=0)
    assert n_off == 3 and col_off < 15  # the glare pulls the column toward the wall
    n, col = metrics.peak_light_stats(img, outward_px=3)
    assert n == 2 and col == pytest.approx(15.5)


def test_blank_frame_has_no_lights():
    assert metrics.peak_light_stats(np.full((24, 32), 128, np.uint8)) == (0, None)
    assert metrics.peak_light_stats(np.zeros((24, 32), np.uint8)) == (0, None)


# ------------------------------------------------------ time to contact, FOE unknown
def _texture(rng, size=1600, cells=25, blur=47):
    """Smooth random texture, blobs a few pixels wide at 32x24 (as in test_metrics), large
    enough to fill the view wherever the FOE is put."""
    tex = rng.random((cells, cells)).astype(np.float32)
    tex = cv2.resize(tex, (size, size), interpolation=cv2.INTER_CUBIC)
    tex = cv2.GaussianBlur(tex, (0, 0), blur)
    tex -= tex.min()
    return tex / tex.max() * 200 + 25


def _view(tex, distance, foe=(159.5, 119.5), shift_px=0.0, gain=1.0, focal=300.0):
    """320x240 view of a fronto-parallel plane at ``distance`` m whose point straight ahead
    (the FOE of a motion along the optical axis) appears at ``foe``; ``shift_px`` adds a
    sideways image shift (a yaw), ``gain`` an exposure change."""
    scale = focal / distance / 400.0
    cx, cy = (tex.shape[1] - 1) / 2.0, (tex.shape[0] - 1) / 2.0
    m = np.array([[scale, 0, foe[0] + shift_px - scale * cx],
                  [0, scale, foe[1] - scale * cy]], np.float32)
    img = cv2.warpAffine(tex, m, (320, 240), flags=cv2.INTER_LINEAR) * gain
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("true_ttc", [10, 20, 40])
@pytest.mark.parametrize("foe", [(159.5, 119.5), (159.5, 175.0), (110.0, 150.0)],
                         ids=["centre", "tilted", "off-centre"])
def test_foe_ttc_on_an_approached_plane(rng, true_ttc, foe):
    tex = _texture(rng)
    z0, dz = 2.0, 2.0 / true_ttc
    prev = lowres_nav.downsample(_view(tex, z0, foe))
    cur = lowres_nav.downsample(_view(tex, z0 - dz, foe))
    tau, fx, fy = metrics.time_to_contact_foe(prev, cur)
    expect = (z0 - dz / 2) / dz
    assert tau == pytest.approx(expect, rel=0.15)
    # where the motion points, in 32x24 px from the image centre
    assert fx == pytest.approx((foe[0] - 159.5) / 10, abs=1.0)
    assert fy == pytest.approx((foe[1] - 119.5) / 10, abs=1.0)
    assert metrics.time_to_contact_foe(cur, prev)[0] < 0


def test_foe_ttc_ignores_an_exposure_step(rng):
    tex = _texture(rng)
    prev = lowres_nav.downsample(_view(tex, 2.0))
    cur = lowres_nav.downsample(_view(tex, 2.0, gain=1.15))  # same place, brighter
    assert abs(metrics.time_to_contact_foe(prev, cur)[0]) > 200  # no approach read
    assert abs(metrics.time_to_contact_foe(prev, cur, gain=False)[0]) < 200


def test_foe_ttc_of_a_pure_sideways_shift_is_large(rng):
    tex = _texture(rng)
    prev = lowres_nav.downsample(_view(tex, 2.0))
    cur = lowres_nav.downsample(_view(tex, 2.0, shift_px=4.0))  # a yaw, no approach
    assert abs(metrics.time_to_contact_foe(prev, cur)[0]) > 100


def test_foe_ttc_of_constant_frames_is_inf():
    img = np.full((24, 32), 128, np.uint8)
    tau, fx, fy = metrics.time_to_contact_foe(img, img)
    assert tau == math.inf and math.isnan(fx) and math.isnan(fy)


# ------------------------------------------------------------ shared real frames
def _labels():
    with open(REPO / "benchmarks" / "real_corridors" / "labels.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("seq", ["himax_corridor_test2", "pulp_gapflow_corridor",
                                 "rtabmap_udes_corridor_loop"])
def test_lights_found_on_real_frames(seq):
    """Most labelled ceiling lights found, at the labelled column (see the benchmark's labels);
    the 2008 fixed threshold found 5/27, 1/9 and 55/73 of them."""
    folder = shared_data_or_skip(seq)
    found = labelled = near = 0
    for row in _labels():
        if row["sequence"] != seq or row["light"] != "1":
            continue
        img = cv2.imread(str(folder / row["frame"]), cv2.IMREAD_UNCHANGED)
        n, col = metrics.peak_light_stats(lowres_nav.downsample(img))
        labelled += 1
        if n:
            found += 1
            near += abs(col - float(row["light_col_px"])) <= 2.0
    assert found >= 0.85 * labelled
    assert near >= 0.85 * found
