"""Labelling rule on constructed trajectories; the route model's file round trip and errors."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.network.classifier import RouteModel, label_actions, load_model, train


def left_turn_path(step=0.01, before=2.0, after=2.0, turn_frames=30, sign=1.0):
    """Straight ``before`` m east, an in-place 90 deg turn over ``turn_frames`` frames,
    then ``after`` m north (``sign`` -1: south, a right turn)."""
    xs, ys, ths = [], [], []
    n = int(round(before / step))
    for k in range(n + 1):
        xs.append(k * step), ys.append(0.0), ths.append(0.0)
    for k in range(1, turn_frames + 1):
        xs.append(before), ys.append(0.0), ths.append(sign * math.pi / 2 * k / turn_frames)
    for k in range(1, int(round(after / step)) + 1):
        xs.append(before), ys.append(sign * k * step), ths.append(sign * math.pi / 2)
    return np.array(xs), np.array(ys), np.array(ths)


@pytest.mark.parametrize("rule", ["heading", "bearing"])
def test_a_left_turn_is_labelled_left_from_half_a_metre_before(rule):
    x, y, th = left_turn_path()
    labels = label_actions(x, y, th, 0.5, 15.0, rule)
    first_left = labels.index("left")
    corner = 200  # the frame at the corner (2.0 m at 1 cm a frame)
    if rule == "heading":
        assert abs(first_left - (corner - 50)) <= 1  # 0.5 m before, within one frame
    else:  # the bearing to the point 0.5 m ahead passes 15 deg later: a < 0.5/(1+tan 15)
        a = 0.5 / (1 + math.tan(math.radians(15)))
        assert abs(first_left - (corner - a / 0.01)) <= 1
    assert set(labels[:first_left]) == {"forward"}
    # left up to the corner (during the in-place turn the heading still to come shrinks
    # below the threshold), then forward again once past it
    assert set(labels[first_left:corner + 1]) == {"left"}
    assert set(labels[corner + 31:corner + 31 + 100]) == {"forward"}
    assert labels[-1] == ""  # no path left to look ahead


def test_right_turn_threshold_and_lookahead_are_configurable():
    x, y, th = left_turn_path(sign=-1.0)
    labels = label_actions(x, y, th, 0.5, 15.0)
    assert "right" in labels and "left" not in labels
    assert labels.index("right") == pytest.approx(150, abs=1)
    assert label_actions(x, y, th, 1.0, 15.0).index("right") == pytest.approx(100, abs=1)
    # a gentle 10 deg bend is forward at 15 deg, right at 5 deg
    bend = np.linspace(0, -math.radians(10), len(x))
    assert "right" not in label_actions(x, y * 0, bend, 0.5, 15.0)
    with pytest.raises(InputError):
        label_actions(x, y, th, 0.0, 15.0)


def _toy(rng, n=300):
    """Frames whose bright bar sits left / centre / right by class."""
    frames = rng.integers(40, 60, (n, 24, 32)).astype(np.uint8)
    labels = []
    for i in range(n):
        c = i % 3
        col = (4, 14, 24)[c]
        frames[i, :, col:col + 4] = 200
        labels.append(("left", "forward", "right")[c])
    return frames, labels


def test_train_predicts_and_round_trips(tmp_path, rng):
    frames, labels = _toy(rng)
    model = train(frames, labels)
    assert model.predict_many(frames) == labels
    path = tmp_path / "r.model"
    size = model.save(path)
    assert size == path.stat().st_size and size <= 6200
    back = load_model(path)
    assert back.to_bytes() == model.to_bytes()
    assert back.predict_many(frames) == labels
    a, conf = back.predict(frames[0])
    assert a == "left" and 0.33 < conf <= 1.0
    assert back.place_distance(frames) == pytest.approx(model.place_distance(frames), rel=1e-3)


def test_corrupt_and_wrong_size_models(tmp_path, rng):
    frames, labels = _toy(rng)
    data = bytearray(train(frames, labels).to_bytes())
    bad = tmp_path / "bad.model"
    flipped = bytearray(data)
    flipped[40] ^= 0xFF
    bad.write_bytes(bytes(flipped))
    with pytest.raises(InputError, match="corrupt"):
        load_model(bad)
    bad.write_bytes(b"not a model at all")
    with pytest.raises(InputError, match="not a lowres-nav route model"):
        load_model(bad)
    # a model made for 64x48 frames (header says so, checksum valid)
    import struct
    import zlib

    other = bytearray(data[:-4])
    struct.pack_into("<HH", other, 10, 64, 48)
    bad.write_bytes(bytes(other) + struct.pack("<I", zlib.crc32(bytes(other))))
    with pytest.raises(InputError, match="64x48"):
        load_model(bad)
    with pytest.raises(InputError, match="32x24"):
        RouteModel.from_bytes(bytes(data)).predict(np.zeros((48, 64), np.uint8))
    # the CLI: one line, exit 2
    r = subprocess.run([sys.executable, "-m", "lowres_nav", "route", "select", str(bad),
                        "--sequence", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.startswith("lowres-nav: error: ") and r.stderr.count("\n") == 1
