"""Route folders and the teach recorder: the keyframe rule, the format, and bad input."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from lowres_nav.cli import main
from lowres_nav.errors import InputError
from lowres_nav.repeat import KeyframeRule, TeachRecorder, load_route
from lowres_nav.repeat.route import FORMAT, VERSION

from ..conftest import REPO


def _frame(i):
    rng = np.random.default_rng(i)
    return rng.integers(0, 255, (240, 320), dtype=np.uint8)


def _drive(rec, n_straight=31, n_turn=24, v=0.4, w=0.7, dt=1 / 30):
    """Drive 0.4 m straight at 0.4 m/s (ideal odometry), then turn 0.7 rad/s in place."""
    x = th = 0.0
    t = 0.0
    for i in range(n_straight):
        rec.add(_frame(i), t, (x, 0.0, 0.0), v, 0.0)
        x += v * dt
        t += dt
    for i in range(n_turn):
        rec.add(_frame(100 + i), t, (x, 0.0, th), 0.0, w)
        th += w * dt
        t += dt
    return x, th


def test_keyframes_every_spacing_and_every_turn_step(tmp_path):
    rec = TeachRecorder(tmp_path / "r", KeyframeRule(spacing_m=0.1, spacing_rad=math.radians(10)))
    x, th = _drive(rec)
    route = rec.finish()
    kf = route.keyframes
    drive = [k for k in kf if k.index > 0 and k.dtheta_rad == 0.0]
    turn = [k for k in kf[:-1] if k.dtheta_rad != 0.0]  # the last one closes the route
    # 30 intervals of 1.333 cm: a keyframe every 8 intervals (10.7 cm) -> 3, then the turn's
    assert [round(k.ds_m, 4) for k in drive] == [round(8 * 0.4 / 30, 4)] * 3
    assert all(abs(k.dtheta_rad) >= math.radians(10) - 1e-9 for k in turn)
    assert len(turn) == 23 // 8  # 8 intervals of 1.34 deg pass 10 deg
    assert kf[-1].frame == 31 + 24 - 1 and kf[-1].theta == pytest.approx(23 * 0.7 / 30)
    # the route coordinate counts 0.2 m per radian of turning
    assert kf[-1].route_m == pytest.approx(abs(kf[-1].along_m) + 0.2 * abs(kf[-1].theta), abs=1e-6)
    # commands: mean over the interval the command drove the base
    assert drive[0].v_cmd == pytest.approx(0.4) and drive[0].omega_cmd == 0.0
    assert turn[-1].omega_cmd == pytest.approx(0.7) and turn[-1].v_cmd == 0.0
    # the first turn keyframe still holds the last 9 cm of driving: not a turn in place
    assert route.turn_flags().tolist() == [False] * 5 + [True] * (len(kf) - 5)
    assert route.images.shape == (len(kf), 24, 32) and route.images.dtype == np.uint8


def test_route_folder_round_trip_and_size(tmp_path):
    rec = TeachRecorder(tmp_path / "r")
    _drive(rec)
    route = rec.finish()
    back = load_route(tmp_path / "r", expect_size=(32, 24))
    assert back.keyframes == route.keyframes
    assert np.array_equal(back.images, route.images)
    man = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert man["format"] == FORMAT and man["version"] == VERSION
    assert man["image"] == {"representation": "intensity", "width": 32, "height": 24,
                            "dtype": "uint8", "file": "keyframes.npz", "array": "images"}
    teach_rows = (tmp_path / "r" / "teach.csv").read_text().splitlines()
    assert len(teach_rows) == 1 + 31 + 24  # every teach frame, for later learners
    assert back.size_bytes() < 2000 * len(route.keyframes)  # noise images compress worst


def test_teach_from_a_recorded_folder_cli(tmp_path, capsys):
    rc = main(["teach", str(REPO / "data" / "sim_l_turn"), "--out", str(tmp_path / "r")])
    out = capsys.readouterr().out
    assert rc == 0, out
    route = load_route(tmp_path / "r")
    assert "keyframes over" in out and "KB/m" in out
    assert route.length_m > 4.0  # the recording drove 5.6 m
    assert route.source["commands"] == "odometry velocity"
    assert route.turn_flags().sum() >= 5  # the recording ends with a turn in place
    # odometry pose of the first keyframe is the recording's first odometry row
    assert (route.keyframes[0].x, route.keyframes[0].y) == pytest.approx((9.0, -0.05))


def _bad(tmp_path, what):
    good = tmp_path / "good"
    rec = TeachRecorder(good)
    _drive(rec)
    rec.finish()
    bad = tmp_path / what
    shutil.copytree(good, bad)
    if what == "corrupt-manifest":
        (bad / "manifest.json").write_text("{not json")
    elif what == "other-version":
        m = json.loads((bad / "manifest.json").read_text())
        m["version"] = 99
        (bad / "manifest.json").write_text(json.dumps(m))
    elif what == "other-size":
        m = json.loads((bad / "manifest.json").read_text())
        m["image"]["width"], m["image"]["height"] = 64, 48
        (bad / "manifest.json").write_text(json.dumps(m))
    elif what == "empty":
        lines = (bad / "keyframes.csv").read_text().splitlines()
        (bad / "keyframes.csv").write_text(lines[0] + "\n")
    elif what == "corrupt-images":
        (bad / "keyframes.npz").write_bytes(b"PK\x03\x04 garbage")
    elif what == "missing-keyframes":
        (bad / "keyframes.csv").unlink()
    return bad


@pytest.mark.parametrize("what,needle", [
    ("corrupt-manifest", "corrupt manifest"),
    ("other-version", "version 99 is not supported"),
    ("other-size", "a route from another camera size"),
    ("empty", "empty route"),
    ("corrupt-images", "corrupt image file"),
    ("missing-keyframes", "corrupt route (no keyframes.csv)"),
])
def test_bad_route_folders_are_one_line_and_exit_2(what, needle, tmp_path, capsys):
    bad = _bad(tmp_path, what)
    with pytest.raises(InputError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        load_route(bad, expect_size=(32, 24))
    rc = main(["sim", "--world", "straight", "--repeat", str(bad), "--out", str(tmp_path / "o"),
               "--no-plot"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("lowres-nav: error:"), err
    assert needle in err[0]


@pytest.mark.parametrize("args,needle", [
    (["sim", "--world", "straight", "--repeat", "/no/such/route"], "route folder not found"),
    (["sim", "--world", "straight", "--repeat", "."], "not a route folder (no manifest.json"),
    (["run", "--camera", "sim:straight", "--base", "record", "--repeat", "/no/such/route"],
     "route folder not found"),
    (["teach", "/no/such/folder", "--out", "x"], "no such file or folder"),
    (["evaluate", "/no/a.txt", "/no/b.txt"], "trajectory file not found"),
    (["sim", "--world", "straight", "--start-offset", "1,2"], "--start-offset needs --repeat"),
    (["sim", "--repeat-suite", "--scenarios", "start,sideways"], "unknown scenario 'sideways'"),
    # --config drives the teach runs: read (and refused) before any drive
    (["sim", "--repeat-suite", "--worlds", "night", "--config", "/no/such.toml"], "/no/such.toml"),
])
def test_usage_errors(args, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(args + (["--log", str(tmp_path / "log"), "--quiet"] if args[0] == "run" else []))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("lowres-nav: error:"), err
    assert needle in err[0]


def test_teach_needs_odometry(tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    import cv2

    for i in range(3):
        cv2.imwrite(str(folder / f"f{i}.png"), _frame(i))
    assert main(["teach", str(folder), "--out", str(tmp_path / "r")]) == 2
    assert "no odometry.csv" in capsys.readouterr().err


def test_a_teach_that_never_moves_saves_no_route(tmp_path):
    rec = TeachRecorder(tmp_path / "r")
    for i in range(10):
        rec.add(_frame(i), i / 30, (0.0, 0.0, 0.0), 0.0, 0.0)
    with pytest.raises(InputError, match="never moved"):
        rec.finish()
    assert not (tmp_path / "r" / "manifest.json").exists()


def test_teaching_controller_drives_exactly_like_the_navigator(tmp_path):
    from dataclasses import replace

    from lowres_nav import Navigator
    from lowres_nav.repeat import TeachingController
    from lowres_nav.repeat.teach import ENCODERS

    plain, taught = Navigator(), TeachingController(Navigator(), TeachRecorder(tmp_path / "r"))
    x = 0.0
    for i in range(40):
        frame = _frame(i)
        a = plain.step(frame, i / 30)
        b = taught.step(frame, i / 30, (x, 0.0, 0.0))
        assert replace(a, step_us=0.0) == replace(b, step_us=0.0)
        x += 1 / 32  # exact in binary: a keyframe every 4 frames (0.125 m >= 0.1 m)
    route = taught.recorder.finish()
    # the keyframe images are the navigator's own 32x24 working images
    assert np.array_equal(route.images[0], ENCODERS["intensity"](_frame(0)))
    assert [k.frame for k in route.keyframes] == list(range(0, 40, 4)) + [39]
