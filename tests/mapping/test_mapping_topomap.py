"""The map: Voronoi cells of known points, landmark placement, JSON round trip, drawing."""

import json
import math

import cv2
import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.mapping.landmarks import Landmark
from lowres_nav.mapping.odometry import Path2D
from lowres_nav.mapping.topomap import (TopoMap, build_map, clip_polygon, draw_map, save_png,
                                        strip_lookahead, voronoi_cells)


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _canon(poly):
    """Vertices as a sorted set of rounded tuples (order and start do not matter)."""
    return sorted((round(float(x), 6), round(float(y), 6)) for x, y in poly)


def test_voronoi_of_a_square_grid_is_four_quadrants():
    pts = np.array([[0, 0], [2, 0], [0, 2], [2, 2]], float)
    cells = voronoi_cells(pts, (-1, 3, -1, 3))
    assert _canon(cells[0]) == _canon([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    assert _canon(cells[1]) == _canon([[1, -1], [3, -1], [3, 1], [1, 1]])
    assert _canon(cells[2]) == _canon([[-1, 1], [1, 1], [1, 3], [-1, 3]])
    assert _canon(cells[3]) == _canon([[1, 1], [3, 1], [3, 3], [1, 3]])


def test_voronoi_cells_partition_the_box_and_hold_their_points():
    rng = np.random.default_rng(3)
    pts = rng.uniform([0.5, 0.5], [9.5, 4.5], (9, 2))
    box = (0.0, 10.0, 0.0, 5.0)
    cells = voronoi_cells(pts, box)
    assert sum(_area(c) for c in cells) == pytest.approx(50.0, rel=1e-4)
    for p, c in zip(pts, cells):
        inside = cv2.pointPolygonTest(c.astype(np.float32).reshape(-1, 1, 2), (float(p[0]), float(p[1])),
                                      False)
        assert inside > 0
        # every vertex is at least as close to its own point as to any other (Voronoi property)
        for v in c:
            d_own = np.hypot(*(v - p))
            assert d_own <= np.min(np.hypot(*(v - pts).T)) + 1e-3


def test_two_points_split_at_the_bisector_and_one_point_takes_the_box():
    cells = voronoi_cells(np.array([[1.0, 1.0], [3.0, 1.0]]), (0, 4, 0, 2))
    assert _canon(cells[0]) == _canon([[0, 0], [2, 0], [2, 2], [0, 2]])
    assert _canon(cells[1]) == _canon([[2, 0], [4, 0], [4, 2], [2, 2]])
    one = voronoi_cells(np.array([[1.0, 1.0]]), (0, 4, 0, 2))
    assert _canon(one[0]) == _canon([[0, 0], [4, 0], [4, 2], [0, 2]])
    assert voronoi_cells(np.zeros((0, 2)), (0, 1, 0, 1)) == []


def test_clip_polygon_to_box():
    tri = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])
    clipped = clip_polygon(tri, (0.0, 1.0, 0.0, 1.0))
    assert _canon(clipped) == _canon([[0, 0], [1, 0], [1, 1], [0, 1]])


def test_strip_lookahead_default_camera():
    # 5-column strip of a 32-px, 64-degree image: centre column 2 is 13.5 px off axis
    focal = 16.0 / math.tan(math.radians(32.0))
    assert strip_lookahead(1.0) == pytest.approx(focal / 13.5)
    assert strip_lookahead(2.0) == pytest.approx(2 * strip_lookahead(1.0))


def _run(n_straight=300, n_turn=60):
    """Drive +x for 10 s, turn left in place, drive +y for 10 s (30 Hz, 0.4 m/s)."""
    dt = 1 / 30
    xs, ys, th, mode = [0.0], [0.0], [0.0], []
    for i in range(2 * n_straight + n_turn):
        turning = n_straight <= i < n_straight + n_turn
        mode.append("turning" if turning else "centering")
        if turning:
            th.append(th[-1] + (math.pi / 2) / n_turn)
            xs.append(xs[-1]); ys.append(ys[-1])
        else:
            th.append(th[-1])
            xs.append(xs[-1] + 0.4 * dt * math.cos(th[-1])); ys.append(ys[-1] + 0.4 * dt * math.sin(th[-1]))
    n = len(mode)
    path = Path2D(np.array(xs[:n]), np.array(ys[:n]), np.array(th[:n]))
    t = np.arange(n) * dt
    lms = [Landmark("left", 60, 2.0, 1.8, 2.2, 0.5, 20.0, 61),
           Landmark("right", 150, 5.0, 4.8, 5.2, 0.4, 15.0, 150),
           Landmark("left", 450, 15.0, 14.8, 15.2, 0.6, 25.0, 449)]
    return t, np.array(mode, dtype=object), path, lms


def test_map_nodes_links_and_landmark_placement():
    t, mode, path, lms = _run()
    m = build_map(t, mode, path, path, lms, corridor_half_width=1.0, lookahead_m=0.0)
    kinds = [n.kind for n in m.nodes]
    assert kinds.count("junction") == 1 and kinds.count("start") == 1 and kinds.count("end") == 1
    assert len(m.landmarks()) == 3 and len(m.cells) == 3 and len(m.links) == 2
    j = m.junctions()[0]
    assert j.index == 300 and j.extra["direction"] == "left"
    assert j.extra["turn_rad"] == pytest.approx(math.pi / 2, abs=0.03)
    left0, right0, left1 = m.landmarks()
    # heading +x: left is +y, right is -y, one half width from the path point
    assert left0.position == pytest.approx([path.x[60], 1.0], abs=1e-3)
    assert right0.position == pytest.approx([path.x[150], -1.0], abs=1e-3)
    # after the left turn the heading is +y: left is -x
    assert left1.position == pytest.approx([path.x[450] - 1.0, path.y[450]], abs=1e-3)
    assert left1.extra["link"] == 1 and left0.extra["link"] == 0
    # with a look-ahead the landmark moves along the path
    m2 = build_map(t, mode, path, path, lms, corridor_half_width=1.0, lookahead_m=2.0)
    assert m2.landmarks()[0].position[0] == pytest.approx(path.x[60] + 2.0, abs=0.02)


def test_map_json_round_trip_draws_identically(tmp_path):
    t, mode, path, lms = _run()
    raw = Path2D(path.x * 1.01, path.y * 0.98, path.theta)
    m = build_map(t, mode, path, raw, lms, meta={"title": "round trip"})
    m.save(tmp_path / "map.json")
    back = TopoMap.load(tmp_path / "map.json")
    assert back.to_dict() == m.to_dict()
    assert json.loads((tmp_path / "map.json").read_text())["nodes"][0]["kind"] == "start"
    a, b = draw_map(m), draw_map(back)
    assert a.shape == b.shape and a.dtype == np.uint8
    assert np.array_equal(a, b)
    save_png(a, tmp_path / "a.png")
    save_png(b, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    # something was drawn: path colour, left (red) squares and right (green) asterisks
    assert (a != 255).any(axis=2).sum() > 500
    assert ((a[:, :, 2] > 150) & (a[:, :, 0] < 80)).sum() > 20  # red
    assert ((a[:, :, 1] > 120) & (a[:, :, 2] < 80)).sum() > 5  # green


def test_loading_a_non_map_fails_clearly(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"nodes": []}')
    with pytest.raises(InputError, match="not a lowres-nav map"):
        TopoMap.load(p)
    with pytest.raises(InputError, match="not found"):
        TopoMap.load(tmp_path / "missing.json")
