"""One instructed route end to end in the simulator, and the CLI's route errors."""

from __future__ import annotations

import json

from lowres_nav.cli import main
from lowres_nav.sim.runner import run_sim
from lowres_nav.sim.world import parse_world

SIDE = {
    "name": "side-left", "seconds": 60, "goal": {"distance_m": 30.0},
    "robot": {"start": [2.0, 0.0, 0.0]},
    "segments": [
        {"name": "main", "start": [0, 0], "end": [16, 0], "width": 2.0,
         "lights": [{"first_m": 1.5, "spacing_m": 2.5}]},
        {"name": "side", "start": [8, 0], "end": [8, 8], "width": 2.0,
         "lights": [{"first_m": 2.0, "spacing_m": 2.5}]},
    ],
}


def test_a_left_turn_into_a_side_corridor(tmp_path):
    world = parse_world(SIDE, "side-left.toml")
    assert [j.kind for j in world.junctions] == ["T"]
    s = run_sim(world, tmp_path, seed=0, plot=False, mapping=False, route=["left"])
    r = s["route"]
    assert s["collisions"] == 0
    assert r["taken"] == ["left"] and r["completed"] and s["success"]
    assert s["stop_reason"] == "route done"
    assert "diagnosis" in r and r["diagnosis"] is None  # completed: nothing to diagnose
    assert s["drive_start_min_wall_m"] is None or s["drive_start_min_wall_m"] > 0.6
    header = (tmp_path / "frames.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["action", "action_confidence"]


def test_route_cli_errors(tmp_path, capsys):
    assert main(["sim", "--world", "campus", "--route", "L,Q", "--out", str(tmp_path)]) == 2
    assert "unknown instruction" in capsys.readouterr().err
    bad = tmp_path / "m.model"
    bad.write_bytes(b"\x00" * 50)
    assert main(["sim", "--world", "campus", "--route-model", str(bad), "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lowres-nav: error: ") and err.count("\n") == 1
    assert main(["map", "plan", str(tmp_path / "none.json"), "0", "1"]) == 2
    json.dumps({})  # keep the import used if the asserts above change
