"""Frames-per-second benchmark: the three ratios of the fps budget, and a long steady run.

    python benchmarks/bench_fps.py [--frames 5000] [--long 100000] [--kernel auto|numba|numpy]
                                   [--json FILE]

1. step / floor: median ``Navigator.step`` (320x240 BGR frame -> command, with the
   command encoded as two ODrive frames) over median OpenCV gray conversion +
   area resize of the same frames, measured in interleaved blocks in one process
   (``lowres_nav.profile.run_profile``). Target <= 2.
2. frames per second on one core (OpenCV pinned to one thread). Target >= 10,000.
3. replay overhead: wall time of ``lowres-nav replay`` of a folder of PNGs over the
   wall time of decoding the same images alone on one thread, with decoding inline
   (``--jobs 0``), on one background thread (``--jobs 1``, the default: decoding
   overlaps the navigator) and on two. Target <= 1.10.
4. a long run (default 100,000 frames, a 55-minute drive at 30 Hz) through the
   navigator and the run logger: resident memory sampled every 10,000 frames and the
   p99 / median step time. Targets: flat memory, p99 <= 2 x median.

``--kernel`` picks the navigator's percepts (the fused numba kernel or the numpy
reference; default auto: numba when installed); with the kernel, the profile also times
the numpy path in the same blocks. Timings on a shared machine are noisy: every figure is
a ratio or a median taken in one run, with the compared things interleaved.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from lowres_nav.navigator import Navigator  # noqa: E402
from lowres_nav.profile import format_table, load_frames, run_profile  # noqa: E402
from lowres_nav.replay import replay  # noqa: E402
from lowres_nav.runlog import RunLog  # noqa: E402
from lowres_nav.sources import list_images, read_image  # noqa: E402


def rss_mib() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def replay_overhead(frames: list[np.ndarray], n_images: int, rounds: int = 5) -> dict:
    """Wall time of replay (inline decoding, 1 and 2 background decoders) over decoding alone."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "seq"
        folder.mkdir()
        for i in range(n_images):
            cv2.imwrite(str(folder / f"frame_{i:06d}.png"), frames[i % len(frames)])
        files = list_images(folder)
        decode, rep = [], {0: [], 1: [], 2: []}
        for r in range(rounds):
            t0 = time.perf_counter()
            for f in files:
                read_image(f)
            decode.append(time.perf_counter() - t0)
            for jobs, out in rep.items():
                t0 = time.perf_counter()
                replay(folder, Path(tmp) / f"out{jobs}_{r}", jobs=jobs,
                       progress_stream=open(os.devnull, "w"))
                out.append(time.perf_counter() - t0)
        d = statistics.median(decode)
        res = {"images": n_images, "decode_only_s": d}
        for jobs, out in rep.items():
            res[f"replay_jobs{jobs}_s"] = statistics.median(out)
            res[f"ratio_jobs{jobs}"] = statistics.median(out) / d
        return res


def long_run(frames: list[np.ndarray], n: int, kernel: str = "auto") -> dict:
    cv2.setNumThreads(1)
    nav = Navigator(kernel=kernel)
    nav.warm_up()
    gc.freeze()  # as `lowres-nav run` does after its warm-up
    samples = []
    with tempfile.TemporaryDirectory() as tmp:
        with RunLog(tmp) as log:
            step_us = np.empty(n)
            for i in range(n):
                rec = nav.step(frames[i % len(frames)], i / 30.0)
                log.write(rec)
                step_us[i] = rec.step_us
                if i % 10000 == 0 or i == n - 1:
                    samples.append((i, round(rss_mib(), 2)))
            csv_mib = log.frames_path.stat().st_size / 2**20
    med = float(np.median(step_us))
    p99 = float(np.percentile(step_us, 99))
    after_warmup = [m for i, m in samples if i >= 10000] or [samples[-1][1]]
    return {"frames": n, "kernel": nav.kernel, "rss_mib_samples": samples,
            "rss_growth_after_10k_frames_mib": max(after_warmup) - min(after_warmup),
            "frames_csv_mib": round(csv_mib, 1), "step_median_us": med, "step_p99_us": p99,
            "p99_over_median": p99 / med}


_STARTUP = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from lowres_nav import Navigator
nav = Navigator(kernel=sys.argv[1])
t1 = time.perf_counter()
spent = nav.warm_up()
t2 = time.perf_counter()
frame = np.full((240, 320, 3), 90, np.uint8)
nav.step(frame, 0.0)
t3 = time.perf_counter()
nav.step(frame, 1 / 30)
t4 = time.perf_counter()
print(json.dumps({"import_and_construct_s": t1 - t0, "warm_up_s": t2 - t1,
                  "warm_up_detail": spent, "first_step_s": t3 - t2, "second_step_s": t4 - t3}))
"""


_STARTUP_REPEAT = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np
from firmware_bridge.base import Odometry
from lowres_nav.kernel.repeat import synthetic_route
from lowres_nav.repeat import RepeatController
ctrl = RepeatController(synthetic_route(np.random.default_rng(1), 40), kernel=sys.argv[1])
t1 = time.perf_counter()
spent = ctrl.warm_up()
t2 = time.perf_counter()
frame = np.full((240, 320, 3), 90, np.uint8)
ctrl.step(frame, 0.0, Odometry(0.0, 0.0, 0.0, 0.0))
t3 = time.perf_counter()
ctrl.step(frame, 1 / 30, Odometry(1 / 30, 0.01, 0.0, 0.0))
t4 = time.perf_counter()
print(json.dumps({"import_and_construct_s": t1 - t0, "warm_up_s": t2 - t1,
                  "warm_up_detail": spent, "first_step_s": t3 - t2, "second_step_s": t4 - t3}))
"""


def startup(kernel: str) -> dict:
    """Cold start (an empty numba cache: every kernel compiled) and warm start (the cache
    written by the cold one loaded), each in a fresh interpreter: import, warm_up(), then
    the first and second step on a 320x240 frame; for the navigator, then (a cache of
    its own) for a repeat controller on a synthetic 40-keyframe route."""
    import subprocess

    out = {}
    for who, script in (("navigator", _STARTUP), ("repeat", _STARTUP_REPEAT)):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            for name in ("cold", "warm"):
                run = subprocess.run([sys.executable, "-c", script, kernel], env=env,
                                     check=True, capture_output=True, text=True, cwd=str(REPO))
                out[f"{who} {name}"] = json.loads(run.stdout.strip().splitlines()[-1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=5000, help="steps per profile pass")
    ap.add_argument("--images", type=int, default=300, help="PNG images for the replay ratio")
    ap.add_argument("--long", type=int, default=100000, help="frames of the long run (0: skip)")
    ap.add_argument("--source", default=None, help="frames (default: bundled sequence)")
    ap.add_argument("--kernel", choices=("auto", "numba", "numpy"), default="auto",
                    help="the navigator's percepts (default: numba when installed)")
    ap.add_argument("--startup", action="store_true",
                    help="only measure cold and warm start of the navigator and of a repeat "
                         "controller (fresh interpreters, an empty numba cache, then the "
                         "cache it wrote)")
    ap.add_argument("--json", help="write all results here")
    args = ap.parse_args(argv)
    if args.startup:
        res = startup(args.kernel)
        for name, r in res.items():
            print(f"{name} start: import + construct {r['import_and_construct_s']:.2f} s, "
                  f"warm_up() {r['warm_up_s']:.2f} s, then first step "
                  f"{r['first_step_s'] * 1e3:.2f} ms, second {r['second_step_s'] * 1e3:.2f} ms")
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=2))
        return 0

    prof = run_profile(args.source, args.frames, kernel=args.kernel)
    print(format_table(prof))
    frames = load_frames(prof["source"] if args.source is None else args.source, (320, 240))
    print("\nreplay overhead ...", file=sys.stderr)
    rep = replay_overhead(frames, args.images)
    print(f"\nreplay of {rep['images']} PNGs (320x240): decode alone {rep['decode_only_s']:.3f} s; "
          f"replay --jobs 0 (inline) {rep['replay_jobs0_s']:.3f} s (ratio {rep['ratio_jobs0']:.3f}), "
          f"--jobs 1 (default) {rep['replay_jobs1_s']:.3f} s (ratio {rep['ratio_jobs1']:.3f}), "
          f"--jobs 2 {rep['replay_jobs2_s']:.3f} s (ratio {rep['ratio_jobs2']:.3f}); target <= 1.10")
    result = {"profile": prof, "replay": rep}
    if args.long:
        print(f"long run of {args.long} frames ...", file=sys.stderr)
        lr = long_run(frames, args.long, args.kernel)
        print(f"\nlong run: {lr['frames']} frames, RSS samples (frame, MiB) {lr['rss_mib_samples']}, "
              f"growth after 10k frames {lr['rss_growth_after_10k_frames_mib']:.2f} MiB; "
              f"step median {lr['step_median_us']:.1f} us, p99 {lr['step_p99_us']:.1f} us "
              f"(p99/median {lr['p99_over_median']:.2f}; target <= 2)")
        result["long_run"] = lr
    print(f"\nSUMMARY ({prof['kernel']} path) step/floor {prof['ratio_step_to_floor']:.2f} (<= 2), "
          f"fps {prof['fps_one_core']:,.0f} (>= 10,000), replay/decode {rep['ratio_jobs1']:.3f} "
          f"(<= 1.10)")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
