"""The side-opening percept on constructed frames; route parsing; ground-truth scoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lowres_nav.errors import UsageError
from lowres_nav.network.follower import RouteRecord, parse_route
from lowres_nav.network.percepts import floor_rows
from lowres_nav.network.score import junction_passages, score_route
from lowres_nav.sim.world import parse_world


def corridor_frame(floor_left: int = 2, floor_right: int = 2, wall: int = 150, floor: int = 60,
                   door_left: bool = False) -> np.ndarray:
    """24x32: walls above, floor below; the outer 5 columns of each side show
    ``floor_*`` rows of floor at the bottom (the centre shows more, as a corridor)."""
    img = np.full((24, 32), wall, np.uint8)
    img[-6:, 5:27] = floor  # the floor ahead
    img[24 - floor_left:, :5] = floor
    img[24 - floor_right:, 27:] = floor
    if door_left:
        img[6:, :5] = floor + 5  # a dark door from the floor far up
    return img


def test_floor_rows_counts_the_floor_at_the_outer_columns():
    assert floor_rows(corridor_frame(2, 2)) == (2.0, 2.0)
    left, right = floor_rows(corridor_frame(5, 2))
    assert left == 5.0 and right == 2.0
    # half the strip's columns raised: a fraction of a row
    img = corridor_frame(2, 2)
    img[19:, 30:] = 60
    assert floor_rows(img)[1] == pytest.approx(2 + 0.4 * 3)


def test_floor_rows_a_door_is_much_higher_than_an_opening():
    left, right = floor_rows(corridor_frame(2, 2, door_left=True))
    assert math.isnan(left) and right == 2.0  # no wall in the strip to compare with
    img = corridor_frame(2, 2)
    img[14:, :2] = 65  # a door in two of the strip's columns, its top below the middle rows
    assert math.isnan(floor_rows(img)[0])
    img[14:, :2] = 150
    img[19:, :2] = 60  # the same columns seeing 5 rows of floor: an opening's rise
    assert floor_rows(img)[0] == pytest.approx(2 + 0.4 * 3)


def test_floor_rows_without_contrast_is_nan_and_bad_shapes_raise():
    flat = np.full((24, 32), 100, np.uint8)
    assert all(math.isnan(v) for v in floor_rows(flat))
    with pytest.raises(ValueError):
        floor_rows(np.zeros((24, 8)))


def test_parse_route():
    assert parse_route("L,F,R") == ["left", "forward", "right"]
    assert parse_route(" left, Forward ,r ") == ["left", "forward", "right"]
    for bad in ("L,X", "", ",,"):
        with pytest.raises(UsageError):
            parse_route(bad)


def test_route_record_columns_extend_frames_csv():
    cols = RouteRecord.fields()
    assert cols[:3] == ("index", "t", "mode")
    assert {"action", "action_confidence", "route_state", "floor_left"} <= set(cols)


def _plus_world():
    data = {"segments": [{"name": "h", "start": [0, 0], "end": [20, 0], "width": 2.0},
                         {"name": "v", "start": [10, -8], "end": [10, 8], "width": 2.0}],
            "goal": {"distance_m": 5.0}}
    return parse_world(data, "plus.toml")


def _path(points, step=0.05):
    """Poses along straight pieces between points, heading along each piece."""
    poses = []
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:]):
        n = max(1, int(math.hypot(x1 - x0, y1 - y0) / step))
        th = math.atan2(y1 - y0, x1 - x0)
        poses += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n, th) for k in range(n)]
    return poses


def test_score_route_left_turn_and_forward():
    w = _plus_world()
    left = _path([(2, 0), (10, 0), (10, 6)])
    assert [p["action"] for p in junction_passages(w, left)] == ["left"]
    s = score_route(w, left, ["left"], collided=False)
    assert s["taken"] == ["left"] and s["completed"]
    assert not score_route(w, left, ["right"], collided=False)["completed"]
    assert not score_route(w, left, ["left"], collided=True)["completed"]
    straight = _path([(2, 0), (18, 0)])
    assert score_route(w, straight, ["forward"], collided=False)["taken"] == ["forward"]
    # stopped inside the junction square: not completed
    assert not score_route(w, _path([(2, 0), (10.2, 0)]), ["forward"], False)["completed"]


def test_floor_ahead_sees_a_wall_close_ahead():
    from lowres_nav.network.percepts import floor_ahead

    open_ahead = corridor_frame(2, 2)  # 6 rows of floor in the centre
    assert floor_ahead(open_ahead) == 6.0
    blocked = corridor_frame(2, 2)
    blocked[-6:, 5:27] = 150  # an end wall down to the bottom row in the centre
    blocked[-1:, 12:20] = 60  # one row of floor left
    assert floor_ahead(blocked) == 1.0
    assert math.isnan(floor_ahead(np.full((24, 32), 90, np.uint8)))
