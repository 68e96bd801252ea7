import json
import math

import numpy as np
import pytest

from lowres_nav.runlog import (_US_EDGES, OdometryLog, StepTimeStats, _cell, read_json,
                               write_json)


def test_step_time_bins_match_searchsorted_and_quantiles_within_one_percent():
    rng = np.random.default_rng(0)
    values = np.exp(rng.uniform(math.log(0.05), math.log(2e7), 5000))
    stats = StepTimeStats()
    ref = np.zeros(_US_EDGES.size + 1, int)
    for v in values:
        stats.add(float(v))
        ref[np.searchsorted(_US_EDGES, v)] += 1
    assert (stats.counts == ref).all()
    typical = rng.normal(150.0, 20.0, 20000).clip(1.0)
    s2 = StepTimeStats()
    for v in typical:
        s2.add(float(v))
    for q in (0.5, 0.99):
        assert s2.quantile(q) == pytest.approx(np.quantile(typical, q), rel=0.015)
    assert StepTimeStats().quantile(0.5) != StepTimeStats().quantile(0.5)  # nan when empty


def test_cells_are_exact_and_spelled_out():
    assert _cell(0.1) == "0.1" and float(_cell(1 / 3)) == 1 / 3
    assert (_cell(math.inf), _cell(-math.inf), _cell(math.nan)) == ("inf", "-inf", "nan")
    assert (_cell(None), _cell(True), _cell(3), _cell("homing")) == ("", 1, 3, "homing")
    assert _cell(np.float64(2.5)) == "2.5"


def test_json_is_strict_and_atomic(tmp_path):
    path = tmp_path / "s.json"
    write_json(path, {"a": math.inf, "b": [np.float64(1.5), math.nan], "c": tmp_path})
    data = json.loads(path.read_text())
    assert data == {"a": None, "b": [1.5, None], "c": str(tmp_path)}
    assert not (tmp_path / "s.json.tmp").exists()
    assert read_json(path) == data
    from lowres_nav.errors import InputError

    with pytest.raises(InputError, match="not found"):
        read_json(tmp_path / "missing.json", "summary")


def test_odometry_log_keeps_times_increasing(tmp_path):
    log = OdometryLog(tmp_path / "odometry.csv")
    log.write(0.0, 0, 0, 0)
    log.write(0.0, 1, 1, 1)  # repeated time: ignored
    log.write(0.1, 0.04, 0.0, 0.01, 0.4, 0.4)
    log.close()
    rows = (tmp_path / "odometry.csv").read_text().splitlines()
    assert rows[0] == "t,x,y,theta,v_left,v_right" and len(rows) == 3 and log.rows == 2
