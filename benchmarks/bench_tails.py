"""Where the long-run p99 comes from: the step's own variation, or the host's.

    python benchmarks/bench_tails.py [--frames 100000] [--replays 3] [--realtime]
                                     [--repeat ROUTE_DIR] [--kernel auto|numba|numpy]
                                     [--json FILE]

The step is deterministic: ``--replays`` identical navigators (and, with ``--repeat``,
identical repeat controllers) are fed the same frames at the same times, in interleaved
blocks, so frame ``i`` costs the same work in every replay. A delay the host adds (a
scheduler slice, an interrupt, the hypervisor taking the virtual CPU away) rarely hits
the same frame in every replay, so the per-frame **minimum over the replays** is the
step's own cost, and its tail is ours: a frame slow in every replay is slow because of
what the code did on it (the modes and events of such frames are listed). The floor
(cv2 gray + area resize of the same frames) is timed the same way.

Also counted, in the same run: the garbage collector's collections per generation and
their durations (``gc.callbacks``; with ``--realtime`` it is frozen and off), and the
host's own gaps (:func:`lowres_nav.profile.host_jitter`: a loop reading the clock, every
gap over 20 µs). ``--realtime``: the conditions of ``lowres-nav profile --realtime``.
Timings on a shared machine are noisy: every figure is taken in one run.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lowres_nav.profile import (_passes, _route_frames, default_source, load_frames,  # noqa: E402
                                make_navigator, timing_conditions)


def tails(us: np.ndarray) -> dict:
    med = float(np.median(us))
    p99 = float(np.percentile(us, 99))
    return {"median_us": med, "p99_us": p99, "p999_us": float(np.percentile(us, 99.9)),
            "max_us": float(us.max()), "p99_over_median": p99 / med,
            "share_over_2x_median": float(np.mean(us > 2.0 * med))}


class GcWatch:
    """Collections per generation and their durations, from gc.callbacks."""

    def __init__(self) -> None:
        self.count = Counter()
        self.max_ms = Counter()
        self._t0 = 0

    def __call__(self, phase, info) -> None:
        if phase == "start":
            self._t0 = time.perf_counter_ns()
        else:
            g = info["generation"]
            ms = (time.perf_counter_ns() - self._t0) / 1e6
            self.count[g] += 1
            self.max_ms[g] = max(self.max_ms[g], ms)

    def summary(self) -> dict:
        return {f"gen{g}": {"collections": self.count[g], "max_ms": round(self.max_ms[g], 3)}
                for g in range(3)}


def run(frames: list[np.ndarray], n: int, replays: int, realtime: bool, kernel: str,
        route_dir: Path | None) -> dict:
    from firmware_bridge.base import Odometry

    cv2.setNumThreads(1)
    navs = [make_navigator(kernel) for _ in range(replays)]
    reps, rep_frames, per_m = [], None, 0.0
    if route_dir is not None:
        from lowres_nav.repeat import RepeatController, load_route

        route = load_route(route_dir, expect_size=(32, 24))
        rep_frames = [cv2.resize(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR),
                                 (320, 240)) for f in _route_frames(route_dir, route, 600)]
        per_m = route.route_length_m / len(rep_frames)
        reps = [RepeatController(route, kernel=kernel) for _ in range(replays)]
        reps[0].warm_up()
    m = len(frames)
    floor = np.zeros((replays, n), np.int64)
    step = np.zeros((replays, n), np.int64)
    rstep = np.zeros((replays, n), np.int64) if reps else None
    modes: list[str] = [""] * n
    perf = time.perf_counter_ns
    blocks, per_block = _passes(n, 6, realtime)
    watch = GcWatch()
    with timing_conditions(realtime) as (timing, pause):
        gc.callbacks.append(watch)  # the collections of the timed loop only
        try:
            for b in range(blocks):
                lo, hi = b * per_block, min(n, (b + 1) * per_block)
                for r in range(replays):
                    row = floor[r]
                    for i in range(lo, hi):
                        f = frames[i % m]
                        t0 = perf()
                        cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), (32, 24),
                                   interpolation=cv2.INTER_AREA)
                        row[i] = perf() - t0
                    pause()
                    nav, row = navs[r], step[r]
                    for i in range(lo, hi):
                        f = frames[i % m]
                        t0 = perf()
                        rec = nav.step(f, i / 30.0)
                        row[i] = perf() - t0
                        if r == 0:
                            modes[i] = f"{rec.mode}/{rec.event}" if rec.event else rec.mode
                    pause()
                    if reps:
                        ctrl, row, k_n = reps[r], rstep[r], len(rep_frames)
                        for i in range(lo, hi):
                            j = i % k_n
                            if j == 0:
                                ctrl.reset()
                            t0 = perf()
                            ctrl.step(rep_frames[j], i / 30.0,
                                          Odometry(i / 30.0, j * per_m, 0.0, 0.0))
                            row[i] = perf() - t0
                        pause()
        finally:
            gc.callbacks.remove(watch)
    out = {"frames": n, "replays": replays, "kernel": navs[0].kernel,
           "timing": {k: v for k, v in timing.items()}, "gc": watch.summary()}
    for name, arr in (("floor", floor), ("navigator_step", step), ("repeat_step", rstep)):
        if arr is None:
            continue
        us = arr / 1000.0
        own = us.min(axis=0)
        res = {"raw": tails(us[0]), "min_over_replays": tails(own)}
        if name == "navigator_step":
            slow = np.nonzero(own > 2.0 * np.median(own))[0]
            res["slow_in_every_replay"] = {"frames": int(slow.size),
                                           "modes": dict(Counter(modes[i] for i in slow))}
        out[name] = res
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=100000, help="steps per replay")
    ap.add_argument("--replays", type=int, default=3)
    ap.add_argument("--realtime", action="store_true",
                    help="pinned, SCHED_FIFO, gc frozen and off (as `lowres-nav profile --realtime`)")
    ap.add_argument("--repeat", metavar="ROUTE_DIR", help="also a repeat controller on this route")
    ap.add_argument("--kernel", choices=("auto", "numba", "numpy"), default="auto")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    if args.frames < 6 or args.replays < 2:
        ap.error("--frames must be >= 6 and --replays >= 2")
    frames = load_frames(default_source(), (320, 240))
    res = run(frames, args.frames, args.replays, args.realtime, args.kernel,
              Path(args.repeat) if args.repeat else None)
    tm = res["timing"]
    print(f"{res['frames']} frames x {res['replays']} replays, {res['kernel']} path; "
          f"{'realtime: CPU %s, %s, gc %s' % (tm['cpu'], tm['policy'], tm['gc']) if tm['realtime'] else 'normal scheduling, gc on'}")
    hj = tm.get("host_jitter")
    if hj:
        print(f"host: {hj['gaps_per_s']:.0f} gaps > {hj['threshold_us']:g} us a second in a "
              f"clock-reading loop, {hj['lost_pct']:.2f} % of the time, largest {hj['max_us']:.0f} us")
    print(f"{'':<34}{'p50 us':>9}{'p99 us':>9}{'p99.9 us':>10}{'max us':>10}{'p99/p50':>9}"
          f"{'> 2x p50':>10}")
    for name in ("floor", "navigator_step", "repeat_step"):
        if name not in res:
            continue
        for kind in ("raw", "min_over_replays"):
            d = res[name][kind]
            print(f"{name + ' ' + kind.replace('_', ' '):<34}{d['median_us']:>9.1f}"
                  f"{d['p99_us']:>9.1f}{d['p999_us']:>10.1f}{d['max_us']:>10.1f}"
                  f"{d['p99_over_median']:>9.2f}{100 * d['share_over_2x_median']:>9.2f}%")
    slow = res["navigator_step"]["slow_in_every_replay"]
    print(f"navigator frames over 2x the median in every replay: {slow['frames']} {slow['modes']}")
    print("gc collections during the run:", res["gc"])
    print(f"load average before {tm['load_average_before']}, after {tm['load_average_after']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
