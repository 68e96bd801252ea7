"""The end-of-corridor test on event frames, open loop: scripted approaches to end walls.

The navigator declares a corridor's end when its filtered time to contact (TTC) stays at
or below ``end_ttc_ratio`` of the corridor's own TTC for ``end_confirm_frames`` frames
(``Navigator._expansion_tests``). This script drives the simulated event camera down a
corridor to its end wall along a scripted path (the axis, a slow +-1 deg weave, 0.4 m/s,
no closed loop: the same poses for every candidate), makes the event frames of each
candidate ``FrameSpec``, and replays the navigator's TTC filter and end test on them for
each set of navigator settings. Per (world, frames, settings) it prints:

* **TTC last 2 m**: the median filtered TTC (s) over the last 2 m (the truth falls from
  5 s to 0.75 s there);
* **rank corr.**: Spearman correlation of the filtered TTC with the true TTC over the
  last 6 m;
* **false ends**: the distances to the end wall (m) at which the end test fires farther
  than 5 m from it (the goals of ``straight`` and ``l-turn`` accept an end within 5 m);
  the test is re-armed after each, as if the robot had driven on;
* **end at**: the distance (m) at which it first fires within 5 m of the wall, ``-``
  when it never does (the robot drives into the wall unless another test stops it;
  closer than ~0.5 m leaves no room to stop).

Frames are cached in ``--cache`` (default /tmp/event_ttc), keyed by world, light,
FrameSpec and seed, so re-scoring navigator settings costs no rendering.

Run: ``python benchmarks/event_ttc.py [--worlds straight,l-turn,night] [--quick]``.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import sys
from dataclasses import replace

import numpy as np

from lowres_nav import metrics
from lowres_nav.config import NavigatorConfig
from lowres_nav.events.frames import FrameSpec
from lowres_nav.events.sim import sensor_spec
from lowres_nav.sim.robot import Pose
from lowres_nav.sim.sensors import EventSensor
from lowres_nav.sim.world import load_world

from event_frames import spearman  # beside this script (benchmarks/)

FPS = 30.0
SPEED = 0.4  # m/s

#: world -> (start x, end wall x), the robot drives along y = 0 heading +x
APPROACHES = {"straight": (1.0, 24.0), "l-turn": (1.0, 15.0), "night": (1.0, 15.0)}
STOP_SHORT_M = 0.3  # the drive ends this far from the wall

FRAMES = {
    "integrated 0.5 s (phase 2 default)": FrameSpec(decay_s=0.5),
    "integrated 0.25 s": FrameSpec(decay_s=0.25),
    "integrated 0.2 s": FrameSpec(decay_s=0.2),
    "integrated 0.15 s": FrameSpec(decay_s=0.15),
    "integrated 0.1 s": FrameSpec(decay_s=0.1),
    "integrated 0.5 s, contrast 0.125": FrameSpec(decay_s=0.5, contrast=0.125),
    "integrated 0.25 s, fixed 1 ln": FrameSpec(decay_s=0.25, full_scale_ln=1.0),
    "integrated 0.5 s, fixed 2 ln": FrameSpec(decay_s=0.5, full_scale_ln=2.0),
}


def approach(world: str, weave_deg: float = 1.0, period_s: float = 5.0):
    x0, wall = APPROACHES[world]
    n = int((wall - STOP_SHORT_M - x0) / SPEED * FPS)
    for i in range(n):
        t = i / FPS
        yaw = math.radians(weave_deg) * math.sin(2 * math.pi * t / period_s)
        yield t, Pose(x0 + SPEED * t, 0.0, yaw)


def frames_for(world: str, spec: FrameSpec, seed: int, cache: str) -> np.ndarray:
    key = hashlib.sha1(json.dumps([world, spec.as_dict(), seed, APPROACHES[world],
                                   STOP_SHORT_M], sort_keys=True).encode()).hexdigest()[:16]
    path = os.path.join(cache, f"{world}-{key}.npy")
    if os.path.exists(path):
        return np.load(path)
    w = load_world(world)
    sensor = EventSensor(w, sensor_spec("davis346"), spec, seed=seed)
    out = np.stack([metrics.downsample(sensor.capture(t, pose))
                    for t, pose in approach(world)])
    os.makedirs(cache, exist_ok=True)
    np.save(path, out)
    return out


def end_test(frames: np.ndarray, cfg: NavigatorConfig) -> tuple[np.ndarray, list[int]]:
    """(filtered TTC per frame in s, NaN until the filter is full; the frames at which the
    relative end test fires, re-armed after each), as Navigator._expansion_tests computes them on a
    corridor driven from its start (the absolute stand-in of the first second ignored)."""
    k = cfg.ttc_baseline_frames
    past: list[np.ndarray] = []
    rates: list[float] = []
    ring: list[float] = []
    tick = 0
    run = 0
    fired: list[int] = []
    out = np.full(len(frames), math.nan)
    ratio = np.full(len(frames), math.nan)
    for i, f in enumerate(frames):
        img = f.astype(np.float32)
        if past:
            tau, _, _ = metrics.time_to_contact_foe(past[0], img, region=cfg.ttc_region)
            ttc = len(past) * tau
            rates.append(1.0 / ttc if ttc != 0.0 and math.isfinite(ttc) else 0.0)
        past.append(img)
        if len(past) > k:
            past.pop(0)
        rates = rates[-cfg.ttc_window:]
        if len(rates) < cfg.ttc_window:
            continue
        rate = float(np.median(rates))
        if not rate > 0.0:
            run = 0
            continue
        tau = 1.0 / rate
        out[i] = tau / FPS
        tick += 1
        every = cfg.corridor_ttc_every if len(ring) >= 10 else max(1, cfg.corridor_ttc_every // 3)
        if tick >= every:
            tick = 0
            ring = (ring + [tau])[-cfg.corridor_ttc_samples:]
        if len(ring) < 3:
            continue
        ratio[i] = tau / float(np.median(ring))
        run = run + 1 if ratio[i] <= cfg.end_ttc_ratio else 0
        if run >= cfg.end_confirm_frames and i / FPS >= cfg.min_corridor_s:
            fired.append(i)
            run = 0  # re-armed: the next end needs another end_confirm_frames
    end_test.ratio = ratio
    return out, fired


def sustained(ratio: np.ndarray, n: int) -> np.ndarray:
    """Per frame, the largest ratio of the ``n`` frames ending there (NaN counts as
    never low): the end test with ``end_ttc_ratio`` r fires at frame i iff r >= it."""
    r = np.where(np.isfinite(ratio), ratio, np.inf)
    out = np.full(len(r), np.inf)
    for i in range(n - 1, len(r)):
        out[i] = r[i - n + 1:i + 1].max()
    return out


def score(world: str, frames: np.ndarray, cfg: NavigatorConfig) -> dict:
    x0, wall = APPROACHES[world]
    dist = wall - (x0 + SPEED * np.arange(len(frames)) / FPS)
    ttc, fired = end_test(frames, cfg)
    sus = sustained(end_test.ratio, cfg.end_confirm_frames)
    t = np.arange(len(frames)) / FPS
    last2 = ttc[dist <= 2.0]
    near = dist <= 6.0
    return {"ttc_last2": float(np.nanmedian(last2)) if np.isfinite(last2).any() else math.nan,
            "rho": spearman(ttc[near], dist[near] / SPEED),
            # the end ratio needed to fire within the last 2 m, and the one that fires
            # a false end (farther than 5 m, after min_corridor_s)
            "need": float(sus[dist <= 2.0].min()),
            "false_at": float(sus[(dist > 5.0) & (t >= cfg.min_corridor_s)].min()),
            "false_at_5s": float(sus[(dist > 5.0) & (t >= 5.0)].min()),
            "false_ends": [float(dist[i]) for i in fired if dist[i] > 5.0],
            "end_at": next((float(dist[i]) for i in fired if dist[i] <= 5.0), math.nan)}


def parse_settings(text: str) -> list[dict]:
    """``"end_ttc_ratio=0.25,0.35;ttc_baseline_frames=4,8"`` -> the grid of override dicts."""
    axes = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        name, values = part.split("=")
        kind = type(getattr(NavigatorConfig(), name.strip()))
        axes.append([(name.strip(), kind(v)) for v in values.split(",")])
    return [dict(combo) for combo in itertools.product(*axes)] if axes else [{}]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="straight,l-turn,night")
    ap.add_argument("--frames", help="semicolon-separated FRAMES names (default: all)")
    ap.add_argument("--settings", default="end_ttc_ratio=0.25,0.35",
                    help="navigator override grid, e.g. 'end_ttc_ratio=0.25,0.35;"
                         "ttc_baseline_frames=4,8'")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default="/tmp/event_ttc")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.frames.split(";")] if args.frames else list(FRAMES)
    grid = parse_settings(args.settings)
    print("| world | frames | navigator overrides | TTC last 2 m (s) | rank corr. | false ends at (m) | end at (m) | ratio needed last 2 m | ratio of a false end (after min_corridor_s / 5 s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for world in args.worlds.split(","):
        for name in names:
            frames = frames_for(world, FRAMES[name], args.seed, args.cache)
            for over in grid:
                r = score(world, frames, replace(NavigatorConfig(), **over))
                label = ", ".join(f"{k}={v}" for k, v in over.items()) or "defaults"
                end = f"{r['end_at']:.2f}" if math.isfinite(r["end_at"]) else "-"
                false = " ".join(f"{d:.1f}" for d in r["false_ends"]) or "-"
                print(f"| {world} | {name} | {label} | {r['ttc_last2']:.1f} | {r['rho']:.2f} | "
                      f"{false} | {end} | {r['need']:.3f} | {r['false_at']:.3f} / "
                      f"{r['false_at_5s']:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
