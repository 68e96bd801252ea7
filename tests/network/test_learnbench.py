"""The measurement helpers of lowres_nav.network.learnbench on constructed trajectories."""

from __future__ import annotations

import json
import math

import numpy as np

from lowres_nav.network.learnbench import alone_runs, ceiling, shared_frames


def _path(n=100, y=0.0, heading=0.0):
    x = np.arange(n) * 0.05
    return np.stack([x, np.full(n, y), np.full(n, heading)], axis=1)


def test_ceiling_takes_the_teach_label_of_the_nearest_pose():
    teach = _path()
    labels = ["forward"] * 50 + ["left"] * 10 + ["forward"] * 39 + [""]
    second = _path() + np.array([0.05, 0.1, 0.0])  # one frame on, 0.1 m aside
    got = ceiling(teach, labels, second)
    assert got[49:59] == ["left"] * 10
    assert got[:49] == ["forward"] * 49 and got[59:] == ["forward"] * 41  # "" as forward


def test_shared_frames_need_the_same_place_and_heading():
    a = _path()
    same = _path(y=0.3)
    other_way = _path(y=0.0, heading=math.pi)
    far = _path(y=2.0)
    assert shared_frames(a, [same]).all()
    assert not shared_frames(a, [other_way]).any()
    assert not shared_frames(a, [far]).any()


def test_alone_runs_are_completed_when_they_repeat_the_taught_branches(tmp_path):
    for seed, taken, hits in ((2, ["left", "right", "forward"], 0),
                              (3, ["left", "forward"], 0), (4, ["left", "right"], 1)):
        d = tmp_path / f"r-alone-s{seed}"
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({"route": {"taken": taken},
                                                    "collisions": hits}))
    runs = alone_runs(tmp_path, "r", ["left", "right"])
    assert [r["completed"] for r in runs] == [True, False, False]
    # told to pass one junction: only the first taught branch counts
    runs = alone_runs(tmp_path, "r", ["left", "right"], junctions=1)
    assert [r["completed"] for r in runs] == [True, True, False]
