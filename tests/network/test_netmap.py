"""The network map: merging route runs, planning on it; the corridor-axis odometry."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.mapping.odometry import Path2D, correct_heading_axes
from lowres_nav.network.follower import RouteRecord
from lowres_nav.network.netmap import build_network, load_network, plan


def _drive(legs, turn_scale=1.0, step=0.02, turn_frames=40):
    """Poses and modes for straight legs [(heading_deg, length_m)] joined by in-place
    turns; the odometry reads every turn ``turn_scale`` times its true size."""
    x = y = 0.0
    th_true = th_odo = math.radians(legs[0][0])
    rows = []  # (true x, y, th, odo x, y, th, mode, turn_done)
    ox = oy = 0.0
    for k, (hd, length) in enumerate(legs):
        if k:
            d = math.remainder(math.radians(hd) - th_true, 2 * math.pi)
            for j in range(1, turn_frames + 1):
                rows.append((x, y, th_true + d * j / turn_frames, ox, oy,
                             th_odo + turn_scale * d * j / turn_frames, "turning", j == turn_frames))
            th_true += d
            th_odo += turn_scale * d
        for _ in range(int(round(length / step))):
            x += step * math.cos(th_true)
            y += step * math.sin(th_true)
            ox += step * math.cos(th_odo)
            oy += step * math.sin(th_odo)
            rows.append((x, y, th_true, ox, oy, th_odo, "centering", False))
    return rows


def test_axis_correction_removes_a_turn_error():
    rows = _drive([(0, 10.0), (90, 10.0)], turn_scale=85 / 90)
    t = np.arange(len(rows)) / 30
    mode = np.array([r[6] for r in rows], dtype=object)
    raw = Path2D(*(np.array([r[k] for r in rows]) for k in (3, 4, 5)))
    corr = correct_heading_axes(t, mode, raw)
    truth = Path2D(*(np.array([r[k] for r in rows]) for k in (0, 1, 2)))
    assert raw.final_error(truth) > 0.8
    assert corr.final_error(truth) < 0.05
    assert corr.theta[-1] == pytest.approx(math.pi / 2, abs=1e-3)


def _write_run(folder, rows, places):
    """A route run folder: frames.csv (RouteRecord columns) and trajectory.csv.
    ``places``: frame indices where the follower used an instruction."""
    folder.mkdir()
    cols = RouteRecord.fields()
    instr = 0
    with open(folder / "frames.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for i, r in enumerate(rows):
            instr += i in places
            row = {c: "" for c in cols}
            row.update(index=i, t=i / 30, mode=r[6], event="route_left_done" if r[7] else "",
                       instruction=instr, omega=0.0, v=0.4)
            w.writerow([row[c] for c in cols])
    with open(folder / "trajectory.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("index", "t", "x", "y", "theta", "odom_x", "odom_y", "odom_theta"))
        for i, r in enumerate(rows):
            w.writerow((i, i / 30, *r[:6]))


def test_two_runs_merge_into_one_graph_and_plan(tmp_path):
    # run A: 10 m east, left at a junction, 8 m north; run B: the same with a smaller
    # odometry turn error and a junction counted a little later
    a = _drive([(0, 10.0), (90, 8.0)], turn_scale=0.97)
    b = _drive([(0, 10.0), (90, 8.0)], turn_scale=1.02)
    corner = 500  # the frame at the end of the first leg
    _write_run(tmp_path / "a", a, {corner + 1})
    _write_run(tmp_path / "b", b, {corner + 3})
    net = build_network([tmp_path / "a", tmp_path / "b"])
    kinds = [n["kind"] for n in net["nodes"]]
    assert len(net["nodes"]) == 3 and kinds.count("junction") == 1
    j = net["nodes"][kinds.index("junction")]
    assert math.hypot(j["x"] - 10.0, j["y"]) < 0.2
    assert j["directions"] == ["north", "west"]
    lengths = sorted(e["length_m"] for e in net["edges"])
    assert lengths == pytest.approx([8.0, 10.0], abs=0.1)
    assert all(e["runs"] == 2 for e in net["edges"])
    out = tmp_path / "net.json"
    out.write_text(__import__("json").dumps(net))
    net2 = load_network(out)
    start = 0
    end = [n["id"] for n in net2["nodes"] if n["kind"] != "junction" and n["id"] != 0][0]
    assert plan(net2, start, end)["instructions"] == ["left"]
    assert plan(net2, end, start)["instructions"] == ["right"]
    with pytest.raises(InputError):
        plan(net2, 0, 99)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(InputError):
        load_network(tmp_path / "bad.json")
