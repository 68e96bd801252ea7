"""The learned floor-wall boundary (lowres_nav.network.floor_model): its truth from the
geometry, its features, its aggregation and the shipped model on rendered corridors."""

import math
from dataclasses import replace

import numpy as np
import pytest

from lowres_nav import metrics
from lowres_nav.network import floor_model as fm
from lowres_nav.network.follower import FollowerConfig, RouteFollower
from lowres_nav.navigator import Navigator
from lowres_nav.errors import InputError, UsageError
from lowres_nav.sim.render import Renderer
from lowres_nav.sim.world import load_world


def _expected_rows(lateral_wall_m: float, col: int, cam) -> int:
    """Floor rows at the bottom of working column ``col`` with a wall parallel to the
    robot ``lateral_wall_m`` to that side, worked out by hand: the column's ray meets the
    wall at forward distance lateral / |slope|; a row sees floor when its ray reaches the
    floor (height_m below the camera) before that distance."""
    f = 16.0 / math.tan(math.radians(cam.hfov_deg / 2))
    cy = 12.0 + f * math.tan(math.radians(cam.tilt_deg))
    lat = abs(16.0 - (col + 0.5)) / f
    d = lateral_wall_m / lat
    rows = 0
    for r in range(23, 23 - fm.MAX_ROWS, -1):
        if (r + 0.5 - cy) / f * d > cam.height_m:
            rows += 1
        else:
            break
    return rows


def test_true_rows_match_the_geometry_down_a_straight_corridor():
    w = load_world("straight")
    seg = w.segments[0]
    r = Renderer(w, camera="webcam", seed=0)
    x0, y0 = (seg.start + seg.end) / 2
    th = math.atan2(*(seg.end - seg.start)[::-1])
    off = 0.3  # metres left of the centre-line
    nx, ny = -math.sin(th), math.cos(th)
    rows = fm.true_column_rows(r, x0 + off * nx, y0 + off * ny, th)
    half = seg.width / 2
    want = [_expected_rows(half - off, c, r.camera) for c in range(fm.STRIP)]
    want += [_expected_rows(half + off, 31 - c, r.camera) for c in range(fm.STRIP)]
    assert rows.tolist() == want
    assert rows[fm.STRIP:].sum() > rows[:fm.STRIP].sum()  # the far wall shows more floor


def test_features_mirror_left_and_right():
    rng = np.random.default_rng(3)
    img = rng.integers(20, 230, (24, 32)).astype(np.uint8)
    a = fm.column_features(img)
    b = fm.column_features(img[:, ::-1].copy())
    assert a.shape == (2 * fm.STRIP, 3 * (24 - fm.ROW0) + fm.STRIP)
    np.testing.assert_allclose(a[:fm.STRIP], b[fm.STRIP:], atol=1e-6)
    np.testing.assert_allclose(a[fm.STRIP:], b[:fm.STRIP], atol=1e-6)
    with pytest.raises(ValueError):
        fm.column_features(np.zeros((48, 64), np.uint8))


def test_aggregate_follows_floor_rows_rules():
    left = [2, 3, 2, 3, 2]
    right = [0, 0, 4, 12, 3]  # two columns see no floor, one the search's top: 2 seen
    lv, rv = fm.aggregate(np.array(left + right))
    assert lv == pytest.approx(2.4)
    assert math.isnan(rv)
    assert math.isnan(fm.aggregate(np.array([2, 2, 8, 2, 2] + left))[0])  # a door-high column
    # bare: a column whose wall reaches the bottom row counts as 0 rows (close to the wall)
    lv, rv = fm.aggregate(np.array(left + right), bare=True)
    assert lv == pytest.approx(2.4)
    assert rv == pytest.approx(7 / 4)  # 0, 0, 4, 3 (the column at the search's top left out)
    assert math.isnan(fm.aggregate(np.array([0, 0, 0, 0, 12] + left), min_columns=5,
                                   bare=True)[0])


def test_shipped_model_reads_rendered_corridors_near_the_truth():
    model = fm.default_model()
    assert model.nbytes < 8000
    errors, hand_errors = [], []
    for name in ("straight", "campus"):
        w = load_world(name)
        r = Renderer(w, camera="webcam", seed=5)
        seg = w.segments[0]
        d = (seg.end - seg.start) / seg.length
        th = math.atan2(d[1], d[0])
        for s_m in np.arange(1.0, min(seg.length - 1.0, 12.0), 0.25):
            x, y = seg.start + d * s_m
            img = metrics.downsample(r.render(float(x), float(y), th, v=0.3))
            truth = fm.true_column_rows(r, float(x), float(y), th)
            errors.append(np.abs(model.column_rows(img) - truth))
            hand_errors.append(np.abs(fm.strongest_drop_rows(img) - truth))
    errors = np.concatenate(errors)
    assert (errors <= 1).mean() > 0.9
    assert errors.mean() < np.concatenate(hand_errors).mean()


def test_follower_rejects_an_unknown_side_percept():
    with pytest.raises(UsageError, match="side_percept"):
        RouteFollower(Navigator(), ["forward"], FollowerConfig(side_percept="magic"))


def test_model_file_round_trip_and_bad_files(tmp_path):
    model = fm.default_model()
    path = tmp_path / "m.npz"
    model.save(path)
    back = fm.FloorModel.load(path)
    assert back.camera == model.camera
    img = np.random.default_rng(0).integers(30, 200, (24, 32)).astype(np.uint8)
    assert (back.column_rows(img) == model.column_rows(img)).all()
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a floor model"):
        fm.FloorModel.load(bad)
    other = tmp_path / "other.npz"
    small = fm.FloorModel(model.mean[:10], model.scale[:10], model.w1[:10], model.b1,
                          model.w2, model.b2)
    small.save(other)
    with pytest.raises(InputError, match="another input"):
        fm.FloorModel.load(other)


def test_the_model_fits_only_the_camera_it_was_trained_through():
    model = fm.default_model()
    assert model.fits(load_world("campus").camera)  # the webcam profile
    assert not model.fits(load_world("campus", camera="wide").camera)  # a fisheye
    cam = load_world("campus").camera
    assert not model.fits(replace(cam, tilt_deg=cam.tilt_deg + 5.0))


def test_sim_cli_takes_the_side_percept_and_the_summary_says_which(tmp_path):
    import json

    from lowres_nav.cli import main

    out = tmp_path / "run"
    assert main(["sim", "--world", "campus", "--route", "F,L", "--seconds", "4",
                 "--side-percept", "step", "--no-plot", "--out", str(out)]) in (0, 1)
    assert json.loads((out / "summary.json").read_text())["route"]["side_percept"] == "step"
    out = tmp_path / "wide"
    assert main(["sim", "--world", "campus", "--route", "F,L", "--seconds", "4",
                 "--camera", "wide", "--no-plot", "--out", str(out)]) in (0, 1)
    assert json.loads((out / "summary.json").read_text())["route"]["side_percept"] == "step"
    out = tmp_path / "webcam"
    assert main(["sim", "--world", "campus", "--route", "F,L", "--seconds", "4",
                 "--no-plot", "--out", str(out)]) in (0, 1)
    assert json.loads((out / "summary.json").read_text())["route"]["side_percept"] == "learned"


def test_the_percept_profile_shows_the_learned_rise_at_a_side_opening():
    """Along count13-xhall's hall (its X at 6 m: a light floor, the drop's weak case) the
    learned left rows rise by a row or more while the X's left arm is in view, over their
    level down the closed hall before it."""
    from lowres_nav.network.bench import percept_profile

    prof = np.array(percept_profile("count13-xhall", step_m=0.1), dtype=float)
    assert prof.shape[1] == 6
    x, left = prof[:, 0], prof[:, 4]
    closed = np.nanmedian(left[(x > 1.0) & (x < 2.0)])
    near_x = np.nanmax(left[(x > 3.0) & (x < 4.5)])  # the X's left arm, seen 2-3 m ahead
    assert near_x - closed >= 1.0


def test_training_learns_the_boundary_from_a_short_drive():
    """The training path of ``python -m lowres_nav.network.floor_model train`` on a small
    scale: frames from drives down ``straight`` (random surfaces), a small perceptron fitted
    on one drive reads a second, unseen drive (other surfaces) far better than chance and
    than always answering the commonest row count."""
    f1, y1, _ = fm.drive_samples("straight", seed=11, step_m=0.15)
    f2, y2, _ = fm.drive_samples("straight", seed=12, step_m=0.3)
    assert f1.shape[1] == 3 * (24 - fm.ROW0) + fm.STRIP and y1.size == f1.shape[0]
    model = fm.fit(f1, y1, hidden=16, epochs=25, seed=0)
    pred = np.argmax(model.probabilities(f2), axis=1)
    commonest = np.bincount(y1).argmax()
    assert (np.abs(pred - y2) <= 1).mean() > 0.9
    assert (pred == y2).mean() > (y2 == commonest).mean() + 0.2
