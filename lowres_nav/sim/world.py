"""The simulated building: corridor floor plan, lights, surfaces, landmarks, goal.

A world is a plain-text TOML file (see ``lowres_nav/sim/worlds/*.toml`` and the
README section "Simulator world format"). Units: metres, degrees in the file
(converted to radians here), grey levels (0-255 at exposure 1) for albedo and
brightness. World frame: x, y on the floor (metres), z up; headings in radians,
counter-clockwise from +x (REP 103).

Corridor segments are axis-aligned rectangles around a centre-line
``start -> end`` of a given ``width``. An end point that lies on another
segment's centre-line is a *joint* and the rectangle is extended past it by the
other corridor's half width, so L-turns, T-junctions and closed loops join
cleanly. The walls are the boundary of the union of the rectangles, split into
straight pieces; each piece knows whether it is a side wall or an end wall
("cap") of its segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import numpy as np

from ..errors import InputError, UsageError
from .camera import CameraSpec, resolve_camera

__all__ = ["CameraSpec", "Goal", "Junction", "Light", "OdometryErrors", "Segment", "Surface", "Wall",
           "WallFeature", "World", "builtin_worlds", "load_world", "parse_world"]

_EPS = 1e-6
STYLES = ("textured", "blank", "dark")
#: lux: the light level the worlds' grey levels are written for (a lit office corridor);
#: a world's ``illuminance_lux`` scales its scene radiance by illuminance_lux / REFERENCE_LUX
REFERENCE_LUX = 300.0
LIGHTING = ("flat", "lights")


# ---------------------------------------------------------------------------
# data classes
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Surface:
    """Appearance of a wall, floor, ceiling or end wall.

    ``style`` is ``textured``, ``blank`` or ``dark``; ``albedo`` is the grey
    level (0-255 at exposure 1) of the plain surface; ``contrast`` the peak to
    peak grey-level variation of the texture.
    """

    style: str = "textured"
    albedo: float = 150.0
    contrast: float = 40.0

    @property
    def effective_albedo(self) -> float:
        """Grey level actually used: ``dark`` surfaces are capped at 40."""
        return min(self.albedo, 40.0) if self.style == "dark" else self.albedo


LIGHT_KINDS = ("panel", "recessed", "downlight")
LIGHT_SHAPES = ("rect", "round")
#: per kind: (length_m, width_m, brightness in grey levels at exposure 1, shape)
LIGHT_DEFAULTS = {
    "panel": (1.2, 0.6, 600.0, "rect"),      # a long diffuser panel (the worlds' original light)
    "recessed": (0.6, 0.6, 800.0, "rect"),   # a 600 x 600 mm troffer with a louvre grid
    "downlight": (0.15, 0.15, 2000.0, "round"),  # a small LED downlight
}


@dataclass(frozen=True)
class Light:
    """One ceiling light: centre (x, y) metres, size along x and y (metres).

    ``brightness`` is its grey level at exposure 1 (above 255 saturates and
    blooms; the physical cameras read it as linear radiance, see
    :func:`lowres_nav.sim.camera.grey_to_linear`); ``on`` False renders it as a
    dark fixture. ``kind`` is ``panel``, ``recessed`` (drawn with a louvre grid)
    or ``downlight``; ``shape`` ``rect`` or ``round`` (a disc of diameter
    ``size_x``).
    """

    x: float
    y: float
    size_x: float
    size_y: float
    brightness: float
    on: bool
    segment: str
    row: float  # lateral offset of its row from the centre-line, m (+ left)
    index: int
    kind: str = "panel"
    shape: str = "rect"


@dataclass(frozen=True)
class WallFeature:
    """A rectangle painted on a wall: a door (landmark) or a bright distractor.

    ``side`` is ``left``/``right`` (side walls, relative to the segment
    direction) or ``start``/``end`` (the segment's end walls). ``at_m`` is the
    centre position along the segment from its start (side walls) or the
    lateral offset from the centre-line, + left (end walls). ``x``, ``y`` is the
    centre of the feature on the wall in world coordinates (metres).
    """

    kind: str  # "door", "lit-box", "glass", "poster"
    segment: str
    side: str
    at_m: float
    width_m: float
    z_m: float
    height_m: float
    contrast: float  # door: grey-level difference to the wall
    brightness: float  # distractors: grey level of the bright part
    x: float
    y: float
    id: int = 0

    @property
    def is_landmark(self) -> bool:
        return self.kind == "door"


@dataclass
class Segment:
    """A straight corridor: centre-line ``start -> end`` (metres), ``width`` m."""

    name: str
    start: np.ndarray
    end: np.ndarray
    width: float
    lights_spec: list[dict] = field(default_factory=list)
    doors_spec: list[dict] = field(default_factory=list)
    distractors_spec: list[dict] = field(default_factory=list)
    # derived
    ext_start: float = 0.0  # m the rectangle extends behind start (joint)
    ext_end: float = 0.0  # m the rectangle extends past end (joint)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end - self.start))

    @property
    def direction(self) -> np.ndarray:
        """Unit vector start -> end."""
        return (self.end - self.start) / self.length

    @property
    def left(self) -> np.ndarray:
        """Unit normal pointing to the left of the direction."""
        d = self.direction
        return np.array([-d[1], d[0]])

    @property
    def heading(self) -> float:
        """Direction of the centre-line, rad."""
        d = self.direction
        return math.atan2(d[1], d[0])

    def rect(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the free space of this segment, metres."""
        d, n, h = self.direction, self.left, 0.5 * self.width
        a = self.start - d * self.ext_start
        b = self.end + d * self.ext_end
        pts = np.array([a + n * h, a - n * h, b + n * h, b - n * h])
        return (float(pts[:, 0].min()), float(pts[:, 0].max()),
                float(pts[:, 1].min()), float(pts[:, 1].max()))

    def local(self, x: float, y: float) -> tuple[float, float]:
        """(along m from start, lateral m from centre-line, + left) of a point."""
        p = np.array([x, y]) - self.start
        return float(p @ self.direction), float(p @ self.left)

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        xmin, xmax, ymin, ymax = self.rect()
        return (xmin - margin <= x <= xmax + margin) and (ymin - margin <= y <= ymax + margin)


@dataclass(frozen=True)
class Wall:
    """A straight wall piece from ``p0`` to ``p1`` (metres).

    ``normal`` is the unit normal pointing into the free space; ``kind`` is
    ``side`` or ``cap`` (an end wall of ``segment``).
    """

    p0: tuple[float, float]
    p1: tuple[float, float]
    normal: tuple[float, float]
    kind: str
    segment: str

    @property
    def length(self) -> float:
        return math.hypot(self.p1[0] - self.p0[0], self.p1[1] - self.p0[1])


@dataclass(frozen=True)
class OdometryErrors:
    """How the wheel odometry lies.

    ``wheel_radius_error_left/right``: true radius / nominal - 1 (fractions;
    positive = the robot travels farther than its encoders say);
    ``wheel_radius_spread``: std of an extra per-seed draw added to each;
    ``track_error``: true track / nominal - 1; ``slip_std``: stationary std of
    the random per-wheel slip fraction (correlation time ``slip_tau_s`` s).
    """

    wheel_radius_error_left: float = 0.0
    wheel_radius_error_right: float = 0.0
    wheel_radius_spread: float = 0.0
    track_error: float = 0.0
    slip_std: float = 0.0
    slip_tau_s: float = 0.5


@dataclass(frozen=True)
class Goal:
    """Success definition; every criterion given must be met, without collision.

    ``points`` + ``radius_m``: reach within ``radius_m`` of any of the points;
    ``distance_m``: drive that far (true path length); ``end_detection``: the
    navigator declares end-of-corridor while the end of the corridor (the first
    wall along the corridor axis, in the direction of travel) is closer than
    ``end_max_wall_m`` metres.
    """

    points: tuple[tuple[float, float], ...] = ()
    radius_m: float = 1.0
    distance_m: float | None = None
    end_detection: bool = False
    end_max_wall_m: float = 5.0

    def describe(self) -> str:
        parts = []
        if self.points:
            pts = " or ".join(f"({x:g}, {y:g})" for x, y in self.points)
            parts.append(f"reach within {self.radius_m:g} m of {pts}")
        if self.distance_m is not None:
            parts.append(f"drive {self.distance_m:g} m")
        if self.end_detection:
            parts.append(f"detect the corridor end within {self.end_max_wall_m:g} m of the wall")
        return (" and ".join(parts) or "no goal") + ", without collision"


#: the four corridor directions of an axis-aligned network, name -> heading (rad)
COMPASS = {"east": 0.0, "north": math.pi / 2, "west": math.pi, "south": -math.pi / 2}


@dataclass(frozen=True)
class Junction:
    """A junction square of the network (ground truth).

    Derived from the floor plan: where two perpendicular centre-lines meet, the
    square is the overlap of the two corridors' free space (``x0..x1``,
    ``y0..y1``). ``branches`` are the compass directions (``east``, ``north``,
    ``west``, ``south``) in which free corridor leaves the square; ``kind`` is
    ``X`` (four branches), ``T`` (three) or ``L`` (a corner, two at right angles).
    ``name`` is ``J0``, ``J1``, ... in order of x then y, unless a
    ``[[junctions]]`` table of the world file names it.
    """

    name: str
    x: float
    y: float
    x0: float
    x1: float
    y0: float
    y1: float
    branches: tuple[str, ...]
    kind: str
    segments: tuple[str, ...]

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (self.x0 - margin <= x <= self.x1 + margin
                and self.y0 - margin <= y <= self.y1 + margin)

    def branch_headings(self) -> dict[str, float]:
        return {b: COMPASS[b] for b in self.branches}


def compass_of(theta: float) -> str:
    """The compass direction (east/north/west/south) nearest heading ``theta`` rad."""
    return min(COMPASS, key=lambda k: abs(math.remainder(theta - COMPASS[k], 2 * math.pi)))


def action_between(heading_in: str, heading_out: str) -> str:
    """``forward``, ``left``, ``right`` or ``back``: the turn from one compass direction
    to another (left = counter-clockwise)."""
    d = math.remainder(COMPASS[heading_out] - COMPASS[heading_in], 2 * math.pi)
    if abs(d) < 0.1:
        return "forward"
    if abs(abs(d) - math.pi) < 0.1:
        return "back"
    return "left" if d > 0 else "right"


@dataclass
class World:
    """A parsed world: floor plan, appearance, lights, features, robot, goal."""

    name: str
    description: str
    expected: str  # "ok" or "known-failure"
    note: str
    ceiling_m: float
    seconds: float
    segments: list[Segment]
    walls: list[Wall]
    lights: list[Light]
    features: list[WallFeature]
    wall_surface: Surface
    end_wall_surface: Surface
    floor_surface: Surface
    ceiling_surface: Surface
    camera: CameraSpec
    start_pose: tuple[float, float, float]  # x m, y m, theta rad
    start_jitter_m: float
    start_jitter_rad: float
    robot_radius_m: float
    drive: dict[str, Any]
    odometry: OdometryErrors
    goal: Goal
    texture_seed: int
    source: str = ""
    camera_table: dict[str, Any] = field(default_factory=dict)  # the file's [camera] keys
    lighting: str = "flat"  # flat: surfaces show their albedo; lights: lit by the fixtures
    ambient: float = 0.3  # with lighting = "lights": the share of light that is not direct
    #: lux, the light on the scene: the radiance is the grey levels x illuminance_lux /
    #: REFERENCE_LUX (1-5 lux: a corridor at night; 300: as the file's grey levels say)
    illuminance_lux: float = REFERENCE_LUX
    #: junction squares (derived from the segments, see :func:`find_junctions`)
    junctions: list[Junction] = field(default_factory=list)

    def junction_at(self, x: float, y: float, margin: float = 0.0) -> Junction | None:
        """The junction whose square contains (x, y) (within ``margin`` m), else None."""
        for j in self.junctions:
            if j.contains(x, y, margin):
                return j
        return None

    @property
    def radiance_scale(self) -> float:
        """Factor from the world's grey levels to its scene radiance at this light level (1)."""
        return self.illuminance_lux / REFERENCE_LUX

    def with_camera(self, profile: str | None) -> "World":
        """This world seen through camera ``profile`` (the world's own [camera] keys
        still override it); ``None`` keeps the world's camera."""
        if profile is None:
            return self
        cam = resolve_camera(self.camera_table, profile, f"{self.source or self.name}: [camera]")
        return replace(self, camera=cam)

    # -- queries -------------------------------------------------------------
    @property
    def landmarks(self) -> list[WallFeature]:
        """Ground-truth landmarks (doors) with world coordinates and side."""
        return [f for f in self.features if f.is_landmark]

    def segment(self, name: str) -> Segment:
        for s in self.segments:
            if s.name == name:
                return s
        raise KeyError(name)

    def bounds(self, margin: float = 0.5) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of all free space plus ``margin`` metres."""
        r = np.array([s.rect() for s in self.segments])
        return (float(r[:, 0].min() - margin), float(r[:, 1].max() + margin),
                float(r[:, 2].min() - margin), float(r[:, 3].max() + margin))

    def inside(self, x: float, y: float) -> bool:
        """True if (x, y) is in the free space (inside some corridor)."""
        return any(s.contains(x, y) for s in self.segments)

    def wall_array(self) -> np.ndarray:
        """(N, 4) array of wall pieces x0, y0, x1, y1 in metres."""
        return np.array([[*w.p0, *w.p1] for w in self.walls], dtype=np.float64)

    def distance_to_walls(self, x: float, y: float) -> float:
        """Shortest distance (m) from a point to any wall piece."""
        w = self.wall_array()
        p0, d = w[:, :2], w[:, 2:] - w[:, :2]
        t = np.clip(((np.array([x, y]) - p0) * d).sum(1) / (d * d).sum(1), 0.0, 1.0)
        q = p0 + d * t[:, None]
        return float(np.hypot(q[:, 0] - x, q[:, 1] - y).min())

    def ray_distance(self, x: float, y: float, theta: float) -> float:
        """Distance (m) along heading ``theta`` (rad) to the first wall; inf if none."""
        w = self.wall_array()
        o = np.array([x, y])
        d = np.array([math.cos(theta), math.sin(theta)])
        p0, e = w[:, :2], w[:, 2:] - w[:, :2]
        denom = d[0] * e[:, 1] - d[1] * e[:, 0]
        q = p0 - o
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (q[:, 0] * e[:, 1] - q[:, 1] * e[:, 0]) / denom
            u = (q[:, 0] * d[1] - q[:, 1] * d[0]) / denom
        ok = (np.abs(denom) > 1e-12) & (s > 0) & (u >= -1e-9) & (u <= 1 + 1e-9)
        return float(s[ok].min()) if ok.any() else math.inf

    def to_dict(self) -> dict[str, Any]:
        """Ground truth as plain data (for truth.json and the mapping work)."""
        return {
            "name": self.name,
            "ceiling_m": self.ceiling_m,
            "segments": [{"name": s.name, "start": s.start.tolist(), "end": s.end.tolist(),
                          "width_m": s.width, "rect": list(s.rect())} for s in self.segments],
            "walls": [{"p0": list(w.p0), "p1": list(w.p1), "kind": w.kind, "segment": w.segment}
                      for w in self.walls],
            "landmarks": [{"id": f.id, "kind": f.kind, "segment": f.segment, "side": f.side,
                           "at_m": f.at_m, "x": f.x, "y": f.y, "width_m": f.width_m,
                           "height_m": f.height_m, "contrast": f.contrast}
                          for f in self.landmarks],
            "distractors": [{"kind": f.kind, "segment": f.segment, "side": f.side, "x": f.x,
                             "y": f.y, "width_m": f.width_m, "z_m": f.z_m,
                             "height_m": f.height_m, "brightness": f.brightness}
                            for f in self.features if not f.is_landmark],
            "lights": [{"x": li.x, "y": li.y, "size_x": li.size_x, "size_y": li.size_y,
                        "on": li.on, "segment": li.segment, "kind": li.kind, "shape": li.shape,
                        "brightness": li.brightness} for li in self.lights],
            "junctions": [{"name": j.name, "x": j.x, "y": j.y, "square": [j.x0, j.x1, j.y0, j.y1],
                           "kind": j.kind, "branches": list(j.branches),
                           "segments": list(j.segments)} for j in self.junctions],
            "start_pose": list(self.start_pose),
            "goal": {"points": [list(p) for p in self.goal.points],
                     "radius_m": self.goal.radius_m, "distance_m": self.goal.distance_m,
                     "end_detection": self.goal.end_detection,
                     "end_max_wall_m": self.goal.end_max_wall_m},
        }


# ---------------------------------------------------------------------------
# geometry: union boundary of axis-aligned rectangles
# ---------------------------------------------------------------------------
def _inside_any(rects: list[tuple[float, float, float, float]], x: float, y: float) -> bool:
    return any(r[0] < x < r[1] and r[2] < y < r[3] for r in rects)


def union_walls(segments: list[Segment]) -> list[Wall]:
    """Boundary of the union of the segments' rectangles as wall pieces.

    Every rectangle edge is cut at the other rectangles' edge coordinates; a
    piece is a wall when exactly one of its two sides is free space. Pieces on
    the same line, facing the same way, of the same kind and segment are merged.
    """
    rects = [s.rect() for s in segments]
    xs = sorted({v for r in rects for v in (r[0], r[1])})
    ys = sorted({v for r in rects for v in (r[2], r[3])})
    probe = 1e-4
    pieces: dict[tuple, list[tuple[float, float]]] = {}
    for seg, (x0, x1, y0, y1) in zip(segments, rects):
        horizontal_dir = abs(seg.direction[0]) > 0.5  # segment runs along x
        # horizontal edges (y = const), running along x
        for y in (y0, y1):
            kind = "side" if horizontal_dir else "cap"
            cuts = [x0] + [v for v in xs if x0 < v < x1] + [x1]
            for a, b in zip(cuts[:-1], cuts[1:]):
                m = 0.5 * (a + b)
                up, down = _inside_any(rects, m, y + probe), _inside_any(rects, m, y - probe)
                if up != down:
                    ny = 1.0 if up else -1.0
                    pieces.setdefault(("h", round(y, 9), ny, kind, seg.name), []).append((a, b))
        for x in (x0, x1):
            kind = "cap" if horizontal_dir else "side"
            cuts = [y0] + [v for v in ys if y0 < v < y1] + [y1]
            for a, b in zip(cuts[:-1], cuts[1:]):
                m = 0.5 * (a + b)
                right, left = _inside_any(rects, x + probe, m), _inside_any(rects, x - probe, m)
                if right != left:
                    nx = 1.0 if right else -1.0
                    pieces.setdefault(("v", round(x, 9), nx, kind, seg.name), []).append((a, b))
    # the same piece can come from two rectangles sharing a line: keep it once
    seen: set[tuple] = set()
    walls: list[Wall] = []
    for key in sorted(pieces, key=str):
        orient, c, nsign, kind, segname = key
        ivs = sorted(pieces[key])
        merged: list[list[float]] = []
        for a, b in ivs:
            if merged and a <= merged[-1][1] + _EPS:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        for a, b in merged:
            ident = (orient, c, nsign, round(a, 6), round(b, 6))
            if ident in seen:
                continue
            seen.add(ident)
            if orient == "h":
                walls.append(Wall((a, c), (b, c), (0.0, nsign), kind, segname))
            else:
                walls.append(Wall((c, a), (c, b), (nsign, 0.0), kind, segname))
    _drop_duplicate_overlaps(walls)
    return walls


def _drop_duplicate_overlaps(walls: list[Wall]) -> None:
    """Remove pieces fully covered by another piece on the same line and facing."""
    keep = []
    for i, w in enumerate(walls):
        covered = False
        for j, o in enumerate(walls):
            if i == j or o.normal != w.normal:
                continue
            if w.p0[1] == w.p1[1] == o.p0[1] == o.p1[1]:  # horizontal on same y
                a, b = sorted((w.p0[0], w.p1[0]))
                c, d = sorted((o.p0[0], o.p1[0]))
            elif w.p0[0] == w.p1[0] == o.p0[0] == o.p1[0]:
                a, b = sorted((w.p0[1], w.p1[1]))
                c, d = sorted((o.p0[1], o.p1[1]))
            else:
                continue
            if c - _EPS <= a and b <= d + _EPS and ((d - c) > (b - a) + _EPS or j < i):
                covered = True
                break
        if not covered:
            keep.append(w)
    walls[:] = keep


# ---------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------
def _num(d: dict, key: str, default: Any, where: str, *, positive: bool = False,
         nonneg: bool = False) -> Any:
    value = d.get(key, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: '{key}' must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{where}: '{key}' must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise InputError(f"{where}: '{key}' must be >= 0, got {value!r}")
    return float(value)


def _point(value: Any, where: str, n: int = 2) -> np.ndarray:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise InputError(f"{where}: expected a list of {n} numbers, got {value!r}")
    return np.array([float(v) for v in value])


def _check_keys(d: dict, allowed: set[str], where: str) -> None:
    for key in d:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r} (allowed: {', '.join(sorted(allowed))})")


def _surface(d: dict | None, default: Surface, where: str) -> Surface:
    if d is None:
        return default
    if isinstance(d, str):
        d = {"style": d}
    _check_keys(d, {"style", "albedo", "contrast"}, where)
    style = d.get("style", default.style)
    if style not in STYLES:
        raise InputError(f"{where}: style must be one of {', '.join(STYLES)}, got {style!r}")
    return Surface(style, _num(d, "albedo", default.albedo, where, nonneg=True),
                   _num(d, "contrast", default.contrast, where, nonneg=True))


_TOP_KEYS = {"name", "description", "expected", "note", "ceiling_m", "seconds", "texture_seed",
             "illuminance_lux", "appearance", "camera", "robot", "odometry", "goal", "segments",
             "junctions"}
_SEG_KEYS = {"name", "start", "end", "width", "lights", "doors", "distractors"}
_LIGHT_KEYS = {"kind", "shape", "offset_m", "first_m", "spacing_m", "length_m", "width_m",
               "brightness", "brightness_jitter", "off", "absent", "count"}
_DOOR_KEYS = {"side", "at_m", "width_m", "height_m", "contrast"}
_DIST_KEYS = {"kind", "side", "at_m", "width_m", "z_m", "height_m", "brightness"}


def parse_world(data: dict[str, Any], source: str = "world",
                camera_profile: str | None = None) -> World:
    """Build a :class:`World` from parsed TOML; errors name the file and key.

    ``camera_profile`` (e.g. from ``--camera``) replaces the profile the file's
    ``[camera]`` table names (default ``webcam``); the table's other keys
    override the profile's values either way.
    """
    _check_keys(data, _TOP_KEYS, source)
    name = str(data.get("name", Path(source).stem))
    expected = data.get("expected", "ok")
    if expected not in ("ok", "known-failure"):
        raise InputError(f"{source}: 'expected' must be \"ok\" or \"known-failure\", got {expected!r}")
    ceiling = _num(data, "ceiling_m", 2.7, source, positive=True)
    seconds = _num(data, "seconds", 60.0, source, positive=True)

    raw_segments = data.get("segments")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise InputError(f"{source}: needs at least one [[segments]] table")
    segments: list[Segment] = []
    for i, sd in enumerate(raw_segments):
        where = f"{source}: segments[{i}]"
        _check_keys(sd, _SEG_KEYS, where)
        start, end = _point(sd.get("start"), f"{where}.start"), _point(sd.get("end"), f"{where}.end")
        delta = end - start
        if np.linalg.norm(delta) < 0.1:
            raise InputError(f"{where}: start and end must be at least 0.1 m apart")
        if abs(delta[0]) > _EPS and abs(delta[1]) > _EPS:
            raise InputError(f"{where}: segments must be axis-aligned (start and end share x or y)")
        seg = Segment(str(sd.get("name", f"S{i}")), start, end,
                      _num(sd, "width", 2.0, where, positive=True),
                      list(sd.get("lights", [])), list(sd.get("doors", [])),
                      list(sd.get("distractors", [])))
        segments.append(seg)
    if len({s.name for s in segments}) != len(segments):
        raise InputError(f"{source}: segment names must be unique")
    _resolve_joints(segments)
    walls = union_walls(segments)
    junctions = _name_junctions(find_junctions(segments), data.get("junctions", []), source)

    texture_seed = data.get("texture_seed", 1)
    if isinstance(texture_seed, bool) or not isinstance(texture_seed, int):
        raise InputError(f"{source}: 'texture_seed' must be a whole number, got {texture_seed!r}")
    lights = _build_lights(segments, source, texture_seed)
    features = _build_features(segments, source)

    app = data.get("appearance", {})
    _check_keys(app, {"wall", "end_wall", "floor", "ceiling", "lighting", "ambient"},
                f"{source}: [appearance]")
    lighting = app.get("lighting", "flat")
    if lighting not in LIGHTING:
        raise InputError(f"{source}: [appearance] lighting must be one of {', '.join(LIGHTING)}, "
                         f"got {lighting!r}")
    ambient = _num(app, "ambient", 0.3, f"{source}: [appearance]", nonneg=True)
    if ambient > 1:
        raise InputError(f"{source}: [appearance] 'ambient' must be within 0..1, got {ambient!r}")
    wall_s = _surface(app.get("wall"), Surface("textured", 150.0, 40.0), f"{source}: appearance.wall")
    end_s = _surface(app.get("end_wall"), wall_s, f"{source}: appearance.end_wall")
    floor_s = _surface(app.get("floor"), Surface("textured", 80.0, 40.0), f"{source}: appearance.floor")
    ceil_s = _surface(app.get("ceiling"), Surface("textured", 105.0, 20.0),
                      f"{source}: appearance.ceiling")

    cam_d = data.get("camera", {})
    where = f"{source}: [camera]"
    if not isinstance(cam_d, dict):
        raise InputError(f"{where}: must be a table")
    camera = resolve_camera(cam_d, camera_profile, where)
    if camera.height_m >= ceiling:
        raise InputError(f"{where}: height_m must be below the ceiling ({ceiling} m)")

    rob = data.get("robot", {})
    where = f"{source}: [robot]"
    _check_keys(rob, {"start", "radius_m", "start_jitter_m", "start_jitter_deg", "drive"}, where)
    sp = _point(rob.get("start", [float(segments[0].start[0]), float(segments[0].start[1]),
                                  math.degrees(segments[0].heading)]), f"{where}.start", 3)
    start_pose = (float(sp[0]), float(sp[1]), math.radians(float(sp[2])))
    radius = _num(rob, "radius_m", 0.2, where, positive=True)
    drive = dict(rob.get("drive", {}))

    od = data.get("odometry", {})
    where = f"{source}: [odometry]"
    _check_keys(od, {"wheel_radius_error_left", "wheel_radius_error_right", "wheel_radius_spread",
                     "track_error", "slip_std", "slip_tau_s"}, where)
    odo = OdometryErrors(*(_num(od, k, getattr(OdometryErrors(), k), where)
                           for k in ("wheel_radius_error_left", "wheel_radius_error_right",
                                     "wheel_radius_spread", "track_error", "slip_std",
                                     "slip_tau_s")))
    if odo.slip_tau_s <= 0 or odo.slip_std < 0 or odo.wheel_radius_spread < 0:
        raise InputError(f"{where}: slip_tau_s must be > 0, slip_std and wheel_radius_spread >= 0")

    gd = data.get("goal", {})
    where = f"{source}: [goal]"
    _check_keys(gd, {"points", "radius_m", "distance_m", "end_detection", "end_max_wall_m"}, where)
    pts = gd.get("points", [])
    if not isinstance(pts, list):
        raise InputError(f"{where}: points must be a list of [x, y]")
    goal = Goal(tuple(tuple(_point(p, f"{where}.points").tolist()) for p in pts),
                _num(gd, "radius_m", 1.0, where, positive=True),
                _num(gd, "distance_m", None, where, positive=True),
                bool(gd.get("end_detection", False)),
                _num(gd, "end_max_wall_m", 5.0, where, positive=True))
    if not goal.points and goal.distance_m is None and not goal.end_detection:
        raise InputError(f"{where}: give at least one of points, distance_m, end_detection")

    world = World(
        name=name, description=str(data.get("description", "")), expected=expected,
        note=str(data.get("note", "")), ceiling_m=ceiling, seconds=seconds, segments=segments,
        walls=walls, lights=lights, features=features, wall_surface=wall_s,
        end_wall_surface=end_s, floor_surface=floor_s, ceiling_surface=ceil_s, camera=camera,
        start_pose=start_pose, start_jitter_m=_num(rob, "start_jitter_m", 0.0, where, nonneg=True),
        start_jitter_rad=math.radians(_num(rob, "start_jitter_deg", 0.0, where, nonneg=True)),
        robot_radius_m=radius, drive=drive, odometry=odo, goal=goal,
        texture_seed=texture_seed, source=source, camera_table=dict(cam_d),
        lighting=lighting, ambient=ambient,
        illuminance_lux=_num(data, "illuminance_lux", REFERENCE_LUX, source, positive=True),
        junctions=junctions)
    if not world.inside(start_pose[0], start_pose[1]):
        raise InputError(f"{source}: robot start ({start_pose[0]}, {start_pose[1]}) is not inside "
                         "any corridor")
    return world


def _resolve_joints(segments: list[Segment]) -> None:
    """Extend each segment past end points that lie on another centre-line."""
    for s in segments:
        for which in ("start", "end"):
            p = s.start if which == "start" else s.end
            ext = 0.0
            for o in segments:
                if o is s:
                    continue
                along, lat = o.local(float(p[0]), float(p[1]))
                if abs(lat) < 1e-6 and -1e-6 <= along <= o.length + 1e-6:
                    ext = max(ext, 0.5 * o.width)
            if which == "start":
                s.ext_start = ext
            else:
                s.ext_end = ext


def find_junctions(segments: list[Segment]) -> list[Junction]:
    """Every junction square of the floor plan (see :class:`Junction`).

    Two perpendicular segments whose centre-lines cross (end points included)
    make a junction at the crossing point; a branch leaves the square in a compass
    direction when the point 0.3 m beyond the square's edge is free space.
    Crossings closer than 1 cm are one junction.
    """
    rects = [s.rect() for s in segments]

    def free(x: float, y: float) -> bool:
        return any(r[0] < x < r[1] and r[2] < y < r[3] for r in rects)

    found: list[Junction] = []
    for i, a in enumerate(segments):
        for b in segments[i + 1:]:
            if abs(float(a.direction @ b.direction)) > 1e-6:
                continue  # parallel: no crossing
            h, v = (a, b) if abs(a.direction[0]) > 0.5 else (b, a)
            px, py = float(v.start[0]), float(h.start[1])
            if not (min(h.start[0], h.end[0]) - _EPS <= px <= max(h.start[0], h.end[0]) + _EPS
                    and min(v.start[1], v.end[1]) - _EPS <= py <= max(v.start[1], v.end[1])
                    + _EPS):
                continue
            if any(math.hypot(j.x - px, j.y - py) < 0.01 for j in found):
                j = next(j for j in found if math.hypot(j.x - px, j.y - py) < 0.01)
                found[found.index(j)] = replace(j, segments=tuple(sorted({*j.segments, a.name,
                                                                          b.name})))
                continue
            hx, hy = 0.5 * v.width, 0.5 * h.width
            x0, x1, y0, y1 = px - hx, px + hx, py - hy, py + hy
            probes = {"east": (x1 + 0.3, py), "north": (px, y1 + 0.3),
                      "west": (x0 - 0.3, py), "south": (px, y0 - 0.3)}
            branches = tuple(k for k, (qx, qy) in probes.items() if free(qx, qy))
            if len(branches) < 2:
                continue
            kind = {4: "X", 3: "T"}.get(len(branches), "L")
            if kind == "L" and action_between(branches[0], branches[1]) == "back":
                continue  # a straight joint of two collinear-looking pieces: no junction
            found.append(Junction("", px, py, x0, x1, y0, y1, branches, kind,
                                  tuple(sorted({a.name, b.name}))))
    found.sort(key=lambda j: (round(j.x, 6), round(j.y, 6)))
    return [replace(j, name=f"J{k}") for k, j in enumerate(found)]


def _name_junctions(found: list[Junction], spec: Any, source: str) -> list[Junction]:
    """Apply the optional ``[[junctions]]`` tables (``name``, ``at = [x, y]``, optional
    ``kind`` as a check) to the derived junctions."""
    if not isinstance(spec, list):
        raise InputError(f"{source}: 'junctions' must be a list of [[junctions]] tables")
    out = list(found)
    for k, jd in enumerate(spec):
        where = f"{source}: junctions[{k}]"
        if not isinstance(jd, dict):
            raise InputError(f"{where}: must be a table")
        _check_keys(jd, {"name", "at", "kind"}, where)
        at = _point(jd.get("at"), f"{where}.at")
        hit = [i for i, j in enumerate(out) if j.contains(float(at[0]), float(at[1]))]
        if not hit:
            raise InputError(f"{where}: no junction of the floor plan at ({at[0]:g}, {at[1]:g})")
        j = out[hit[0]]
        kind = jd.get("kind")
        if kind is not None and kind != j.kind:
            raise InputError(f"{where}: the floor plan has a {j.kind} junction there, "
                             f"not {kind!r}")
        out[hit[0]] = replace(j, name=str(jd.get("name", j.name)))
    if len({j.name for j in out}) != len(out):
        raise InputError(f"{source}: junction names must be unique")
    return out


def _int_list(ld: dict, key: str, where: str) -> set[int]:
    value = ld.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, int) and not isinstance(v, bool)
                                              for v in value):
        raise InputError(f"{where}: '{key}' must be a list of light indices (0, 1, ...), "
                         f"got {value!r}")
    return set(value)


def _build_lights(segments: list[Segment], source: str, texture_seed: int = 1) -> list[Light]:
    """Rows of ceiling lights. ``brightness`` is a number or a list cycled over the row's
    lights; ``brightness_jitter`` multiplies each light by ``1 + jitter * N(0, 1)``
    (at least 0.2), drawn from ``texture_seed`` so the building is the same every run."""
    lights: list[Light] = []
    for si, s in enumerate(segments):
        for j, ld in enumerate(s.lights_spec):
            where = f"{source}: segment {s.name} lights[{j}]"
            _check_keys(ld, _LIGHT_KEYS, where)
            kind = ld.get("kind", "panel")
            if kind not in LIGHT_KINDS:
                raise InputError(f"{where}: kind must be one of {', '.join(LIGHT_KINDS)}, "
                                 f"got {kind!r}")
            d_len, d_wid, d_bright, d_shape = LIGHT_DEFAULTS[kind]
            shape = ld.get("shape", d_shape)
            if shape not in LIGHT_SHAPES:
                raise InputError(f"{where}: shape must be one of {', '.join(LIGHT_SHAPES)}, "
                                 f"got {shape!r}")
            offset = _num(ld, "offset_m", 0.0, where)
            first = _num(ld, "first_m", 1.0, where, nonneg=True)
            spacing = _num(ld, "spacing_m", 2.5, where, positive=True)
            length = _num(ld, "length_m", d_len, where, positive=True)
            width = _num(ld, "width_m", length if shape == "round" else d_wid, where,
                         positive=True)
            if shape == "round" and width != length:
                raise InputError(f"{where}: a round light has one diameter: give length_m only")
            raw = ld.get("brightness", d_bright)
            if isinstance(raw, list):
                if not raw:
                    raise InputError(f"{where}: 'brightness' list must not be empty")
                levels = [_num({"brightness": b}, "brightness", 0.0, where, nonneg=True)
                          for b in raw]
            else:
                levels = [_num(ld, "brightness", d_bright, where, nonneg=True)]
            jitter = _num(ld, "brightness_jitter", 0.0, where, nonneg=True)
            off = _int_list(ld, "off", where)
            absent = _int_list(ld, "absent", where)
            count = ld.get("count")
            if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                                      or count < 0):
                raise InputError(f"{where}: 'count' must be a whole number >= 0, got {count!r}")
            if count is None:  # fill the segment, keeping every light inside it
                count = max(0, int(math.floor((s.length - first - 0.5 * length) / spacing
                                              + 1e-9)) + 1)
            if abs(offset) > 0.5 * s.width:
                raise InputError(f"{where}: offset_m {offset} is outside the corridor")
            draws = (np.random.default_rng([texture_seed, si, j, 0x11647]).standard_normal(
                int(count)) if jitter > 0 else np.zeros(int(count)))
            d, n = s.direction, s.left
            horizontal = abs(d[0]) > 0.5
            for k in range(int(count)):
                along = first + k * spacing
                if along > s.length + 1e-9 or k in absent:
                    continue
                c = s.start + d * along + n * offset
                sx, sy = (length, width) if horizontal else (width, length)
                bright = levels[k % len(levels)] * max(0.2, 1.0 + jitter * float(draws[k]))
                lights.append(Light(float(c[0]), float(c[1]), sx, sy, bright, k not in off,
                                    s.name, offset, k, kind, shape))
    return lights


def _build_features(segments: list[Segment], source: str) -> list[WallFeature]:
    feats: list[WallFeature] = []
    for s in segments:
        specs = [("door", d) for d in s.doors_spec] + [("distractor", d) for d in s.distractors_spec]
        for j, (what, fd) in enumerate(specs):
            where = f"{source}: segment {s.name} {what}s"
            _check_keys(fd, _DOOR_KEYS if what == "door" else _DIST_KEYS, where)
            side = fd.get("side", "left")
            if side not in ("left", "right", "start", "end"):
                raise InputError(f"{where}: side must be left, right, start or end, got {side!r}")
            at = _num(fd, "at_m", 0.0 if side in ("start", "end") else 0.5 * s.length, where)
            width = _num(fd, "width_m", 0.9, where, positive=True)
            if what == "door":
                kind, z0 = "door", 0.0
                height = _num(fd, "height_m", 2.1, where, positive=True)
                contrast = _num(fd, "contrast", -70.0, where)
                bright = 0.0
            else:
                kind = fd.get("kind", "lit-box")
                if kind not in ("lit-box", "glass", "poster"):
                    raise InputError(f"{where}: kind must be lit-box, glass or poster, got {kind!r}")
                z0 = _num(fd, "z_m", 0.0, where, nonneg=True)
                height = _num(fd, "height_m", 1.8, where, positive=True)
                contrast = 0.0
                bright = _num(fd, "brightness", 400.0, where, nonneg=True)
            d, n, h = s.direction, s.left, 0.5 * s.width
            if side == "left":
                c = s.start + d * at + n * h
            elif side == "right":
                c = s.start + d * at - n * h
            elif side == "end":
                c = s.end + d * s.ext_end + n * at
            else:
                c = s.start - d * s.ext_start + n * at
            feats.append(WallFeature(kind, s.name, side, at, width, z0, height, contrast, bright,
                                     float(c[0]), float(c[1])))
    # number the landmarks in order of appearance
    out, lid = [], 0
    for f in feats:
        if f.is_landmark:
            f = WallFeature(**{**f.__dict__, "id": lid})
            lid += 1
        out.append(f)
    return out


def feature_line(world: World, f: WallFeature) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre point, unit direction along the wall, unit normal into the corridor)."""
    s = world.segment(f.segment)
    d, n = s.direction, s.left
    if f.side == "left":
        return np.array([f.x, f.y]), d, -n
    if f.side == "right":
        return np.array([f.x, f.y]), d, n
    if f.side == "end":
        return np.array([f.x, f.y]), n, -d
    return np.array([f.x, f.y]), n, d


# ---------------------------------------------------------------------------
# loading and the built-in worlds
# ---------------------------------------------------------------------------
def builtin_worlds() -> dict[str, str]:
    """Name -> TOML text of every world shipped in ``lowres_nav/sim/worlds``."""
    out = {}
    folder = resources.files("lowres_nav.sim").joinpath("worlds")
    for entry in folder.iterdir():
        if entry.name.endswith(".toml"):
            out[entry.name[:-5]] = entry.read_text(encoding="utf-8")
    return dict(sorted(out.items()))


def with_illuminance(world: World, lux: float) -> World:
    """The same world under ``lux`` lux (1-5: a night world; see :data:`REFERENCE_LUX`)."""
    if not (isinstance(lux, (int, float)) and math.isfinite(lux) and lux > 0):
        raise InputError(f"illuminance must be a positive number of lux, got {lux!r}")
    return replace(world, illuminance_lux=float(lux))


def load_world(name_or_path: str | Path, camera: str | None = None) -> World:
    """A built-in world by name, or a world TOML file by path, seen through camera
    profile ``camera`` (default: the world's own, else ``webcam``)."""
    text, source = None, str(name_or_path)
    builtins = builtin_worlds()
    if str(name_or_path) in builtins:
        text = builtins[str(name_or_path)]
        source = f"{name_or_path}.toml"
    else:
        path = Path(name_or_path)
        if path.is_file():
            try:
                text = path.read_text(encoding="utf-8")
            except OSError as exc:
                raise InputError(f"cannot read world file {path}: {exc.strerror}") from None
        elif path.suffix == ".toml" or "/" in str(name_or_path):
            raise InputError(f"world file not found: {path}")
        else:
            raise UsageError(f"unknown world {str(name_or_path)!r}; built-in worlds: "
                             f"{', '.join(builtins)} (or give a .toml file)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    return parse_world(data, source, camera)
