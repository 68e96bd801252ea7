"""Offline replay: run the navigator over a recorded folder, video, event stream or ROS bag.

Writes ``frames.csv`` and ``summary.json`` (see :mod:`lowres_nav.runlog`), and
with ``plot=True`` ``replay.png`` (percepts and mode against time) and
``contact_sheet.png`` (the 32x24 frames with light column and mode).
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path
from typing import Any, Callable, TextIO

import numpy as np

from . import plot as plotting
from .config import NavigatorConfig
from .errors import InputError
from .navigator import FrameRecord, Navigator
from .runlog import OdometryLog, RunLog
from .sources import ODOMETRY_NAME, TIMES_NAME, open_source, read_times
from .sources.bags import looks_like_bag, open_bag

DEFAULT_FPS = 30.0


class Progress:
    """A one-line progress report on stderr, at most a few times a second."""

    def __init__(self, label: str, total: int | None, stream: TextIO | None = None,
                 min_frames: int = 200, interval_s: float = 0.5) -> None:
        self.label = label
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = total is None or total >= min_frames
        self.interval = interval_s
        self._next = time.monotonic() + interval_s
        self._shown = False

    def __call__(self, done: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval
        of = f"/{self.total}" if self.total else ""
        self.stream.write(f"\r{self.label}: {done}{of} frames")
        self.stream.flush()
        self._shown = True

    def finish(self, done: int) -> None:
        if self.enabled:
            of = f"/{self.total}" if self.total else ""
            self.stream.write(f"\r{self.label}: {done}{of} frames, done\n")
            self.stream.flush()


class ContactSheetSampler:
    """Keeps at most ``limit`` evenly spaced (index, 32x24 frame, record) samples."""

    def __init__(self, limit: int = 48) -> None:
        self.limit = limit
        self.stride = 1
        self.samples: list[tuple[np.ndarray, FrameRecord]] = []

    def offer(self, img: np.ndarray, rec: FrameRecord) -> None:
        if rec.index % self.stride:
            return
        self.samples.append((img.copy(), rec))
        if len(self.samples) >= 2 * self.limit:
            self.samples = self.samples[::2]
            self.stride *= 2


def frame_times(n_files: int | None, *, fps: float | None, times_file: str | Path | None,
                folder: Path | None, nominal_fps: float | None) -> tuple[list[float] | None, float, str]:
    """Decide the timestamps: explicit times file, folder's times.txt, --fps, video rate, 30 Hz.

    Returns (times or None, fps used when no times, description of the choice).
    """
    def checked(path: Path, label: str) -> list[float]:
        times = read_times(path)
        if n_files is not None and len(times) < n_files:
            raise InputError(f"{label} has {len(times)} entries for {n_files} frames")
        return times

    if times_file is not None:
        return checked(times_file, f"times file {times_file}"), 0.0, f"times file {times_file}"
    if fps is not None:
        if not fps > 0:
            raise InputError(f"--fps must be > 0, got {fps}")
        return None, float(fps), f"--fps {fps:g}"
    if folder is not None and (folder / TIMES_NAME).is_file():
        return (checked(folder / TIMES_NAME, str(folder / TIMES_NAME)), 0.0,
                f"{TIMES_NAME} in the folder")
    if nominal_fps:
        return None, nominal_fps, f"the video's own rate ({nominal_fps:g} Hz)"
    return None, DEFAULT_FPS, f"default {DEFAULT_FPS:g} Hz (no timestamps given)"


def replay(path: str | Path, out_dir: str | Path, *, config: NavigatorConfig | None = None,
           fps: float | None = None, times_file: str | Path | None = None, plot: bool = False,
           jobs: int = 1,
           progress_stream: TextIO | None = None,
           on_record: Callable[[FrameRecord], None] | None = None,
           topic: str | None = None, odom_topic: str | None = None,
           log_bag: str | Path | None = None, event_frames=None,
           sensor_size: tuple[int, int] | None = None,
           bad_events: str = "error") -> dict[str, Any]:
    """Replay ``path`` (folder, video, event stream or ROS bag) into ``out_dir``; returns the
    summary dict. ``topic`` / ``odom_topic`` choose a bag's image and odometry topics;
    ``log_bag`` also writes the run as a ROS 2 MCAP bag (:mod:`lowres_nav.baglog`).
    Event recordings: ``event_frames`` (a :class:`~lowres_nav.events.frames.FrameSpec`)
    says how events become frames, ``sensor_size`` (w, h) px supplies or overrides
    the sensor size, ``bad_events`` is ``error`` or ``drop`` (see
    :mod:`lowres_nav.events.io`)."""
    if plot:
        plotting.require_matplotlib()
    if jobs < 0:
        raise InputError(f"--jobs must be 0 or more, got {jobs}")
    if looks_like_bag(Path(path)):
        source = open_bag(path, topic, odom_topic)
    elif topic is not None or odom_topic is not None:
        raise InputError(f"--topic and --odom-topic are for ROS bags; {path} is not a bag "
                         f"(.bag, .db3, .mcap or a folder with metadata.yaml)")
    else:
        source = open_source(path, sensor_size=sensor_size, bad_events=bad_events)
    folder = source.path if source.kind == "folder" else None
    if source.kind == "events":
        if times_file is not None:
            raise InputError("an event stream carries its own times; use --fps to set the "
                             "frame rate instead of --times")
        rate = float(fps) if fps is not None else DEFAULT_FPS
        if not rate > 0:
            raise InputError(f"--fps must be > 0, got {fps}")
        stream = source.events
        stream.period_s = 1.0 / rate
        if event_frames is not None:
            stream.spec = event_frames.check()
        source.count = stream.frame_count()
        times, time_basis = None, (f"event frames at {rate:g} Hz, each of the last "
                                   f"{1000.0 * stream.spec.window_s:g} ms of events")
    elif source.kind == "bag" and fps is None and times_file is None:
        times, rate, time_basis = source.times, 0.0, source.time_basis
    else:
        times, rate, time_basis = frame_times(source.count if source.kind in ("folder", "bag")
                                              else None,
                                              fps=fps, times_file=times_file, folder=folder,
                                              nominal_fps=source.nominal_fps)
    if config is None and source.kind == "events":  # the event-frame settings
        from .events.tuning import event_navigator_config

        config = event_navigator_config()
    nav = Navigator(config)
    nav.warm_up()  # the kernel's compile or cache load is not the first frame's step time
    out_dir = Path(out_dir)
    progress = Progress("replay", source.count, progress_stream)
    sampler = ContactSheetSampler() if plot else None
    n = 0
    bag_out = None
    if log_bag is not None:
        from .baglog import BagLog

        if source.kind == "bag":
            odo_rows = source.odometry
        elif folder is not None and (folder / ODOMETRY_NAME).is_file():
            odo_rows = read_odometry_rows(folder / ODOMETRY_NAME)
        else:
            odo_rows = ()
        bag_out = BagLog(log_bag, origin_s=getattr(source, "origin_s", 0.0), odometry=odo_rows)
    log = RunLog(out_dir, progress=progress)
    try:
        for i, (name, frame, reason) in enumerate(source.frames(jobs)):
            if times is not None:
                if i >= len(times):
                    raise InputError(f"more frames than timestamps ({len(times)}) in {time_basis}")
                t = times[i]
            else:
                t = i / rate
            if frame is None:
                log.skip(name, reason)
                continue
            rec = nav.step(frame, t)
            log.write(rec)
            if bag_out is not None:
                bag_out.write(rec, nav.last_image)
            n += 1
            if sampler is not None:
                sampler.offer(nav.last_image, rec)
            if on_record is not None:
                on_record(rec)
    finally:
        progress.finish(n)
        extra = {"source": str(source.path), "source_kind": source.kind,
                 "time_basis": time_basis, "config": _config_dict(nav.config)}
        if source.events is not None:
            ef = source.events.file
            extra["events"] = len(ef.events)
            extra["event_file"] = {"format": ef.format, "width": ef.width,
                                   "height": ef.height, "dropped": ef.dropped,
                                   "frames": source.events.spec.as_dict()}
        if folder is not None and (folder / ODOMETRY_NAME).is_file():
            shutil.copyfile(folder / ODOMETRY_NAME, out_dir / ODOMETRY_NAME)
            extra["odometry_file"] = ODOMETRY_NAME
        if source.kind == "bag":
            extra["bag"] = {"image_topic": source.topic, "image_type": source.msgtype,
                            "odometry_topic": source.odom_topic,
                            "odometry_rows": len(source.odometry)}
            if source.odometry:
                odo_log = OdometryLog(out_dir / ODOMETRY_NAME)
                for row in source.odometry:
                    odo_log.write(*row)
                odo_log.close()
                extra["odometry_file"] = ODOMETRY_NAME
                extra["odometry_wheel_speeds"] = "derived from the Odometry twist"
        if bag_out is not None:
            extra["log_bag"] = bag_out.close()
        summary = log.close(extra)
    if n == 0:
        raise InputError(f"none of the {log.skipped_count} images in {path} could be decoded "
                         f"(first: {log.skipped[0]['name']}: {log.skipped[0]['reason']})")
    if plot:
        plotting.plot_run(out_dir / "frames.csv", out_dir / "replay.png")
        plotting.contact_sheet(sampler.samples, out_dir / "contact_sheet.png")
        if source.events is not None:
            from .events.sheet import event_sheet

            event_sheet(source.events, out_dir / "event_sheet.png")
    return summary


def read_odometry_rows(path: Path) -> list[tuple[float, ...]]:
    """The complete ``t,x,y,theta,v_left,v_right`` rows of an odometry.csv (others skipped)."""
    import csv

    rows = []
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            try:
                rows.append(tuple(float(row[k]) for k in OdometryLog.HEADER))
            except (KeyError, TypeError, ValueError):
                continue
    return rows


def _config_dict(cfg: NavigatorConfig) -> dict[str, Any]:
    return {name: getattr(cfg, name) for name in cfg.__dataclass_fields__}
