"""Event frames: the events of a time window drawn as one image for the 32x24 percepts.

A window is half-open, ``[t_s, t_s + dt)``: an event at exactly ``t_s + dt`` belongs to
the next window (timestamps are integer microseconds, so the boundary is exact).

Representations (``FrameSpec.representation``), each a uint8 image:

``onoff``
    the reference's event frame (its equation 9): every pixel that fired in the
    window shows the colour of its polarity, ON one colour and OFF another (grey:
    ON 255, OFF 0, silent 128; a pixel that fired both ways shows the majority);
``signed``
    the signed sum ``n_on - n_off``, 128 + 127 * sum / scale, clipped;
``counts``
    the event count ``n_on + n_off`` (polarity-free edge strength), 255 *
    sqrt(count / scale), clipped;
``timesurface``
    how recently each pixel fired: 255 * exp(-(t_end - t_last) / (dt / 3)), 0 when
    silent (an exponential time surface over the window).

``integrated``
    not a window but a leaky integral of the polarities, a high-pass estimate of
    the log intensity (after Scheerlinck, Barnes & Mahony 2018): each event adds
    ``+-contrast`` ln units to its cell, divided by the pixels per cell, and the
    sum decays with time constant ``decay_s``; 128 + 127 * value / scale. Under
    motion it shows the scene's structure the way an intensity frame does (lights
    bright, dark doors dark) rather than only its moving edges.

``scale`` adapts like an auto-exposure: the 98th percentile of the (absolute)
values over the frame, at least ``min_scale`` events, so a fast turn and a slow
creep at night give frames of the same range. For ``integrated`` the scale may also
*release* slowly (``scale_release_s``): it follows a rise at once but falls with that
time constant, as a camera's auto-exposure does, so that when the brightest things in
view (ceiling lights) leave it the next-brightest edges are not stretched to full white
within a frame (a percentile scale always saturates its top 2 % of cells).

Binning (``FrameSpec.binning``): ``bin`` counts the events straight into the output
cells (event-aware: a cell sees every event of its block, nothing is clipped before
the sum); ``area`` draws the frame at the sensor's resolution and lets the
navigator's usual area downsampling (``cv2.INTER_AREA``) shrink it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from ..errors import InputError
from .core import US, Events

REPRESENTATIONS = ("onoff", "signed", "counts", "timesurface", "integrated")
BINNINGS = ("bin", "area")
#: the navigator's working size (metrics.WIDTH x metrics.HEIGHT)
WORK_SIZE = (32, 24)


@dataclass(frozen=True)
class FrameSpec:
    """How events become the navigator's frame.

    ``window_s`` (s, the reference's 50 ms), ``representation`` and ``binning``
    (see the module docstring), output ``size`` (w, h) px for ``bin``, and
    ``min_scale`` (events per cell, or per pixel with ``area``): the smallest
    full-scale value, so a window of a few noise events is not stretched to a
    full-contrast frame. The defaults were chosen by measurement (docs/events.md).
    """

    representation: str = "integrated"
    binning: str = "bin"
    window_s: float = 0.05
    size: tuple[int, int] = WORK_SIZE
    min_scale: float = 4.0
    decay_s: float = 0.5  # integrated: time constant of the leak, s
    contrast: float = 0.25  # integrated: ln units one event stands for (the threshold)
    min_scale_ln: float = 0.3  # integrated: the smallest full-scale value, ln units
    full_scale_ln: float = 0.0  # integrated: a fixed full scale, ln units (0: adaptive)
    scale_release_s: float = 5.0  # integrated, adaptive: the scale falls with this time constant, s (0: at once)

    def check(self) -> "FrameSpec":
        if self.representation not in REPRESENTATIONS:
            raise InputError(f"event representation must be one of {', '.join(REPRESENTATIONS)}, "
                             f"got {self.representation!r}")
        if self.binning not in BINNINGS:
            raise InputError(f"event binning must be one of {', '.join(BINNINGS)}, "
                             f"got {self.binning!r}")
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            raise InputError(f"event window must be > 0 s, got {self.window_s!r}")
        for key in ("full_scale_ln", "scale_release_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"event frame {key} must be >= 0, got {value!r}")
        for key in ("min_scale", "decay_s", "contrast", "min_scale_ln"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"event frame {key} must be > 0, got {value!r}")
        return self

    @property
    def window_us(self) -> int:
        return int(round(self.window_s * US))

    def as_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        return d


def _cells(events: Events, sensor: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """Flat cell index of every event for a ``size`` (w, h) grid over a ``sensor`` (w, h)."""
    sw, sh = sensor
    w, h = size
    cx = (events.x.astype(np.int64) * w) // sw
    cy = (events.y.astype(np.int64) * h) // sh
    return cy * w + cx


def polarity_counts(events: Events, sensor: tuple[int, int],
                    size: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(ON counts, OFF counts), float32 (h, w) arrays, of ``events`` binned to ``size``
    (default: the sensor's own pixels). Events outside the sensor raise ValueError."""
    size = size or sensor
    w, h = size
    if len(events) and (int(events.x.max()) >= sensor[0] or int(events.y.max()) >= sensor[1]):
        raise ValueError(f"event outside the {sensor[0]}x{sensor[1]} sensor")
    idx = _cells(events, sensor, size)
    n = w * h
    on = np.bincount(idx[events.on], minlength=n).astype(np.float32)
    off = np.bincount(idx[~events.on], minlength=n).astype(np.float32)
    return on.reshape(h, w), off.reshape(h, w)


def _scale(values: np.ndarray, floor: float) -> float:
    nz = values[values > 0]
    if nz.size == 0:
        return floor
    return max(float(np.percentile(nz, 98.0)), floor)


def render(events: Events, t_end_us: int, spec: FrameSpec, sensor: tuple[int, int],
           size: tuple[int, int] | None = None) -> np.ndarray:
    """The uint8 frame of ``events`` (already cut to the window ending at ``t_end_us``)
    in ``spec.representation`` (a window one), on a ``size`` grid (default: the
    sensor's)."""
    size = size or sensor
    rep = spec.representation
    if rep == "integrated":
        raise ValueError("the integrated representation carries state from frame to frame: "
                         "use EventFramer")
    if rep == "timesurface":
        w, h = size
        last = np.full(w * h, -1, np.int64)
        if len(events):
            np.maximum.at(last, _cells(events, sensor, size), events.t)
        age = (t_end_us - last).astype(np.float64)
        tau = spec.window_us / 3.0
        img = np.where(last >= 0, 255.0 * np.exp(-age / tau), 0.0)
        return np.clip(img + 0.5, 0, 255).astype(np.uint8).reshape(h, w)
    on, off = polarity_counts(events, sensor, size)
    if rep == "onoff":
        img = np.full(on.shape, 128, np.uint8)
        img[on > off] = 255
        img[off > on] = 0
        return img
    if rep == "signed":
        s = on - off
        scale = _scale(np.abs(s), spec.min_scale)
        return np.clip(128.0 + 127.0 * s / scale + 0.5, 0, 255).astype(np.uint8)
    c = on + off
    scale = _scale(c, spec.min_scale)
    return np.clip(255.0 * np.sqrt(c / scale) + 0.5, 0, 255).astype(np.uint8)


def navigator_frame(events: Events, t_end_us: int, spec: FrameSpec,
                    sensor: tuple[int, int]) -> np.ndarray:
    """The frame the navigator steps on: ``bin`` -> ``spec.size`` directly, ``area`` -> the
    sensor-size frame (the navigator area-downsamples it)."""
    if spec.binning == "bin":
        return render(events, t_end_us, spec, sensor, spec.size)
    return render(events, t_end_us, spec, sensor, None)


def colour_frame(events: Events, sensor: tuple[int, int], scale: int = 1) -> np.ndarray:
    """BGR picture of a window for people: ON red, OFF blue on black (majority wins),
    each sensor pixel ``scale`` x ``scale`` screen pixels."""
    on, off = polarity_counts(events, sensor)
    img = np.zeros(on.shape + (3,), np.uint8)
    img[on > off] = (40, 40, 255)
    img[off > on] = (255, 140, 30)
    if scale > 1:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    return img


def windows(events: Events, window_us: int, t0_us: int | None = None):
    """Yield (t_start_us, events of ``[t_start, t_start + window)``) tiling the stream from
    ``t0_us`` (default: the first event) to its last event."""
    if len(events) == 0:
        return
    start = int(events.t[0]) if t0_us is None else int(t0_us)
    n = (int(events.t[-1]) - start) // window_us + 1
    bounds = start + window_us * np.arange(n + 1, dtype=np.int64)
    cuts = np.searchsorted(events.t, bounds, side="left")
    for k in range(n):
        yield int(bounds[k]), events[cuts[k]:cuts[k + 1]]


class SlidingWindow:
    """The last ``window_us`` of a stream fed chunk by chunk (the simulator's live view)."""

    def __init__(self, window_us: int) -> None:
        self.window_us = int(window_us)
        self._chunks: deque[Events] = deque()

    def add(self, chunk: Events) -> None:
        if len(chunk):
            self._chunks.append(chunk)

    def window(self, t_end_us: int) -> Events:
        """Events with ``t_end - window <= t < t_end``; older chunks are dropped."""
        start = t_end_us - self.window_us
        while self._chunks and int(self._chunks[0].t[-1]) < start:
            self._chunks.popleft()
        return Events.concat(list(self._chunks)).between(start, t_end_us)


class EventFramer:
    """Makes the navigator's frames from a stream pushed chunk by chunk, in time order.

    Window representations draw the last ``window_s`` (a :class:`SlidingWindow`);
    ``integrated`` keeps its leaky sum per cell across frames. ``kernel`` (``auto``,
    ``numba``, ``numpy``: the navigator's rule, :func:`lowres_nav.kernel.resolve`) picks
    the implementation of ``integrated``: the compiled one (lowres_nav.kernel._events_jit,
    tested against this numpy code) or this numpy code; the window representations are
    numpy either way.
    """

    def __init__(self, spec: FrameSpec, sensor: tuple[int, int], kernel: str = "auto") -> None:
        self.spec = spec.check()
        self.sensor = (int(sensor[0]), int(sensor[1]))
        self.window = SlidingWindow(spec.window_us)
        self.integrated = spec.representation == "integrated"
        w, h = spec.size if spec.binning == "bin" else self.sensor
        self._grid = (w, h)
        self._state = np.zeros(w * h)
        self._state_t: int | None = None  # µs the state refers to
        self._scale_mem = 0.0  # ln units: the released full scale (scale_release_s > 0)
        self._scale_t: int | None = None  # µs of the last frame's scale
        self._per_cell = (self.sensor[0] * self.sensor[1]) / float(w * h)
        from ..kernel import resolve

        #: "numba" when the integrated frames are made by the compiled kernel
        self.kernel = resolve(kernel) if self.integrated else "numpy"
        self._jit = None
        if self.kernel == "numba":
            from ..kernel import _events_jit

            self._jit = _events_jit
            self._scratch = np.zeros(w * h)
            self._img = np.empty(w * h, np.uint8)

    def push(self, events: Events) -> None:
        if not len(events):
            return
        if not self.integrated:  # (the integrated frame never reads the window)
            self.window.add(events)
            return
        tau = self.spec.decay_s * US
        t_new = int(events.t[-1])
        leak = 1.0 if self._state_t is None else math.exp(-(t_new - self._state_t) / tau)
        if self._jit is not None:
            w, h = self._grid
            decay = np.exp(-(t_new - events.t).astype(np.float64) / tau)
            bad = self._jit.push_integrated(self._state, leak, self._scratch, decay, events.x,
                                            events.y, events.on, self.spec.contrast,
                                            self.sensor[0], self.sensor[1], w, h)
            if bad >= 0:
                raise ValueError(f"event outside the {self.sensor[0]}x{self.sensor[1]} sensor "
                                 f"at ({int(events.x[bad])}, {int(events.y[bad])})")
            self._state_t = t_new
            return
        if self._state_t is not None:
            self._state *= leak
        weight = np.exp(-(t_new - events.t).astype(np.float64) / tau)
        weight *= np.where(events.on, self.spec.contrast, -self.spec.contrast)
        cells = _cells(events, self.sensor, self._grid)
        self._state += np.bincount(cells, weights=weight, minlength=self._state.size)
        self._state_t = t_new

    def frame(self, t_end_us: int) -> np.ndarray:
        """The frame for the instant ``t_end_us`` (the window ``[t_end - dt, t_end)``)."""
        if not self.integrated:
            return navigator_frame(self.window.window(t_end_us), t_end_us, self.spec,
                                   self.sensor)
        w, h = self._grid
        decay = 1.0
        if self._state_t is not None and t_end_us > self._state_t:
            decay = math.exp(-(t_end_us - self._state_t) / (self.spec.decay_s * US))
        floor = self.spec.min_scale_ln
        if self.spec.full_scale_ln == 0 and self.spec.scale_release_s > 0:
            floor = max(floor, self._released_scale(t_end_us, decay))
        if self._jit is not None:
            self._jit.integrated_frame(self._state, self._per_cell, decay,
                                       self.spec.full_scale_ln, floor, self._img)
            return self._img.reshape(h, w).copy()
        value = self._state / self._per_cell
        if decay != 1.0:
            value = value * decay
        if self.spec.full_scale_ln > 0:
            scale = self.spec.full_scale_ln
        else:
            nz = np.abs(value[value != 0])
            scale = max(float(np.percentile(nz, 98.0)) if nz.size else 0.0, floor)
        img = np.clip(128.0 + 127.0 * value / scale + 0.5, 0, 255).astype(np.uint8)
        return img.reshape(h, w)

    def _released_scale(self, t_end_us: int, decay: float) -> float:
        """The slowly released full scale at ``t_end_us`` (ln units): this frame's 98th
        percentile, or the last one's decayed with ``scale_release_s`` if larger."""
        value = np.abs(self._state[self._state != 0]) / self._per_cell
        if not value.size:
            own = 0.0
        elif self._jit is not None:  # the same percentile, compiled
            own = float(self._jit.percentile98(value)) * decay
        else:
            own = float(np.percentile(value, 98.0)) * decay
        mem = self._scale_mem
        if self._scale_t is not None and t_end_us > self._scale_t:
            mem *= math.exp(-(t_end_us - self._scale_t) / (self.spec.scale_release_s * US))
        self._scale_mem, self._scale_t = max(own, mem), t_end_us
        return self._scale_mem
