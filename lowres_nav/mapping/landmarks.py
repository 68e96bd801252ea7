"""Landmark peaks: distinctive moments of the left and right saliency signals.

Input is the per-frame joint density ``P`` of each side strip as the navigator
records it (``saliency_left`` / ``saliency_right`` in ``frames.csv``, see
:mod:`lowres_nav.mapping.saliency`), with the frame times (s), the modes and
the commanded forward speeds (m/s). The two sides are processed separately and
never merged. Per side:

1. **Mask.** Only frames in a driving mode (``centering``, ``homing``) count;
   the first ``settle_s`` seconds after entering a driving mode from any
   other mode count as zero too (the strip divergence ``Y`` still sees the
   rotation of the turn that just ended), and so do frames whose commanded
   ``|omega|`` exceeds ``max_omega`` (a camera swinging round sweeps the
   strips across the walls). Masked frames have ``P = 0``.
2. **Smooth.** ``S(t)`` = mean of ``P`` over the frames within
   ``smooth_s / 2`` seconds either side of ``t`` (a door edge sliding through
   the 5-pixel strip makes ``P`` flicker from frame to frame; the mean over
   half a second turns the flicker into one bump).
3. **Normalise.** ``D(t) = S(t) / B(t)`` where the background ``B(t)`` is the
   ``background_q`` quantile (default the 30th percentile) of ``S`` over the
   driving frames within ``background_s / 2`` seconds either side, floored
   at ``background_floor``. ``D`` is dimensionless: "how many times more
   salient than this stretch of corridor usually is", which makes one
   threshold serve bright and dim, textured and plain corridors alike.
4. **Hysteresis.** An episode opens when ``D`` rises to ``on`` or above and
   closes when it falls below ``off``. Frames with ``S`` below ``min_s`` never
   open an episode (so a flat, blank strip cannot trigger on its own noise).
5. **One peak per landmark.** Episodes of one side separated by less than
   ``merge_m`` metres of travel (the commanded speed integrated over time) and
   less than ``merge_max_s`` seconds are merged: a door's leading and trailing edges pass the strip about 0.9 m
   apart and give two bumps. A merged episode is one landmark.
6. **Where.** The landmark's time is the ``S``-weighted mean time of its
   episode frames (the bump's centre of mass); its frame is the frame nearest
   that time; its ``saliency`` is the largest ``S`` in the episode, its
   ``distinctiveness`` the largest ``D`` and its ``peak_index`` the frame of
   the largest ``S`` (the local maximum itself).

Everything is offline (centred windows); a run is analysed after it ends.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

DRIVING_MODES = ("centering", "homing")
SIDES = ("left", "right")


@dataclass(frozen=True)
class PeakParams:
    """How peaks are picked (units in the comments)."""

    smooth_s: float = 0.5  # s, width of the centred moving mean of P
    background_s: float = 20.0  # s, width of the centred window of the background quantile
    background_q: float = 0.3  # quantile (0..1) of S taken as the background
    background_floor: float = 1e-3  # lowest background, units of P
    on: float = 8.0  # D at or above this opens an episode (dimensionless)
    off: float = 3.0  # D below this closes it
    min_s: float = 0.02  # S must reach this (units of P) to open an episode
    merge_m: float = 0.8  # m of travel: closer episodes of one side are one landmark
    merge_max_s: float = 4.0  # s: episodes further apart in time are never merged
    settle_s: float = 1.0  # s ignored after entering a driving mode
    max_omega: float = 0.3  # rad/s: frames commanding a faster rotation are ignored
    driving_modes: tuple[str, ...] = DRIVING_MODES

    def __post_init__(self) -> None:
        for name in ("smooth_s", "background_s", "background_floor", "on", "off", "max_omega"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"peak parameter {name} must be a positive number, got {value!r}")
        for name in ("min_s", "merge_m", "merge_max_s", "settle_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"peak parameter {name} must be >= 0, got {value!r}")
        if not 0.0 <= self.background_q <= 1.0:
            raise ValueError(f"peak parameter background_q must be in 0..1, got {self.background_q!r}")
        if self.off > self.on:
            raise ValueError(f"peak parameter off ({self.off}) must not exceed on ({self.on})")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["driving_modes"] = list(self.driving_modes)
        return d


@dataclass(frozen=True)
class Landmark:
    """One detected landmark on one side.

    ``index`` is the frame (row of frames.csv) nearest ``t`` (s); ``t_start``
    and ``t_end`` (s) bound the merged episode; ``saliency`` is the peak of the
    smoothed joint density ``S`` (units of P); ``distinctiveness`` the peak of
    ``D = S / background`` (dimensionless); ``peak_index`` the frame of the
    largest ``S``.
    """

    side: str
    index: int
    t: float
    t_start: float
    t_end: float
    saliency: float
    distinctiveness: float
    peak_index: int


@dataclass
class SideSignal:
    """Intermediate signals of one side, per frame (for plots and tests)."""

    p: np.ndarray  # masked raw joint density
    s: np.ndarray  # smoothed
    background: np.ndarray
    d: np.ndarray  # distinctiveness S / background
    landmarks: list[Landmark] = field(default_factory=list)


def driving_mask(t: np.ndarray, mode: np.ndarray, params: PeakParams,
                 omega: np.ndarray | None = None) -> np.ndarray:
    """True for frames that count: driving modes, past the settle time, slow rotation."""
    t = np.asarray(t, dtype=float)
    drive = np.array([m in params.driving_modes for m in mode], dtype=bool)
    ok = drive.copy()
    if omega is not None:
        ok &= ~(np.abs(np.nan_to_num(np.asarray(omega, dtype=float))) > params.max_omega)
    entered = -math.inf
    for i in range(len(t)):
        if drive[i] and (i == 0 or not drive[i - 1]):
            entered = t[i] if i > 0 else -math.inf  # the run start needs no settling
        if drive[i] and t[i] - entered < params.settle_s:
            ok[i] = False
    return ok


def _window_bounds(t: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    lo = np.searchsorted(t, t - half, side="left")
    hi = np.searchsorted(t, t + half, side="right")
    return lo, hi


def centred_mean(t: np.ndarray, x: np.ndarray, width_s: float) -> np.ndarray:
    """Mean of ``x`` over samples within ``width_s / 2`` s either side (t sorted)."""
    lo, hi = _window_bounds(t, 0.5 * width_s)
    c = np.concatenate(([0.0], np.cumsum(x, dtype=float)))
    n = np.maximum(hi - lo, 1)
    return (c[hi] - c[lo]) / n


def centred_quantile(t: np.ndarray, x: np.ndarray, valid: np.ndarray, width_s: float, q: float,
                     step: int = 15) -> np.ndarray:
    """``q``-quantile of the valid ``x`` within ``width_s / 2`` s either side.

    Computed every ``step`` frames and held in between (the background moves
    slowly); NaN where a window holds no valid sample.
    """
    n = len(t)
    out = np.full(n, math.nan)
    if n == 0:
        return out
    lo, hi = _window_bounds(t, 0.5 * width_s)
    for i in range(0, n, step):
        sel = x[lo[i]:hi[i]][valid[lo[i]:hi[i]]]
        if sel.size:
            out[i:i + step] = np.quantile(sel, q)
    return out


def hysteresis_episodes(d: np.ndarray, on: float, off: float,
                        allowed: np.ndarray | None = None) -> list[tuple[int, int]]:
    """[(first, last)] frame ranges where ``d`` rose to ``on`` and stayed >= ``off``.

    ``allowed`` (bool per frame) says where an episode may open.
    """
    episodes: list[tuple[int, int]] = []
    start = -1
    for i, v in enumerate(d):
        if start < 0:
            if v >= on and (allowed is None or allowed[i]):
                start = i
        elif not v >= off:  # NaN closes too
            episodes.append((start, i - 1))
            start = -1
    if start >= 0:
        episodes.append((start, len(d) - 1))
    return episodes


def travelled(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance (m) from the start, integrating |v| (m/s) held over each frame interval."""
    t = np.asarray(t, dtype=float)
    v = np.nan_to_num(np.abs(np.asarray(v, dtype=float)))
    if len(t) == 0:
        return np.zeros(0)
    step = np.diff(t, prepend=t[0]) * np.concatenate(([0.0], v[:-1]))
    return np.cumsum(step)


def side_signal(t: np.ndarray, p: np.ndarray, valid: np.ndarray, params: PeakParams) -> SideSignal:
    """Masked, smoothed and normalised signal of one side (steps 1-3)."""
    p = np.where(valid, np.nan_to_num(np.asarray(p, dtype=float)), 0.0)
    s = centred_mean(t, p, params.smooth_s)
    s = np.where(valid, s, 0.0)
    b = centred_quantile(t, s, valid, params.background_s, params.background_q)
    b = np.maximum(np.nan_to_num(b, nan=params.background_floor), params.background_floor)
    return SideSignal(p, s, b, s / b)


def pick_peaks(t: np.ndarray, sig: SideSignal, valid: np.ndarray, dist: np.ndarray,
               side: str, params: PeakParams) -> list[Landmark]:
    """Steps 4-6: hysteresis episodes, merged by travel, one landmark each."""
    allowed = valid & (sig.s >= params.min_s)
    eps = hysteresis_episodes(np.where(valid, sig.d, 0.0), params.on, params.off, allowed)
    merged: list[list[int]] = []
    for a, b in eps:
        if (merged and dist[a] - dist[merged[-1][1]] < params.merge_m
                and t[a] - t[merged[-1][1]] < params.merge_max_s):
            merged[-1][1] = b
        else:
            merged.append([a, b])
    out = []
    for a, b in merged:
        w = sig.s[a:b + 1]
        tt = t[a:b + 1]
        tc = float((w * tt).sum() / w.sum()) if w.sum() > 0 else float(tt.mean())
        k = a + int(np.argmin(np.abs(tt - tc)))
        out.append(Landmark(side, int(k), tc, float(t[a]), float(t[b]), float(w.max()),
                            float(sig.d[a:b + 1].max()), a + int(np.argmax(w))))
    return out


def detect_landmarks(t, mode, v, saliency_left, saliency_right,
                     params: PeakParams | None = None, omega=None) -> dict[str, SideSignal]:
    """Landmarks of both sides from per-frame arrays.

    ``t`` s (non-decreasing), ``mode`` strings, ``v`` commanded m/s, saliency
    in units of P, ``omega`` commanded rad/s (optional: without it no frame
    is masked for rotating). Returns ``{"left": SideSignal, "right": SideSignal}``; each
    holds its ``landmarks`` in time order.
    """
    params = params if params is not None else PeakParams()
    t = np.asarray(t, dtype=float)
    if len(t) and np.any(np.diff(t) < 0):
        raise ValueError("frame times must not decrease")
    valid = driving_mask(t, mode, params, omega)
    dist = travelled(t, v)
    out = {}
    for side, p in zip(SIDES, (saliency_left, saliency_right)):
        sig = side_signal(t, np.asarray(p, dtype=float), valid, params)
        sig.landmarks = pick_peaks(t, sig, valid, dist, side, params)
        out[side] = sig
    return out


def landmarks_from_frames(frames: dict[str, np.ndarray],
                          params: PeakParams | None = None) -> list[Landmark]:
    """All landmarks (both sides, time order) from ``read_frames_csv`` columns."""
    for key in ("t", "mode", "v", "saliency_left", "saliency_right"):
        if key not in frames:
            raise KeyError(key)
    sig = detect_landmarks(frames["t"], frames["mode"], frames["v"], frames["saliency_left"],
                           frames["saliency_right"], params, frames.get("omega"))
    return sorted(sig["left"].landmarks + sig["right"].landmarks, key=lambda m: (m.t, m.side))
