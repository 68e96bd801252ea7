"""The camera options of ``lowres-nav sim`` and ``run --camera sim:WORLD?camera=...``."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from lowres_nav.cli import main
from lowres_nav.errors import UsageError
from lowres_nav.sim.camera_sheet import frame_stats, histogram_distance, noise_sigma
from lowres_nav.sources.cameras import SimCameraSource, open_camera, parse_sim_spec

from tests.conftest import SHARED_DATA


def test_list_cameras_names_every_profile_and_the_default(capsys):
    assert main(["sim", "--list-cameras"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in out] == ["ideal", "webcam", "wide"]
    assert "[default]" in out[1] and "JPEG q75" in out[1] and "fisheye" in out[2]


def test_unknown_profile_is_one_line_and_exit_2(capsys):
    assert main(["sim", "--world", "straight", "--camera", "fisheye"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lowres-nav: error:")
    assert "unknown camera profile 'fisheye'" in err[0] and "webcam" in err[0]


def test_run_through_a_named_profile_records_it(tmp_path, capsys):
    out = tmp_path / "r"
    main(["sim", "--world", "straight", "--camera", "wide", "--seconds", "0.5", "--no-plot",
          "--out", str(out)])
    assert "(wide camera)" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["camera"]["profile"] == "wide" and s["camera"]["lens"] == "fisheye"
    # the landmark map places the side strips where this lens's strips meet the walls
    from lowres_nav.sim.camera import PROFILES, strip_lookahead

    assert s["map"]["lookahead_m"] == pytest.approx(strip_lookahead(PROFILES["wide"], 1.0),
                                                    abs=1e-3)


def test_a_world_file_names_its_camera(tmp_path):
    from lowres_nav.sim.runner import run_sim

    p = tmp_path / "w.toml"
    p.write_text('name = "w"\n[camera]\nprofile = "ideal"\nnoise_std = 0.0\n[goal]\n'
                 'distance_m = 2.0\n[[segments]]\nstart = [0, 0]\nend = [8, 0]\n',
                 encoding="utf-8")
    s = run_sim(p, tmp_path / "o", seconds=0.2, plot=False, mapping=False)
    assert s["camera"]["profile"] == "ideal" and s["camera"]["noise_std"] == 0.0
    s = run_sim(p, tmp_path / "o", seconds=0.2, plot=False, mapping=False, camera="webcam")
    assert s["camera"]["profile"] == "webcam"


def test_bench_measures_every_profile_as_a_ratio(capsys):
    assert main(["sim", "--bench", "--frames", "3"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[1] for line in lines] == ["(ideal):", "(webcam):", "(wide):"]
    assert all("x ideal" in line for line in lines)
    assert main(["sim", "--bench", "--frames", "2", "--camera", "webcam"]) == 0
    assert "renderer (webcam)" in capsys.readouterr().out


def test_suite_says_which_camera(tmp_path, capsys):
    code = main(["sim", "--suite", "--worlds", "straight", "--seeds", "1", "--seconds", "0.5",
                 "--jobs", "1", "--no-plot", "--camera", "ideal", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 1 and "camera: ideal" in out and "| straight | ideal | 1 | 0 |" in out
    assert "camera: ideal" in (tmp_path / "suite.md").read_text()
    assert json.loads((tmp_path / "suite.json").read_text())["camera"] == "ideal"


def test_camera_sheet_is_written_and_bad_options_are_errors(tmp_path, capsys):
    out = tmp_path / "sheet.png"
    assert main(["sim", "--camera-sheet", str(out), "--camera", "webcam",
                 "--real-data", str(tmp_path)]) == 0
    img = cv2.imread(str(out))
    assert img.shape == (2 * 240, 4 * 320, 3)  # one profile: full size and 32x24 rows
    assert main(["sim", "--camera-sheet", str(tmp_path / "x.txt")]) == 2
    assert main(["sim", "--camera-sheet", str(out), "--real-data", str(tmp_path / "no")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_camera_sheet_puts_real_frames_beside_when_present(tmp_path):
    if not (SHARED_DATA / "himax_corridor_test2").is_dir():
        pytest.skip(f"shared data folder {SHARED_DATA} is absent (only CI and developers have it)")
    from lowres_nav.sim.camera_sheet import contact_sheet

    img = contact_sheet(["ideal"], SHARED_DATA)
    assert img.shape[0] == 4 * 240  # ideal rows + the real rows


def test_sim_camera_source_takes_the_profile_and_estimates_motion():
    assert parse_sim_spec("sim:straight") == ("straight", None)
    assert parse_sim_spec("sim:office?camera=wide") == ("office", "wide")
    for bad, msg in (("sim:", "needs a world"), ("sim:straight?cam=wide", "only option"),
                     ("sim:straight?camera=zoom", "unknown camera profile")):
        with pytest.raises(UsageError, match=msg):
            parse_sim_spec(bad)
    src = open_camera("sim:straight?camera=wide", 1 / 30)
    assert isinstance(src, SimCameraSource) and src.renderer.camera.profile == "wide"
    assert src.name == "sim:straight?camera=wide"
    poses = iter([(2.0, 0.0, 0.0), (2.0 + 0.4 / 30, 0.0, 0.5 / 30)])
    src.pose = lambda: next(poses)
    assert src.grab().shape == (240, 320)
    src.grab()
    assert src.renderer.last_blur_taps > 1  # it moved: the frame is blurred


def test_frame_statistics_on_constructed_frames():
    rng = np.random.default_rng(0)
    noisy = np.clip(128 + 3.0 * rng.standard_normal((240, 320)), 0, 255).astype(np.uint8)
    assert noise_sigma(noisy) == pytest.approx(3.0, rel=0.1)
    img = np.full((240, 320), 100, np.uint8)
    img[0:10, 150:170] = 255  # a light at the top centre: inside the top triangle
    img[200:240, 0:40] = 240  # a bright floor patch outside it
    s = frame_stats(img)
    assert s.light_max == 255 and s.other_max == 240 and s.bright_cells == 2
    assert s.saturated == pytest.approx(10 * 20 / (240 * 320))  # 240 is not saturated
    assert histogram_distance([img], [img]) == 0.0
    assert histogram_distance([img], [np.clip(img.astype(int) + 10, 0, 255).astype(np.uint8)]) \
        == pytest.approx(10.0, abs=0.6)
    assert math.isfinite(s.noise)


def test_suite_records_frames_when_asked_and_refuses_one_run_options(tmp_path, capsys):
    # --record used to be dropped silently by --suite: no frames for the seen-heading correction
    main(["sim", "--suite", "--worlds", "straight", "--seeds", "1", "--seconds", "0.3",
          "--jobs", "1", "--no-plot", "--record", "--record-size", "32x24",
          "--out", str(tmp_path / "rec")])
    frames = sorted((tmp_path / "rec" / "runs" / "straight-s0" / "sequence").glob("frame_*.png"))
    assert len(frames) >= 5 and cv2.imread(str(frames[0]), 0).shape == (24, 32)
    main(["sim", "--suite", "--worlds", "straight", "--seeds", "1", "--seconds", "0.3",
          "--jobs", "1", "--no-plot", "--out", str(tmp_path / "plain")])
    assert not (tmp_path / "plain" / "runs" / "straight-s0" / "sequence").exists()
    capsys.readouterr()
    assert main(["sim", "--suite", "--route", "L,F", "--out", str(tmp_path / "x")]) == 2
    assert "--route drives one world" in capsys.readouterr().err
    assert main(["sim", "--suite", "--teach", str(tmp_path / "t"), "--out", str(tmp_path / "x")]) == 2
