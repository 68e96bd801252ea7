"""Raw against corrected odometry over simulator run folders: the table of docs/mapping.md.

``python -m lowres_nav.mapping.compare DIR [DIR ...]`` reads every run folder below each
DIR that has ``frames.csv`` and a ``trajectory.csv`` with the true poses (what ``lowres-nav
sim`` writes, e.g. ``sim --suite --out OUT`` -> ``OUT/runs/*``) and prints, per run, the
final and the mean position error (m) against the truth of the raw wheel odometry and of
the corridor-axis correction (``correct_heading_axes``, the maps' default): with its first
axis from the odometry alone and with the first axis seen in the run's recorded frames
(``sequence/``, ``sim --record``; the same as the odometry-only one for a folder without
them), both as the rule was before the drift check (and the cap on the followed view, and
the lost-lights rule at a corridor's end: ``hold_modes=()``), and
the maps' default (first axis seen on the lights and the walls: frames.csv's
``wall_vp_col``, see ``view_heading.run_views``; and the drift check: the corrected path falls back to the walls' first
axis, the odometry's, then to raw, where it differs from the raw path by more than the
odometry's drift can explain; the column says which it is), the default / raw ratios, and
how many runs each beats raw on both; last, per world (errors averaged over its seeds),
how many worlds the default beats raw on both.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from ..runlog import read_frames_csv
from .odometry import Path2D, correct_heading_axes, load_run_odometry
from .view_heading import BothHeadings, run_views


def _errors(p: Path2D, truth: Path2D) -> tuple[float, float]:
    return p.final_error(truth), float(np.mean(np.hypot(p.x - truth.x, p.y - truth.y)))


def compare_run(run_dir: Path) -> dict | None:
    """Errors of the three paths of one finished sim run folder (it has summary.json);
    None when it has no truth or is not finished."""
    if not all((run_dir / f).is_file() for f in ("frames.csv", "trajectory.csv", "summary.json")):
        return None
    fr = read_frames_csv(run_dir / "frames.csv")
    odo = load_run_odometry(run_dir, fr["t"])
    if odo.truth is None:
        return None
    both, walls = run_views(run_dir, fr.get("wall_vp_col"))
    # the lights only, for the "before" columns (the same frames, read once)
    view = both.first if isinstance(both, BothHeadings) else both
    t, mode = fr["t"], fr["mode"]
    before = dict(drift_check=False, hold_modes=(), misalign_rad=math.inf,
                  start_misalign_rad=math.inf)
    paths = {"raw": odo.raw,
             "odometry": correct_heading_axes(t, mode, odo.raw, **before),
             "seen": correct_heading_axes(t, mode, odo.raw, view_heading=view, **before),
             "default": correct_heading_axes(t, mode, odo.raw, view_heading=both,
                                             wall_heading=walls)}
    return {"run": run_dir.name, "frames": view is not None, "seen_source": paths["seen"].source,
            "source": paths["default"].source,
            **{k: _errors(p, odo.truth) for k, p in paths.items()}}


def world_and_seed(run: str) -> tuple[str, str]:
    """A suite run folder's world and seed (``museum-s2`` -> ``("museum", "2")``); a name
    without ``-sN`` is its own world with no seed."""
    world, _, seed = run.rpartition("-s")
    return (world, seed) if world and seed.isdigit() else (run, "")


def per_world(rows: list[dict], key: str = "default") -> list[tuple[str, int, bool, float, float]]:
    """Per world, its runs' final and mean position errors averaged over its seeds, for
    ``key``'s path against raw: ``(world, runs, beats raw on both, final ratio, mean
    ratio)`` in world order (the issue's "every suite world's final error and mean
    error"). A world whose raw errors average zero has ratio inf."""
    worlds: dict[str, list[dict]] = {}
    for r in rows:
        worlds.setdefault(world_and_seed(r["run"])[0], []).append(r)
    out = []
    for w, rs in sorted(worlds.items()):
        rf, rm = (float(np.mean([r["raw"][i] for r in rs])) for i in (0, 1))
        kf, km = (float(np.mean([r[key][i] for r in rs])) for i in (0, 1))
        out.append((w, len(rs), kf < rf and km < rm, kf / rf if rf > 0 else math.inf,
                    km / rm if rm > 0 else math.inf))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m lowres_nav.mapping.compare",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="+", metavar="DIR", help="a run folder or a folder of them")
    a = ap.parse_args(argv)
    rows = []
    for d in map(Path, a.dirs):
        cands = [d] if (d / "frames.csv").is_file() else sorted(
            p.parent for p in d.glob("**/trajectory.csv"))
        rows += [r for r in map(compare_run, cands) if r is not None]
    if not rows:
        print("no sim run folders with true poses found", file=sys.stderr)
        return 2
    print("| world | seed | raw final / mean (m) | before: odometry-only first axis | before: seen "
          "first axis | default (seen or walls, drift check) | default / raw |")
    print("|---|---|---|---|---|---|---|")
    wins = {"odometry": 0, "seen": 0, "default": 0}
    for r in rows:
        (rf, rm), (of, om), (sf, sm), (df, dm) = (r[k] for k in ("raw", "odometry", "seen",
                                                                "default"))
        for k in wins:
            wins[k] += r[k][0] < rf and r[k][1] < rm
        star = "**" if df < rf and dm < rm else ""
        note = " (no frames)" if not r["frames"] else "" if r["seen_source"] == "seen" else \
            " (not seen)"
        world, seed = world_and_seed(r["run"])
        print(f"| {world} | {seed} | {rf:.2f} / {rm:.2f} | {of:.2f} / {om:.2f} | "
              f"{sf:.2f} / {sm:.2f}{note} | {star}{df:.2f} / {dm:.2f}{star} {r['source']} | "
              f"{df / rf:.2f} / {dm / rm:.2f} |")
    print()
    sources = [r["source"] for r in rows]
    print(f"runs with frames: {sum(r['frames'] for r in rows)} of {len(rows)}; first axis seen "
          f"in {sum(r['seen_source'] == 'seen' for r in rows)} (the others keep the "
          f"odometry's); default path: " + ", ".join(f"{k} {sources.count(k)}" for k in
                                                      ("seen", "walls", "odometry", "raw")))
    for k in ("odometry", "seen", "default"):
        ratios = np.array([(r[k][0] / r["raw"][0], r[k][1] / r["raw"][1]) for r in rows])
        print(f"{k}: beats raw on final and mean error in {wins[k]} of {len(rows)} runs; "
              f"ratio to raw: final median {np.median(ratios[:, 0]):.2f} (worst "
              f"{ratios[:, 0].max():.2f}), mean median {np.median(ratios[:, 1]):.2f} (worst "
              f"{ratios[:, 1].max():.2f})")
    worlds = per_world(rows)
    lost = [f"{w} ({f:.2f} / {m:.2f})" for w, _, ok, f, m in worlds if not ok]
    print(f"per world (errors averaged over its seeds): default beats raw on final and mean "
          f"error in {sum(ok for _, _, ok, _, _ in worlds)} of {len(worlds)} worlds; worst "
          f"ratio to raw: final {max(f for *_, f, _ in worlds):.2f}, mean "
          f"{max(m for *_, m in worlds):.2f}" + (f"; not: {', '.join(lost)}" if lost else ""))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
