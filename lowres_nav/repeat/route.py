"""The route folder: what a teach run leaves for the repeat.

A route is a folder::

    manifest.json     format "lowres-nav-route", version, image representation and size,
                      keyframe rule, counts, lengths, the camera's field of view, provenance
    keyframes.csv     one row per keyframe (units below)
    keyframes.npz     the keyframe images, one array ``images`` of shape (K, H, W) uint8
                      (compressed; a later representation may add arrays beside it)
    teach.csv         every teach frame: t, odometry pose, commanded v / omega, keyframe
                      index at or before it (for per-route learners; the repeat ignores it)
    teach_truth_tum.txt  (simulator only, optional) the true teach poses in TUM format, for
                      evaluation: the repeat controller never reads it

``keyframes.csv`` columns: ``index``; ``t`` (s, teach clock); ``x``, ``y``, ``theta`` (m, m,
rad: the teach odometry pose); ``along_m`` (m, odometry distance driven from the route
start, signed by the direction of travel); ``route_m`` (m, the route coordinate: distance
plus ``rotation_weight_m_per_rad`` times the absolute rotation, so that turning in place
also advances along the route); ``ds_m``, ``dtheta_rad`` (odometry distance and rotation
since the previous keyframe); ``duration_s`` and ``moving_s`` (time since the previous
keyframe, and the part of it with a non-zero command); ``v_cmd`` (m/s) and ``omega_cmd``
(rad/s), the mean commands over that time; ``frame`` (teach frame number).

Keyframe rule (see :class:`KeyframeRule`): the first frame, then whenever the odometry has
moved ``spacing_m`` or turned ``spacing_rad`` since the last keyframe, and the last frame
when it moved at all since the previous keyframe.
"""

from __future__ import annotations

import csv
import json
import math
import zipfile
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

FORMAT = "lowres-nav-route"
VERSION = 1
MANIFEST = "manifest.json"
KEYFRAMES_CSV = "keyframes.csv"
IMAGES_NPZ = "keyframes.npz"
TEACH_CSV = "teach.csv"
TEACH_TRUTH_TUM = "teach_truth_tum.txt"

#: image representations a route may hold: "intensity" is the 32x24 grey working image of
#: a frame camera; "events" the 32x24 event frame of an event camera (the frame the
#: navigator steps on, drawn as the manifest's ``sensor.frames`` says; docs/events.md)
REPRESENTATIONS = ("intensity", "events")
#: the sensor kind that makes each representation (what a repeat must see with)
SENSOR_OF = {"intensity": "frames", "events": "events"}


@dataclass(frozen=True, slots=True)
class KeyframeRule:
    """When the teach takes a keyframe.

    ``spacing_m`` (m): 0.10 m is 7-8 frames at 0.4 m/s and 30 Hz; along a corridor the
    32x24 view changes measurably over that distance (the along-route match resolves
    about one keyframe), while a route stays at a few KB per metre.
    ``spacing_rad`` (rad): 0.175 rad (10 deg, 4.5 px of the 64 deg view) during turns in
    place, so that the next keyframe is always well inside the +-8 px search.
    ``rotation_weight_m_per_rad`` (m/rad): how far one radian of rotation counts along the
    route coordinate; 0.2 m/rad (a point on the robot's 0.2 m radius) makes a 90 deg turn in
    place 0.31 m of route.
    """

    spacing_m: float = 0.10
    spacing_rad: float = math.radians(10.0)
    rotation_weight_m_per_rad: float = 0.2

    def __post_init__(self) -> None:
        for name in ("spacing_m", "spacing_rad", "rotation_weight_m_per_rad"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"keyframe rule: {name} must be a positive number, got {value!r}")


@dataclass(frozen=True, slots=True)
class Keyframe:
    """One keyframe (units in the module docstring)."""

    index: int
    t: float
    x: float
    y: float
    theta: float
    along_m: float
    route_m: float
    ds_m: float
    dtheta_rad: float
    duration_s: float
    moving_s: float
    v_cmd: float
    omega_cmd: float
    frame: int


KEYFRAME_FIELDS = tuple(f.name for f in fields(Keyframe))


@dataclass
class Route:
    """A loaded (or freshly taught) route: manifest, keyframes and their images."""

    keyframes: list[Keyframe]
    images: np.ndarray  # (K, H, W) uint8
    rule: KeyframeRule
    representation: str = "intensity"
    hfov_deg: float = 64.0
    source: dict[str, Any] | None = None
    folder: Path | None = None
    #: what the teach saw with: ``kind`` ("frames" or "events") and its settings (the
    #: camera profile; the event sensor and its frame settings, see docs/events.md)
    sensor: dict[str, Any] | None = None

    @property
    def sensor_kind(self) -> str:
        """``frames`` or ``events``: the sensor a repeat of this route must use."""
        return (self.sensor or {}).get("kind") or SENSOR_OF[self.representation]

    # -- derived ------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the keyframe images, px."""
        return int(self.images.shape[2]), int(self.images.shape[1])

    @property
    def length_m(self) -> float:
        """Odometry distance from the first to the last keyframe, m."""
        return self.keyframes[-1].along_m if self.keyframes else 0.0

    @property
    def route_length_m(self) -> float:
        """Route coordinate of the last keyframe, m (distance + weighted rotation)."""
        return self.keyframes[-1].route_m if self.keyframes else 0.0

    def route_coords(self) -> np.ndarray:
        """Route coordinate of every keyframe, m."""
        return np.array([k.route_m for k in self.keyframes], dtype=np.float64)

    def turn_flags(self) -> np.ndarray:
        """Per keyframe: True when the motion into it was mostly rotation (a turn in place),
        i.e. the weighted rotation exceeds the distance."""
        r = self.rule.rotation_weight_m_per_rad
        return np.array([k.index > 0 and r * abs(k.dtheta_rad) > abs(k.ds_m)
                         for k in self.keyframes], dtype=bool)

    def manifest(self) -> dict[str, Any]:
        h, w = self.images.shape[1:]
        kf = self.keyframes
        return {
            "format": FORMAT, "version": VERSION,
            "image": {"representation": self.representation, "width": int(w), "height": int(h),
                      "dtype": "uint8", "file": IMAGES_NPZ, "array": "images"},
            "keyframe_rule": asdict(self.rule),
            "keyframes": len(kf),
            "length_m": round(self.length_m, 4),
            "route_length_m": round(self.route_length_m, 4),
            "duration_s": round(kf[-1].t - kf[0].t, 4) if kf else 0.0,
            "camera": {"hfov_deg": self.hfov_deg},
            "sensor": {"kind": self.sensor_kind, **(self.sensor or {})},
            "source": self.source or {},
        }

    # -- files --------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write the route folder (manifest last, so a half-written folder does not load)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        if not self.keyframes:
            raise InputError(f"{folder}: refusing to save an empty route (no keyframes)")
        with open(folder / KEYFRAMES_CSV, "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(KEYFRAME_FIELDS)
            for k in self.keyframes:
                wr.writerow([repr(v) if isinstance(v, float) else v
                             for v in (getattr(k, f) for f in KEYFRAME_FIELDS)])
        np.savez_compressed(folder / IMAGES_NPZ, images=self.images)
        from ..runlog import write_json

        write_json(folder / MANIFEST, self.manifest())
        self.folder = folder
        return folder

    def size_bytes(self) -> int:
        """Bytes on disk of the route's own files (manifest, keyframes, images)."""
        if self.folder is None:
            return 0
        return sum((self.folder / n).stat().st_size for n in (MANIFEST, KEYFRAMES_CSV, IMAGES_NPZ)
                   if (self.folder / n).is_file())


def load_route(folder: str | Path, expect_size: tuple[int, int] | None = None) -> Route:
    """Read a route folder; every problem is an :class:`InputError` with one line.

    ``expect_size`` (w, h): the working image size of the repeat; a route taught at
    another size is refused.
    """
    folder = Path(folder)
    if not folder.exists():
        raise InputError(f"route folder not found: {folder}")
    if not folder.is_dir():
        raise InputError(f"not a route folder (not a directory): {folder}")
    mpath = folder / MANIFEST
    if not mpath.is_file():
        raise InputError(f"{folder}: not a route folder (no {MANIFEST}; make one with "
                         "lowres-nav teach or sim --teach)")
    try:
        man = json.loads(mpath.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{mpath}: corrupt manifest (not valid JSON: {exc})") from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise InputError(f"{mpath}: not a lowres-nav route manifest (format "
                         f"{man.get('format') if isinstance(man, dict) else None!r})")
    version = man.get("version")
    if version != VERSION:
        raise InputError(f"{mpath}: route format version {version!r} is not supported "
                         f"(this lowres-nav reads version {VERSION})")
    try:
        img = man["image"]
        rep, w, h = str(img["representation"]), int(img["width"]), int(img["height"])
        rule = KeyframeRule(**man["keyframe_rule"])
        hfov = float(man.get("camera", {}).get("hfov_deg", 64.0))
        sensor = man.get("sensor")  # absent in routes written before event routes
        if sensor is not None and not isinstance(sensor, dict):
            raise TypeError(f"sensor must be a table, got {sensor!r}")
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{mpath}: corrupt manifest ({type(exc).__name__}: {exc})") from None
    if rep not in REPRESENTATIONS:
        raise InputError(f"{mpath}: image representation {rep!r} is not supported "
                         f"(known: {', '.join(REPRESENTATIONS)})")
    kind = (sensor or {}).get("kind", SENSOR_OF[rep])
    if kind != SENSOR_OF[rep]:
        raise InputError(f"{mpath}: sensor kind {kind!r} does not make {rep!r} images "
                         f"(expected {SENSOR_OF[rep]!r})")
    if expect_size is not None and (w, h) != tuple(expect_size):
        raise InputError(f"{folder}: route images are {w}x{h} but this repeat works at "
                         f"{expect_size[0]}x{expect_size[1]} (a route from another camera size)")
    keyframes = _read_keyframes(folder / KEYFRAMES_CSV)
    if not keyframes:
        raise InputError(f"{folder}: empty route (no keyframes in {KEYFRAMES_CSV})")
    images = _read_images(folder / IMAGES_NPZ, img.get("array", "images"))
    if images.shape[1:] != (h, w):
        raise InputError(f"{folder / IMAGES_NPZ}: images are {images.shape[2]}x{images.shape[1]}, "
                         f"the manifest says {w}x{h}")
    if images.shape[0] != len(keyframes):
        raise InputError(f"{folder}: {images.shape[0]} images for {len(keyframes)} keyframes")
    rm = [k.route_m for k in keyframes]
    if any(b < a for a, b in zip(rm, rm[1:])):
        raise InputError(f"{folder / KEYFRAMES_CSV}: route_m decreases (corrupt keyframes)")
    return Route(keyframes, images, rule, rep, hfov, man.get("source"), folder, sensor)


def _read_keyframes(path: Path) -> list[Keyframe]:
    if not path.is_file():
        raise InputError(f"{path.parent}: corrupt route (no {path.name})")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: unreadable ({exc})") from None
    if not rows:
        raise InputError(f"{path}: empty file (no header)")
    header = rows[0]
    missing = [f for f in KEYFRAME_FIELDS if f not in header]
    if missing:
        raise InputError(f"{path}: corrupt keyframes (missing columns: {', '.join(missing)})")
    col = {f: header.index(f) for f in KEYFRAME_FIELDS}
    out = []
    for lineno, r in enumerate(rows[1:], 2):
        try:
            vals = {f: (int(r[j]) if f in ("index", "frame") else float(r[j]))
                    for f, j in col.items()}
        except (ValueError, IndexError):
            raise InputError(f"{path}: line {lineno} is not a complete keyframe row") from None
        if not all(math.isfinite(v) for v in vals.values()):
            raise InputError(f"{path}: line {lineno} has a non-finite value")
        out.append(Keyframe(**vals))
    return out


def _read_images(path: Path, array: str) -> np.ndarray:
    if not path.is_file():
        raise InputError(f"{path.parent}: corrupt route (no {path.name})")
    try:
        with np.load(path, allow_pickle=False) as data:
            if array not in data:
                raise InputError(f"{path}: no array {array!r} in the image file")
            images = np.asarray(data[array])
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{path}: corrupt image file ({type(exc).__name__}: {exc})") from None
    if images.dtype != np.uint8 or images.ndim != 3:
        raise InputError(f"{path}: images must be uint8 (K, H, W), got {images.dtype} "
                         f"{images.shape}")
    return images
