"""Frame sources for offline work: a folder of images or a video file.

A source yields ``(name, frame_or_None, reason)``: ``frame`` is a uint8 array,
or ``None`` with a ``reason`` when that image could not be decoded (the caller
counts and names it, then goes on).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from .errors import InputError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".pnm", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mkv", ".mov", ".m4v", ".mpg", ".mpeg", ".webm", ".wmv")
TIMES_NAME = "times.txt"
ODOMETRY_NAME = "odometry.csv"

_DIGITS = re.compile(r"(\d+)")


def parse_size(text: str, option: str, example: str = "320x240") -> tuple[int, int]:
    """``WxH`` -> (w, h) pixels, at least 32x24; ``InputError`` names the option."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"{option} must look like {example}, got {text!r}") from None
    if w < 32 or h < 24:
        raise InputError(f"{option} must be at least 32x24, got {text!r}")
    return w, h


def natural_key(name: str) -> tuple:
    """Sort key putting frame2 before frame10 (digit runs compare as numbers)."""
    parts = _DIGITS.split(name)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p.lower()) for p in parts)


def list_images(folder: Path) -> list[Path]:
    """Image files directly inside ``folder``, in natural order."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    files.sort(key=lambda p: natural_key(p.name))
    return files


@dataclass
class FrameSource:
    """An opened folder, video or event stream; iterate for ``(name, frame|None, reason)``."""

    path: Path
    kind: str  # "folder", "video" or "events"
    files: list[Path]
    count: int | None  # frames expected (None when a video does not say)
    nominal_fps: float | None  # the video's own rate, when it gives one
    events: "EventStream | None" = None
    #: for event streams: the accumulation window, s (one frame per window)
    event_window_s: float = 1.0 / 30.0

    def __iter__(self) -> Iterator[tuple[str, np.ndarray | None, str]]:
        return self.frames()

    def frames(self, jobs: int = 0) -> Iterator[tuple[str, np.ndarray | None, str]]:
        """Yield frames in order. ``jobs >= 1`` decodes folder images on that many
        background threads (OpenCV releases the GIL while decoding), a bounded
        window ahead, so decoding overlaps the caller's work; 0 decodes inline."""
        if self.kind == "events":
            yield from self.events.frames(self.event_window_s)
            return
        if self.kind == "folder":
            if jobs <= 0:
                for f in self.files:
                    yield (f.name,) + read_image(f)
                return
            from collections import deque
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="decode") as pool:
                window: deque = deque()
                files = iter(self.files)
                for f in files:
                    window.append((f.name, pool.submit(read_image, f)))
                    if len(window) >= 4 * jobs:
                        break
                while window:
                    name, fut = window.popleft()
                    nxt = next(files, None)
                    if nxt is not None:
                        window.append((nxt.name, pool.submit(read_image, nxt)))
                    yield (name,) + fut.result()
        else:
            cap = cv2.VideoCapture(str(self.path))
            try:
                i = 0
                while True:
                    ok, frame = cap.read()
                    if not ok:
                        break
                    yield f"frame {i}", frame, ""
                    i += 1
            finally:
                cap.release()


def read_image(path: Path) -> tuple[np.ndarray | None, str]:
    """Decode one image as stored (grayscale stays 1 channel); (None, reason) on failure."""
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        return None, f"unreadable: {exc.strerror or exc}"
    if data.size == 0:
        return None, "empty file"
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        return None, "not a decodable image"
    if img.dtype == np.uint16:  # 16-bit PNG/PGM: keep the top 8 bits
        img = (img >> 8).astype(np.uint8)
    if img.dtype != np.uint8:
        return None, f"unsupported pixel type {img.dtype}"
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    h, w = img.shape[:2]
    if h < 24 or w < 32:
        return None, f"too small ({w}x{h}, need at least 32x24)"
    return img, ""


def open_source(path: str | Path) -> FrameSource:
    """Open a folder of images or a video file; ``InputError`` names what is wrong."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"no such file or folder: {path}")
    if path.is_dir():
        entries = list(path.iterdir())
        if not entries:
            raise InputError(f"folder is empty: {path}")
        files = list_images(path)
        if not files:
            streams = [p for p in sorted(path.glob("*.txt")) if looks_like_events(p)]
            if len(streams) == 1:
                return _event_source(streams[0])
            raise InputError(f"no images ({', '.join(s[1:] for s in IMAGE_SUFFIXES[:6])}, ...) "
                             f"in folder: {path}")
        return FrameSource(path, "folder", files, len(files), None)
    if path.suffix.lower() == ".txt":
        if not looks_like_events(path):
            raise InputError(f"{path} is not an event stream (lines of 't x y p')")
        return _event_source(path)
    if path.suffix.lower() in IMAGE_SUFFIXES:
        raise InputError(f"{path} is a single image; give the folder that holds the sequence")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputError(f"not a folder of images or a readable video: {path}")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()
    return FrameSource(path, "video", [], n if n > 0 else None,
                       fps if math.isfinite(fps) and fps > 0 else None)


# ---------------------------------------------------------------------------
# event-camera streams
# ---------------------------------------------------------------------------
def looks_like_events(path: Path) -> bool:
    """True when the first data line of a text file is four numbers ``t x y p``."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                parts = line.replace(",", " ").split()
                if len(parts) != 4:
                    return False
                [float(v) for v in parts]
                return True
    except (OSError, ValueError):
        return False
    return False


@dataclass
class EventStream:
    """An event camera recording: one event a line, ``t x y p`` (s, px, px, 1 ON / 0 or -1 OFF).

    :meth:`frames` turns it into grey frames, one per window: 128 plus 32 grey
    levels per ON event minus 32 per OFF event at each pixel, clipped to 0..255
    (a static scene is flat grey; moving edges are bright and dark), on a
    sensor the size of the largest x and y seen (at least 32x24).
    """

    path: Path
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    on: np.ndarray  # bool
    width: int
    height: int

    @classmethod
    def load(cls, path: Path) -> "EventStream":
        try:
            data = np.loadtxt(path, comments="#", delimiter=None, ndmin=2,
                              converters=None, encoding="utf-8")
        except ValueError as exc:
            raise InputError(f"{path}: not an event stream of 't x y p' lines: {exc}") from None
        if data.shape[1] != 4 or data.shape[0] == 0:
            raise InputError(f"{path}: expected 4 columns 't x y p', got {data.shape[1]}")
        t, x, y, p = data.T
        if not np.all(np.isfinite(data)) or (x < 0).any() or (y < 0).any():
            raise InputError(f"{path}: event coordinates must be finite and >= 0")
        if (np.diff(t) < 0).any():
            order = np.argsort(t, kind="stable")
            t, x, y, p = t[order], x[order], y[order], p[order]
        xi, yi = x.astype(np.intp), y.astype(np.intp)
        return cls(path, t, xi, yi, p > 0, max(32, int(xi.max()) + 1), max(24, int(yi.max()) + 1))

    def window_count(self, window_s: float) -> int:
        return int(math.floor((self.t[-1] - self.t[0]) / window_s)) + 1

    def frames(self, window_s: float) -> Iterator[tuple[str, np.ndarray, str]]:
        t0 = self.t[0]
        n = self.window_count(window_s)
        edges = np.searchsorted(self.t, t0 + window_s * np.arange(1, n + 1), side="left")
        start = 0
        for k, stop in enumerate(edges):
            img = np.zeros((self.height, self.width), np.int32)
            sl = slice(start, stop)
            np.add.at(img, (self.y[sl], self.x[sl]), np.where(self.on[sl], 32, -32))
            start = stop
            yield (f"events {k * window_s:.3f}-{(k + 1) * window_s:.3f} s",
                   np.clip(img + 128, 0, 255).astype(np.uint8), "")


def _event_source(path: Path) -> FrameSource:
    stream = EventStream.load(path)
    return FrameSource(path, "events", [], None, None, events=stream)


def read_times(path: str | Path) -> list[float]:
    """Timestamps (s), one per line; ``#`` comments and blank lines ignored.

    A CSV with a header is accepted too: the column named ``t`` (or ``time``,
    ``timestamp``) is used. Times must be finite and non-decreasing.
    """
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InputError(f"times file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read times file {path}: {exc}") from None
    rows = [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    col = 0
    if rows and "," in rows[0]:
        header = [h.strip().lower() for h in rows[0].split(",")]
        for name in ("t", "time", "timestamp"):
            if name in header:
                col = header.index(name)
                rows = rows[1:]
                break
    times: list[float] = []
    for lineno, row in enumerate(rows, 1):
        cell = row.split(",")[col].strip() if "," in row else row
        try:
            value = float(cell)
        except ValueError:
            raise InputError(f"{path}: entry {lineno} is not a number: {cell!r}") from None
        if not math.isfinite(value):
            raise InputError(f"{path}: entry {lineno} is not finite: {cell!r}")
        if times and value < times[-1]:
            raise InputError(f"{path}: times go backwards at entry {lineno} ({value} < {times[-1]})")
        times.append(value)
    if not times:
        raise InputError(f"times file has no entries: {path}")
    return times
