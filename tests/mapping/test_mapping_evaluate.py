"""Scoring against ground truth, finish_run, the ``map`` command, and an end-to-end sim run."""

import json
import math

import numpy as np
import pytest

from lowres_nav.cli import main
from lowres_nav.mapping import finish_run
from lowres_nav.mapping.evaluate import score_landmarks
from lowres_nav.mapping.landmarks import Landmark
from lowres_nav.mapping.odometry import Path2D
from lowres_nav.runlog import RunLog
from lowres_nav.navigator import FrameRecord


def _straight_truth(n=900, v=0.4, dt=1 / 30):
    x = 1.0 + v * dt * np.arange(n)
    return Path2D(x, np.zeros(n), np.zeros(n))


def _lm(side, index):
    return Landmark(side, index, index / 30, index / 30, index / 30, 0.5, 20.0, index)


def _frame_at(truth, x):
    return int(np.argmin(np.abs(truth.x - x)))


def test_score_counts_detected_false_missed_per_side():
    truth = _straight_truth()  # x from 1 to 13 m
    doors = [{"id": 0, "x": 4.0, "y": 1.0}, {"id": 1, "x": 8.0, "y": 1.0},
             {"id": 2, "x": 6.0, "y": -1.0}, {"id": 3, "x": 11.0, "y": -1.0},
             {"id": 4, "x": 30.0, "y": 1.0}]  # never reached: not present
    mode = np.array(["centering"] * len(truth), dtype=object)
    look = 1.9
    dets = [_lm("left", _frame_at(truth, 4.0 - look)),  # door 0: hit
            _lm("left", _frame_at(truth, 4.0 - look + 0.3)),  # door 0 again: false (duplicate)
            _lm("right", _frame_at(truth, 6.0 - look - 0.5)),  # door 2: hit within tolerance
            _lm("right", _frame_at(truth, 8.0 - look)),  # door 1 is on the left: false
            _lm("left", _frame_at(truth, 2.0))]  # nothing there: false
    table, rows = score_landmarks(dets, mode, truth, doors, half_width=1.0, lookahead_m=look)
    assert table["left"] == {"present": 2, "detected": 1, "false": 2, "missed": 1,
                             "success_rate": 0.5, "precision": pytest.approx(1 / 3, abs=1e-4)}
    assert table["right"] == {"present": 2, "detected": 1, "false": 1, "missed": 1,
                              "success_rate": 0.5, "precision": 0.5}
    assert table["total"]["present"] == 4 and table["total"]["detected"] == 2
    assert sorted(r["result"] for r in rows) == ["detected"] * 2 + ["false"] * 3 + ["missed"] * 2


def test_doors_passed_while_turning_are_not_present():
    truth = _straight_truth()
    mode = np.array(["turning"] * len(truth), dtype=object)
    table, _ = score_landmarks([], mode, truth, [{"id": 0, "x": 5.0, "y": 1.0}], half_width=1.0,
                               lookahead_m=1.9)
    assert table["left"]["present"] == 0 and table["left"]["success_rate"] is None


def test_driving_backwards_swaps_sides():
    n = 600
    x = 12.0 - 0.4 / 30 * np.arange(n)  # heading -x
    truth = Path2D(x, np.zeros(n), np.full(n, math.pi))
    mode = np.array(["homing"] * n, dtype=object)
    door = [{"id": 0, "x": 6.0, "y": 1.0}]  # the +y wall is on the robot's right
    i = int(np.argmin(np.abs(x - (6.0 + 1.9))))
    table, _ = score_landmarks([_lm("right", i)], mode, truth, door, half_width=1.0, lookahead_m=1.9)
    assert table["right"]["detected"] == 1 and table["left"]["present"] == 0


def _write_frames(run_dir, n=120):
    with RunLog(run_dir) as log:
        for i in range(n):
            vals = {f: 0.0 for f in FrameRecord.fields()}
            vals.update(index=i, t=i / 30, mode="centering", event="", light_col=None,
                        light_pixels=0, homing_shift=0, end_of_corridor=False, v=0.4)
            log.write(FrameRecord(**vals))


def test_map_without_odometry_is_a_one_line_error(tmp_path, capsys):
    _write_frames(tmp_path)
    assert main(["map", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lowres-nav: error:") and "no odometry" in err[0]
    out = finish_run(tmp_path)
    assert out["map"]["ok"] is False and "no odometry" in out["map"]["error"]
    assert main(["map", str(tmp_path / "nope")]) == 2


def test_map_from_a_replay_style_folder(tmp_path, capsys):
    _write_frames(tmp_path)
    lines = ["t,x,y,theta,v_left,v_right"] + [f"{i / 30},{0.4 * i / 30},0,0,0.4,0.4" for i in range(120)]
    (tmp_path / "odometry.csv").write_text("\n".join(lines) + "\n")
    assert main(["map", str(tmp_path), "--out", str(tmp_path / "m")]) == 0
    data = json.loads((tmp_path / "m" / "map.json").read_text())
    assert data["meta"]["odometry_source"] == "odometry.csv"
    assert [n["kind"] for n in data["nodes"]] == ["start", "end"]
    assert data["nodes"][1]["position"][0] == pytest.approx(0.4 * 119 / 30, abs=1e-3)
    assert (tmp_path / "m" / "map.png").stat().st_size > 1000


@pytest.mark.slow
def test_sim_straight_end_to_end(tmp_path):
    """`lowres-nav sim --world straight` then `lowres-nav map`: landmark bounds, same map.

    Bounds: the straight world has 3 doors a side; on seed 0 every passage
    must be found (recall 1.0 a side) with at most one false detection in all
    (precision >= 0.8), and `map` must rebuild the same map.json and map.png.
    """

    out = tmp_path / "run"
    assert main(["sim", "--world", "straight", "--seed", "0", "--out", str(out), "--no-plot"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["map"]["ok"], summary["map"]
    lt = summary["landmarks"]
    for side in ("left", "right"):
        assert lt[side]["present"] == 3, lt
        assert lt[side]["success_rate"] == 1.0, lt
        assert set(lt[side]) >= {"present", "detected", "false", "missed", "success_rate"}
    assert lt["total"]["false"] <= 1 and lt["total"]["precision"] >= 0.8, lt
    od = summary["odometry"]
    assert od["raw_final_error_m"] >= 0 and od["corrected_final_error_m"] >= 0
    first = (out / "map.json").read_bytes()
    png = (out / "map.png").read_bytes()
    assert main(["map", str(out)]) == 0
    assert (out / "map.json").read_bytes() == first
    assert (out / "map.png").read_bytes() == png
