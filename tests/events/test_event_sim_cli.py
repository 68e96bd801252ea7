"""--sensor events through the simulator and the CLI; replay of every recorded format."""

import json
import math

import numpy as np
import pytest

from lowres_nav.cli import main
from lowres_nav.events.io import read_events, write_events
from lowres_nav.sim.robot import Pose
from lowres_nav.sim.runner import run_sim
from lowres_nav.sim.sensors import EventSensor, FrameSensor, make_sensor
from lowres_nav.sim.world import load_world, with_illuminance
from lowres_nav.events.sim import sensor_spec

from ..conftest import shared_data_or_skip


def test_event_sensor_drives_the_straight_corridor_closed_loop(tmp_path):
    s = run_sim("straight", tmp_path / "run", seed=0, seconds=12.0, sensor="events",
                plot=False, mapping=False, record=True)
    assert s["collisions"] == 0 and s["distance_m"] > 3.0
    assert s["time_in_mode_s"]["centering"] > 5.0  # it saw the lights and followed them
    assert s["lateral_max_m"] < 0.6
    sensor = s["sensor"]
    assert sensor["kind"] == "events" and sensor["sensor"]["name"] == "davis346"
    assert sensor["events"] > 100_000 and sensor["background_events"] > 0
    assert s["base"]["non_finite"] == 0
    rec = s["sequence"]["events_file"]
    assert rec["format"] == "npy" and rec["events"] == sensor["events"]
    ef = read_events(tmp_path / "run" / "sequence" / "events.npy")
    assert len(ef.events) == sensor["events"] and ef.sensor_size == (346, 260)
    assert ef.events.t.max() <= 12_000_000


def test_frame_sensor_is_the_renderer_as_it_was():
    world = load_world("straight")
    a = FrameSensor(world, seed=5)
    from lowres_nav.sim.render import Renderer

    b = Renderer(world, seed=5)
    x, y, th = world.start_pose
    assert (a.capture(0.0, Pose(x, y, th)) == b.render(x, y, th)).all()


def test_night_is_dark_for_the_camera_but_not_for_the_event_sensor():
    day, night = load_world("l-turn"), load_world("night")
    assert night.illuminance_lux == 3.0 and 0 < sum(li.on for li in night.lights) < len(night.lights)
    x, y, th = day.start_pose
    pose = Pose(x, y, th)
    # the ideal camera (no auto-exposure): noise on black
    ideal_day = FrameSensor(day.with_camera("ideal"), 0).capture(0.0, pose).astype(float)
    ideal_night = FrameSensor(night.with_camera("ideal"), 0).capture(0.0, pose).astype(float)
    assert ideal_day.mean() > 60 and ideal_night.mean() < 5

    def temporal_noise(world):  # the webcam: auto-exposure lifts the picture, noise comes too
        cam = FrameSensor(world.with_camera("webcam"), 0)
        a, b = (cam.capture(k / 30.0, pose).astype(float) for k in range(2))
        return float(np.std(b - a)) / math.sqrt(2.0), float(b.mean())

    (n_day, m_day), (n_night, m_night) = temporal_noise(day), temporal_noise(night)
    assert m_day > 60 and m_night > 30 and n_night > 2.5 * n_day
    counts = {}
    for name, world in (("day", day), ("night", night),
                        ("relit", with_illuminance(day, 3.0))):
        sensor = EventSensor(world, sensor_spec("davis346", ba_rate_hz=0.0), preroll_s=0.0)
        for k in range(10):  # 0.3 s driving at 0.4 m/s
            sensor.capture(k / 30.0, Pose(x + 0.4 * k / 30.0, y, th))
        counts[name] = sensor.events_total
    # contrast, not light level, makes events: a hundredth of the light, as many edges
    assert counts["night"] > 0.5 * counts["day"] and counts["relit"] > 0.5 * counts["day"]


def test_event_sensor_cost_and_summary_are_reported():
    world = load_world("straight")
    sensor = make_sensor("events", world, 3, {"sensor": "dvs128", "representation": "counts"})
    x, y, th = world.start_pose
    for k in range(5):
        frame = sensor.capture(k / 30.0, Pose(x + 0.01 * k, y, th + 0.02 * k))
    assert frame.shape == (24, 32) and frame.dtype == np.uint8
    s = sensor.summary()
    assert s["sensor"]["width"] == 128 and s["frames"]["representation"] == "counts"
    assert set(s["cost_s"]) == {"render", "pixels", "frame"}


def test_sim_cli_events_record_and_replay_round_trip(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["sim", "--world", "l-turn", "--sensor", "events", "--event-sensor", "dvs128",
                 "--seconds", "2", "--record", "--no-plot", "--out", str(out)])
    assert code in (0, 1)
    assert "[events:" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["sensor"]["sensor"]["name"] == "dvs128"
    assert main(["replay", str(out / "sequence"), "--out", str(tmp_path / "r")]) == 0
    r = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert r["source_kind"] == "events" and r["events"] == s["sensor"]["events"]
    assert r["event_file"]["width"] == 128


@pytest.mark.parametrize("fmt", ["npy", "h5", "aedat4", "txt"])
def test_replay_reads_every_format(tmp_path, fmt):
    if fmt == "h5":
        pytest.importorskip("h5py")
    if fmt == "aedat4":
        pytest.importorskip("dv_processing")
    # a bright bar sweeping across a 128 x 96 sensor for 0.5 s
    rng = np.random.default_rng(0)
    rows = []
    for k in range(100):
        for yy in range(20, 70, 2):
            rows.append((k * 5000 + int(rng.integers(5000)), 10 + k, yy, True))
            rows.append((k * 5000 + int(rng.integers(5000)), 9 + k, yy, False))
    rows.sort()
    t, x, y, on = (np.array(v) for v in zip(*rows))
    from lowres_nav.events.core import Events

    path = tmp_path / f"bar.{fmt}"
    write_events(path, Events(t.astype(np.int64), x.astype(np.uint16), y.astype(np.uint16),
                              on.astype(bool)), 128, 96)
    out = tmp_path / "out"
    assert main(["replay", str(path), "--out", str(out), "--plot"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["events"] == len(rows) and s["frames_processed"] == math.floor(
        (t[-1] - t[0]) / (1e6 / 30)) + 1
    assert (out / "event_sheet.png").is_file()


def test_replay_cli_event_options_and_bad_input(tmp_path, capsys):
    path = tmp_path / "e.txt"
    path.write_text("0.00 1 1 1\n0.01 2 2 0\n0.005 3 3 1\n0.02 500 3 1\n")
    assert main(["replay", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lowres-nav: error: ") and "line 3" in err and "earlier" in err
    assert main(["replay", str(path), "--out", str(tmp_path / "o"), "--bad-events", "drop",
                 "--sensor-size", "128x128", "--event-frame", "counts",
                 "--event-window", "20"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["event_file"]["dropped"] == {"out of order": 1, "outside the sensor": 1}
    assert s["event_file"]["frames"]["representation"] == "counts"
    assert s["event_file"]["frames"]["window_s"] == 0.02
    assert main(["replay", str(path), "--out", str(tmp_path / "o"), "--event-frame",
                 "voxels"]) == 2


def test_sim_cli_rejects_event_options_without_events(capsys):
    assert main(["sim", "--world", "straight", "--event-frame", "counts"]) == 2
    assert "need --sensor events" in capsys.readouterr().err
    assert main(["sim", "--world", "straight", "--illuminance", "-3"]) == 2


def test_shared_dvs128_recording_replays_with_its_contact_sheet(tmp_path):
    folder = shared_data_or_skip("events_dvs128_building")
    out = tmp_path / "dvs"
    assert main(["replay", str(folder), "--out", str(out), "--plot"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["events"] == 115_839 and s["event_file"]["width"] == 128
    assert s["event_file"]["dropped"] == {} and s["frames_processed"] == 34
    sheet = (out / "event_sheet.png")
    import cv2

    img = cv2.imread(str(sheet))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 600
    # the facade's windows show: the last frames are far from flat grey
    rows = list(csv_rows(out / "frames.csv"))
    assert float(rows[-1]["entropy"]) > 3.0


def csv_rows(path):
    import csv

    with open(path, newline="") as fh:
        yield from csv.DictReader(fh)


def test_illuminance_key_of_a_world_file(tmp_path):
    from lowres_nav.errors import InputError
    from lowres_nav.sim.world import REFERENCE_LUX, builtin_worlds

    text = builtin_worlds()["straight"]
    assert load_world("straight").radiance_scale == 1.0 and REFERENCE_LUX == 300.0
    (tmp_path / "dark.toml").write_text("illuminance_lux = 1.5\n" + text)
    assert load_world(tmp_path / "dark.toml").radiance_scale == pytest.approx(0.005)
    (tmp_path / "bad.toml").write_text("illuminance_lux = -2\n" + text)
    with pytest.raises(InputError, match="illuminance_lux"):
        load_world(tmp_path / "bad.toml")
    with pytest.raises(InputError, match="illuminance"):
        with_illuminance(load_world("straight"), 0.0)


def test_event_runs_use_the_event_frame_navigator_settings_unless_a_config_is_given(tmp_path):
    from lowres_nav.config import NavigatorConfig, load_config
    from lowres_nav.events.tuning import (EVENT_BASE_OVERRIDES, EVENT_FRAME_OVERRIDES,
                                          EVENT_WALL_OVERRIDES, event_navigator_config)

    cfg = event_navigator_config()
    assert all(getattr(cfg, k) == v for k, v in EVENT_FRAME_OVERRIDES.items())
    assert EVENT_FRAME_OVERRIDES == {**EVENT_BASE_OVERRIDES, **EVENT_WALL_OVERRIDES}
    assert cfg.end_ttc_ratio < NavigatorConfig().end_ttc_ratio  # stricter end test
    # the shipped file says the same
    from ..conftest import REPO

    shipped = load_config(REPO / "configs" / "events.toml")
    assert all(getattr(shipped, k) == v for k, v in EVENT_FRAME_OVERRIDES.items())
    assert shipped == event_navigator_config()
    # ... and the file without the walls: the settings before session 9
    nowalls = load_config(REPO / "configs" / "events-nowalls.toml")
    assert nowalls == event_navigator_config(walls=False)
    assert nowalls.wall_event_activity_s == 0.0 and nowalls.wall_event_max_rad == 0.0
    s = run_sim("straight", tmp_path / "a", seconds=0.5, sensor="events", plot=False,
                mapping=False)
    assert s["navigator_overrides"] == EVENT_FRAME_OVERRIDES
    s = run_sim("straight", tmp_path / "b", seconds=0.5, sensor="events", plot=False,
                mapping=False, config=NavigatorConfig())
    assert s["navigator_overrides"] == {}
    path = tmp_path / "e.txt"
    path.write_text("0.00 1 1 1\n0.01 2 2 0\n0.05 3 3 1\n")
    assert main(["replay", str(path), "--out", str(tmp_path / "r")]) == 0
    r = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert r["config"]["end_ttc_ratio"] == EVENT_FRAME_OVERRIDES["end_ttc_ratio"]


@pytest.mark.parametrize("fmt", ["h5", "aedat4"])
def test_sim_records_events_in_the_format_asked_for(tmp_path, fmt):
    pytest.importorskip("h5py" if fmt == "h5" else "dv_processing")
    out = tmp_path / "sim"
    main(["sim", "--world", "straight", "--sensor", "events", "--event-sensor", "dvs128",
          "--seconds", "1", "--record", "--event-format", fmt, "--no-plot", "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert s["sequence"]["events_file"]["file"] == f"events.{fmt}"
    ef = read_events(out / "sequence" / f"events.{fmt}")
    assert len(ef.events) == s["sensor"]["events"] > 0 and ef.sensor_size == (128, 128)
