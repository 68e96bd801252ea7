"""The network map: merging runs (route runs and plain runs), planning on it, the CLI."""

from __future__ import annotations

import csv
import json
import math

import pytest

from lowres_nav.cli import main
from lowres_nav.errors import InputError
from lowres_nav.navigator import FrameRecord
from lowres_nav.network.follower import RouteRecord
from lowres_nav.network.netmap import build_network, load_network, plan, save_network


def _drive(legs, turn_scale=1.0, step=0.02, turn_frames=40, start=(0.0, 0.0)):
    """Poses and modes for straight legs [(heading_deg, length_m)] joined by in-place
    turns; the odometry reads every turn ``turn_scale`` times its true size."""
    x, y = start
    ox, oy = start
    th_true = th_odo = math.radians(legs[0][0])
    rows = []  # (true x, y, th, odo x, y, th, mode)
    for k, (hd, length) in enumerate(legs):
        if k:
            d = math.remainder(math.radians(hd) - th_true, 2 * math.pi)
            for j in range(1, turn_frames + 1):
                rows.append((x, y, th_true + d * j / turn_frames, ox, oy,
                             th_odo + turn_scale * d * j / turn_frames, "turning"))
            th_true += d
            th_odo += turn_scale * d
        for _ in range(int(round(length / step))):
            x += step * math.cos(th_true)
            y += step * math.sin(th_true)
            ox += step * math.cos(th_odo)
            oy += step * math.sin(th_odo)
            rows.append((x, y, th_true, ox, oy, th_odo, "centering"))
    return rows


def _write_run(folder, rows, places=None):
    """A run folder: frames.csv and trajectory.csv. With ``places`` (frame indices where
    the follower used an instruction) frames.csv has the route follower's columns;
    without, it is a plain navigator run."""
    folder.mkdir()
    cols = RouteRecord.fields() if places is not None else FrameRecord.fields()
    instr = 0
    with open(folder / "frames.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i, r in enumerate(rows):
            row = {c: "" for c in cols}
            row.update(index=i, t=i / 30, mode=r[6], omega=0.0, v=0.4, saliency_left=0.001,
                       saliency_right=0.001)
            if places is not None:
                instr += i in places
                row["instruction"] = instr
            w.writerow([row[c] for c in cols])
    with open(folder / "trajectory.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("index", "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta"))
        for i, r in enumerate(rows):
            w.writerow((i, i / 30, *r[:6]))


def test_two_route_runs_through_one_junction_give_one_node(tmp_path):
    # run A: 10 m east, left at a junction, 8 m north; run B: the same with another
    # odometry turn error and the instruction counted a little later
    a = _drive([(0, 10.0), (90, 8.0)], turn_scale=0.97)
    b = _drive([(0, 10.0), (90, 8.0)], turn_scale=1.02)
    corner = 500  # the frame at the end of the first leg
    _write_run(tmp_path / "a", a, {corner + 1})
    _write_run(tmp_path / "b", b, {corner + 3})
    net = build_network([tmp_path / "a", tmp_path / "b"])
    kinds = [n["kind"] for n in net["nodes"]]
    assert len(net["nodes"]) == 3 and kinds.count("junction") == 1  # start, J0, end
    j = net["nodes"][kinds.index("junction")]
    assert j["name"] == "J0" and j["seen"] == 2
    assert math.hypot(j["x"] - 10.0, j["y"]) < 0.2
    assert j["directions"] == ["north", "west"]
    assert sorted(e["length_m"] for e in net["edges"]) == pytest.approx([8.0, 10.0], abs=0.1)
    assert all(e["traversals"] == 2 for e in net["edges"])
    out = save_network(net, tmp_path / "net.json")
    net2 = load_network(out)
    end = [n["id"] for n in net2["nodes"] if n["kind"] != "junction" and n["id"] != 0][0]
    assert plan(net2, 0, end)["instructions"] == ["left"]
    assert plan(net2, end, 0)["instructions"] == ["right"]


def test_plain_runs_turning_both_ways_at_one_place_make_a_t_junction(tmp_path):
    # no follower columns: the places are the navigator's turns. Both runs turn at
    # (10, 0), one left, one right: three directions there, a T
    _write_run(tmp_path / "left", _drive([(0, 10.0), (90, 6.0)], turn_scale=1.02))
    _write_run(tmp_path / "right", _drive([(0, 10.0), (-90, 7.0)], turn_scale=0.98))
    net = build_network([tmp_path / "left", tmp_path / "right"])
    by_name = {n["name"]: n for n in net["nodes"]}
    assert sorted(by_name) == ["E0", "E1", "E2", "J0"]  # a shared start, J0, two ends
    j = by_name["J0"]
    assert j["directions"] == ["north", "west", "south"] and j["seen"] == 2
    assert math.hypot(j["x"] - 10.0, j["y"]) < 0.2
    shared = [e for e in net["edges"] if e["traversals"] == 2]
    assert len(shared) == 1 and shared[0]["length_m"] == pytest.approx(10.0, abs=0.05)
    north = min(net["nodes"], key=lambda n: -n["y"])["name"]
    south = min(net["nodes"], key=lambda n: n["y"])["name"]
    assert plan(net, "E0", south)["instructions"] == ["right"]
    r = plan(net, north, south)  # straight through the T
    assert r["instructions"] == ["forward"] and r["at"] == ["J0"]
    assert r["length_m"] == pytest.approx(13.0, abs=0.1)


def test_a_straight_pass_through_another_runs_turn_splits_the_edge(tmp_path):
    # run A turns left at (10, 0); run B drives straight past it to (18, 0): B's visit
    # adds "east" to the node, which becomes a T without any instruction used
    _write_run(tmp_path / "turn", _drive([(0, 10.0), (90, 6.0)]))
    _write_run(tmp_path / "straight", _drive([(0, 18.0)]))
    net = build_network([tmp_path / "turn", tmp_path / "straight"])
    j = [n for n in net["nodes"] if n["kind"] == "junction"]
    assert len(j) == 1 and j[0]["directions"] == ["east", "north", "west"]
    assert sorted(e["length_m"] for e in net["edges"]) == pytest.approx([6.0, 8.0, 10.0],
                                                                         abs=0.1)
    far = max(net["nodes"], key=lambda n: n["x"])["name"]
    up = max(net["nodes"], key=lambda n: n["y"])["name"]
    assert plan(net, far, up)["instructions"] == ["right"]


def test_one_plain_run_with_a_corner_and_a_dead_end(tmp_path):
    # 10 m east, corner left, 8 m north, dead end: back, 4 m south
    _write_run(tmp_path / "r", _drive([(0, 10.0), (90, 8.0), (270, 4.0)]))
    net = build_network([tmp_path / "r"])
    kinds = sorted(n["kind"] for n in net["nodes"])
    # the start and the dead end are ends; the run's last frame, (10, 4), lies on the
    # corridor it drove north along before: passed both ways, a mid-corridor node
    assert kinds == ["corner", "end", "end", "node"]
    dead = [n for n in net["nodes"] if n["kind"] == "end" and n["y"] > 6][0]
    assert dead["directions"] == ["south"]


def _plan_map(tmp_path):
    """A constructed map: a T at J0 = (10, 0) with branches west, north and south."""
    net = {"format": "lowres-nav-network", "version": 2, "axis_rad": 0.0, "sources": [],
           "nodes": [{"id": 0, "name": "E0", "kind": "end", "x": 0, "y": 0, "directions": ["east"]},
                     {"id": 1, "name": "J0", "kind": "junction", "x": 10, "y": 0,
                      "directions": ["north", "west", "south"]},
                     {"id": 2, "name": "E1", "kind": "end", "x": 10, "y": 6, "directions": ["south"]},
                     {"id": 3, "name": "C0", "kind": "corner", "x": 10, "y": -5,
                      "directions": ["north", "east"]},
                     {"id": 4, "name": "E2", "kind": "end", "x": 14, "y": -5, "directions": ["west"]},
                     {"id": 5, "name": "E3", "kind": "end", "x": 50, "y": 50, "directions": []}],
           "edges": [{"from": 0, "to": 1, "leave": "east", "arrive": "east", "length_m": 10.0},
                     {"from": 1, "to": 2, "leave": "north", "arrive": "north", "length_m": 6.0},
                     {"from": 3, "to": 1, "leave": "north", "arrive": "north", "length_m": 5.0},
                     {"from": 3, "to": 4, "leave": "east", "arrive": "east", "length_m": 4.0}]}
    path = tmp_path / "network.json"
    path.write_text(json.dumps(net))
    return path


def test_plan_on_a_constructed_map_by_id_and_name(tmp_path):
    net = load_network(_plan_map(tmp_path))
    r = plan(net, "e0", 4)  # names are case-insensitive, ids are numbers
    assert r["names"] == ["E0", "J0", "C0", "E2"]
    assert r["instructions"] == ["right"]  # at J0; none at the corner C0
    assert r["length_m"] == pytest.approx(19.0)
    assert plan(net, "E2", "E1")["instructions"] == ["forward"]
    assert plan(net, "E1", "E0")["instructions"] == ["right"]  # heading south, then west
    with pytest.raises(InputError, match="no node 'J9'"):
        plan(net, "E0", "J9")
    with pytest.raises(InputError, match="no path from E0 to E3"):
        plan(net, "E0", "E3")


def test_map_plan_cli_and_its_errors(tmp_path, capsys):
    path = _plan_map(tmp_path)
    assert main(["map", "plan", str(path), "E0", "E2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("route E0 -> E2: R  (right at J0;")
    assert main(["map", "plan", str(tmp_path), "0", "2", "--json"]) == 0  # the map's folder
    assert json.loads(capsys.readouterr().out)["instructions"] == ["left"]
    (tmp_path / "corrupt.json").write_text('{"format": "lowres-nav-net')
    (tmp_path / "other.json").write_text('{"format": "lowres-nav-map", "version": 1}')
    broken = json.loads(path.read_text())
    broken["edges"][0]["to"] = 42
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    cases = [(["map", "plan", str(tmp_path / "missing.json"), "0", "1"], "network map not found"),
             (["map", "plan", str(tmp_path / "corrupt.json"), "0", "1"], "corrupt JSON"),
             (["map", "plan", str(tmp_path / "other.json"), "0", "1"], "not a lowres-nav network"),
             (["map", "plan", str(tmp_path / "broken.json"), "0", "1"], "broken network map"),
             (["map", "plan", str(path), "E0", "nowhere"], "no node 'nowhere'"),
             (["map", "plan", str(path), "E0", "E3"], "no path from E0 to E3"),
             (["map", "plan", str(path), "E0"], "map plan needs MAP FROM TO")]
    for argv, words in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("lowres-nav: error: ") and err.count("\n") == 1, err
        assert words in err, err


def test_map_cli_merges_several_runs(tmp_path, capsys):
    _write_run(tmp_path / "left", _drive([(0, 10.0), (90, 6.0)]))
    _write_run(tmp_path / "right", _drive([(0, 10.0), (-90, 7.0)]))
    runs = [str(tmp_path / "left"), str(tmp_path / "right")]
    assert main(["map", *runs]) == 2  # several runs need --out
    err = capsys.readouterr().err
    assert err.startswith("lowres-nav: error: with several run folders, --out DIR")
    assert main(["map", *runs, "--out", str(tmp_path / "net"), "--plot"]) == 0
    assert "network: 4 nodes (1 junctions, 0 corners, 3 ends), 3 edges from 2 runs" in \
        capsys.readouterr().out
    assert (tmp_path / "net" / "network.png").stat().st_size > 1000
    net = load_network(tmp_path / "net" / "network.json")
    assert [n["name"] for n in net["nodes"] if n["kind"] == "junction"] == ["J0"]
    assert main(["map", runs[0], str(tmp_path / "nothing")]) == 2
    assert "run folder not found" in capsys.readouterr().err
