"""Teach and repeat with the event camera: events routes, the sensor check, teach from a
recording (docs/events.md, docs/teach-and-repeat.md)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from lowres_nav.cli import main
from lowres_nav.errors import InputError
from lowres_nav.repeat import load_route


@pytest.fixture(scope="module")
def event_teach(tmp_path_factory):
    """The first 6 s of 'straight' taught through the event camera, recorded as well."""
    from lowres_nav.sim.runner import run_sim

    base = tmp_path_factory.mktemp("teach-events")
    route = base / "route"
    s = run_sim("straight", base / "run", seed=0, seconds=6.0, plot=False, mapping=False,
                teach=route, sensor="events", record=True)
    assert s["collisions"] == 0 and s["teach"]["keyframes"] > 15
    return base, route


def test_an_event_teach_writes_an_events_route(event_teach):
    _, route = event_teach
    man = json.loads((route / "manifest.json").read_text())
    assert man["image"]["representation"] == "events"
    assert man["sensor"]["kind"] == "events" and man["sensor"]["sensor"] == "davis346"
    assert man["sensor"]["frames"]["representation"] == "integrated"
    r = load_route(route, expect_size=(32, 24))
    assert r.sensor_kind == "events" and r.images.shape[1:] == (24, 32)
    # event frames, not a picture of the scene: the mean sits near the frame's zero (128)
    assert abs(float(r.images[len(r.images) // 2].mean()) - 128.0) < 40.0


def test_a_frame_route_says_frames_and_an_old_route_still_loads(straight_route, tmp_path):
    man = json.loads((straight_route / "manifest.json").read_text())
    assert man["sensor"]["kind"] == "frames"
    old = tmp_path / "old"
    shutil.copytree(straight_route, old)
    del man["sensor"]  # a route written before event routes existed
    (old / "manifest.json").write_text(json.dumps(man))
    assert load_route(old).sensor_kind == "frames"


def test_repeating_with_the_other_sensor_is_a_one_line_error(event_teach, straight_route,
                                                             tmp_path, capsys):
    _, route = event_teach
    rc = main(["sim", "--world", "straight", "--repeat", str(route), "--out",
               str(tmp_path / "a"), "--no-plot"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("lowres-nav: error:")
    assert "taught with an event camera" in err[0] and "--sensor events" in err[0]
    rc = main(["sim", "--world", "straight", "--repeat", str(straight_route), "--sensor",
               "events", "--out", str(tmp_path / "b"), "--no-plot"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "taught with a frame camera" in err[0]
    # and event settings that contradict the route's
    rc = main(["sim", "--world", "straight", "--repeat", str(route), "--sensor", "events",
               "--event-frame", "counts", "--out", str(tmp_path / "c"), "--no-plot"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "taught with event representation" in err[0]


def test_a_manifest_whose_sensor_does_not_make_its_images_is_refused(event_teach, tmp_path):
    _, route = event_teach
    bad = tmp_path / "bad"
    shutil.copytree(route, bad)
    man = json.loads((bad / "manifest.json").read_text())
    man["sensor"]["kind"] = "frames"
    (bad / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(InputError, match="does not make 'events' images"):
        load_route(bad)


def test_an_event_repeat_completes_on_the_route(event_teach, tmp_path, capsys):
    _, route = event_teach
    rc = main(["sim", "--world", "straight", "--repeat", str(route), "--sensor", "events",
               "--out", str(tmp_path / "rep"), "--no-plot"])
    out = capsys.readouterr().out
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert rc == 0 and "COMPLETED" in out, out
    assert s["sensor"]["kind"] == "events" and s["sensor"]["events"] > 0
    # the event-frame repeat settings (events/tuning.py) unless --corrections is given
    assert s["repeat_overrides"] == {"lateral_correction": False}
    assert s["corrections"]["lateral"] is False
    assert s["repeat"]["ate_rmse_m"] < 0.05


def test_teach_from_the_event_recording_gives_the_same_route(event_teach, tmp_path, capsys):
    """The recording (no pre-roll) taught offline: the same keyframes at the same poses; the
    images agree once the pre-roll's events have leaked out of the integrated frame."""
    base, route = event_teach
    rc = main(["teach", str(base / "run" / "sequence"), "--out", str(tmp_path / "r")])
    assert rc == 0, capsys.readouterr().err
    a, b = load_route(route), load_route(tmp_path / "r")
    assert b.representation == "events" and b.sensor["sensor"] == "davis346"
    assert [k.frame for k in a.keyframes] == [k.frame for k in b.keyframes]
    for ka, kb in zip(a.keyframes, b.keyframes):
        assert abs(ka.x - kb.x) < 1e-6 and abs(ka.y - kb.y) < 1e-6
        assert abs(ka.route_m - kb.route_m) < 1e-6
    late = [i for i, k in enumerate(a.keyframes) if k.t >= 3.0]  # 6 leak time constants
    assert late
    diff = np.abs(a.images[late].astype(int) - b.images[late].astype(int))
    assert diff.mean() < 0.5, diff.mean()
    assert diff.mean() < np.abs(a.images[0].astype(int) - b.images[0].astype(int)).mean()
    man = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert man["source"]["kind"] == "event recording"


def test_teach_from_events_without_odometry_is_a_one_line_error(event_teach, tmp_path, capsys):
    base, _ = event_teach
    rec = tmp_path / "rec"
    rec.mkdir()
    for p in (base / "run" / "sequence").glob("events.*"):
        shutil.copy(p, rec / p.name)
    rc = main(["teach", str(rec), "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no odometry for this recording" in err[0]
    assert not (tmp_path / "r" / "manifest.json").exists()
    # --odometry FILE supplies it
    rc = main(["teach", str(rec / "events.npy"), "--out", str(tmp_path / "r"), "--odometry",
               str(base / "run" / "sequence" / "odometry.csv")])
    assert rc == 0 and (tmp_path / "r" / "manifest.json").is_file()
    rc = main(["teach", str(rec), "--out", str(tmp_path / "r2"), "--odometry",
               str(tmp_path / "nope.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "odometry file not found" in err[-1]


def test_live_repeat_refuses_a_route_of_the_other_sensor(event_teach, straight_route, tmp_path,
                                                         capsys):
    base, route = event_teach
    events = base / "run" / "sequence" / "events.npy"
    # an event route through a frame camera, and a camera route through an event stream
    for cam, r in (("sim:straight", route), (str(events), straight_route)):
        rc = main(["run", "--camera", cam, "--base", "sim", "--repeat", str(r), "--log",
                   str(tmp_path / "log"), "--duration", "2", "--quiet"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and err[-1].startswith("lowres-nav: error: route "), err
        assert "was taught with" in err[-1]
