"""Real-footage benchmark: the navigator's percepts on every real sequence in ../shared/data.

    python benchmarks/real_corridors.py [--config FILE] [--data DIR] [--json FILE] [--fps 30]

Per sequence, against the hand labels in ``benchmarks/real_corridors/`` (how they were made:
``make_labels.py``'s docstring; the frames themselves are never copied here):

* **lights**: recall (frames with a labelled ceiling light in the top triangle on which the
  navigator found lights), false frames (lights found where none is labelled), and the light
  column's error against the label (median and share within 2 px) on frames where both say
  "light";
* **stops**: the frame of the first stop (``end_of_corridor`` or ``wall_stop``) against the
  labelled obstacle or end (``events.csv``): right from ``EARLY_FRAMES`` before the first frame
  labelled "collision" to ``LATE_FRAMES`` after it; for open corridors, right when none is
  declared;
* **single views** (sparse keyframes, ``rtabmap_udes_corridor_loop``): each frame through a
  fresh navigator, whose first-frame check says whether it looks down a corridor; close-ups of
  an end wall should be called walls, corridor views should not.

The Himax/PULP frames carry no timestamps; they are replayed at ``--fps`` (default 30, as
their source suggests). Exit code 0; 2 when the data folder is missing.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from lowres_nav import Navigator, NavigatorConfig, load_config  # noqa: E402
from lowres_nav.sources import open_source  # noqa: E402

LABELS = HERE / "real_corridors" / "labels.csv"
EVENTS = HERE / "real_corridors" / "events.csv"
STOP_MODES = ("end_of_corridor", "wall_stop")
#: a first stop from EARLY frames before the first frame labelled "collision" to LATE frames after
#: it is right (the labels mark "close": an earlier stop is a careful one, a later one a crash)
EARLY_FRAMES, LATE_FRAMES = 10, 3


def read_labels() -> dict[str, dict[str, tuple[int, float | None]]]:
    out: dict[str, dict[str, tuple[int, float | None]]] = {}
    with open(LABELS, newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            col = float(r["light_col_px"]) if r["light_col_px"] else None
            out.setdefault(r["sequence"], {})[r["frame"]] = (int(r["light"]), col)
    return out


def read_events() -> dict[str, dict[str, str]]:
    with open(EVENTS, newline="", encoding="utf-8") as fh:
        return {r["sequence"]: r for r in csv.DictReader(fh)}


def run_sequence(folder: Path, config: NavigatorConfig, fps: float) -> list[tuple[str, object]]:
    """(frame name, FrameRecord) for every decodable frame, in order, one navigator."""
    nav = Navigator(config)
    out = []
    i = 0
    for name, frame, _reason in open_source(folder).frames():
        if frame is None:
            continue
        out.append((name, nav.step(frame, i / fps)))
        i += 1
    return out


def light_scores(records, labels, min_pixels: int) -> dict:
    tp = fn = fp = negatives = 0
    errors = []
    for name, rec in records:
        if name not in labels:
            continue
        light, col = labels[name]
        found = rec.light_col is not None and rec.light_pixels >= min_pixels  # "lights visible"
        if light:
            if found:
                tp += 1
                errors.append(abs(rec.light_col - col))
            else:
                fn += 1
        else:
            negatives += 1
            fp += int(found)
    errors.sort()
    return {
        "labelled_light_frames": tp + fn,
        "found": tp,
        "recall": round(tp / (tp + fn), 3) if tp + fn else None,
        "no_light_frames": negatives,
        "false_frames": fp,
        "col_error_median_px": round(errors[len(errors) // 2], 2) if errors else None,
        "col_within_2px": round(sum(e <= 2.0 for e in errors) / len(errors), 3) if errors else None,
    }


def stop_scores(records, event: dict) -> dict:
    names = [n for n, _ in records]
    stops = [(i, n, r.mode, r.event) for i, (n, r) in enumerate(records)
             if r.mode in STOP_MODES and (i == 0 or records[i - 1][1].mode not in STOP_MODES)]
    first = stops[0] if stops else None
    out = {"kind": event["kind"], "stops": len(stops),
           "first_stop": None if first is None else f"{first[1]} ({first[3] or first[2]})"}
    if event["kind"] == "obstacle":
        lo = names.index(event["first_frame"]) - EARLY_FRAMES
        hi = min(names.index(event["first_frame"]) + LATE_FRAMES, len(names) - 1)
        out["expected"] = f"{names[max(lo, 0)]} .. {names[hi]}"
        out["right"] = first is not None and lo <= first[0] <= hi
        if first is not None:
            out["frames_before_labelled"] = names.index(event["first_frame"]) - first[0]
    elif event["kind"] == "open":
        out["expected"] = "no stop"
        out["right"] = first is None
    return out


def single_view_scores(folder: Path, config: NavigatorConfig, event: dict) -> dict:
    """Each frame alone through a fresh navigator: is it called 'not a corridor'?"""
    walls = set(event["first_frame"].split())
    ambiguous = {f"frame_{k:04d}.jpg" for k in (5, 17, 18, 23, 24, 39, 44, 45, 56, 57, 58, 63,
                                                64)} - walls
    called_wall, missed, false = [], [], []
    corridor_views = 0
    for name, frame, _reason in open_source(folder).frames():
        if frame is None:
            continue
        rec = Navigator(config).step(frame, 0.0)
        is_wall = rec.mode == "wall_stop"
        if name in walls:
            (called_wall if is_wall else missed).append(name)
        elif name not in ambiguous:
            corridor_views += 1
            if is_wall:
                false.append(name)
    return {"wall_views": len(walls), "called_wall": len(called_wall), "missed": missed,
            "corridor_views": corridor_views, "corridor_called_wall": false}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Real-footage benchmark of the navigator's percepts.")
    ap.add_argument("--config", help="navigator config (TOML); default: the defaults")
    ap.add_argument("--data", default=str(HERE.parents[1] / "shared" / "data"),
                    help="folder holding the real sequences (default ../shared/data)")
    ap.add_argument("--fps", type=float, default=30.0, help="replay rate of untimed frames")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    data = Path(args.data)
    if not data.is_dir():
        print(f"real_corridors: no data folder {data}", file=sys.stderr)
        return 2
    config = load_config(args.config) if args.config else NavigatorConfig()
    labels, events = read_labels(), read_events()
    results = {}
    for seq in labels:
        folder = data / seq
        if not folder.is_dir():
            print(f"real_corridors: skipping {seq}: not in {data}", file=sys.stderr)
            continue
        records = run_sequence(folder, config, args.fps)
        res = {"frames": len(records),
               "lights": light_scores(records, labels[seq], config.light_min_pixels)}
        ev = events.get(seq)
        if ev is not None and ev["kind"] in ("obstacle", "open"):
            res["stops"] = stop_scores(records, ev)
        elif ev is not None and ev["kind"] == "wall_views":
            res["single_views"] = single_view_scores(folder, config, ev)
        results[seq] = res
    print(format_table(results))
    if args.json:
        Path(args.json).write_text(json.dumps({"config": args.config, "results": results},
                                              indent=1) + "\n", encoding="utf-8")
    return 0


def format_table(results: dict) -> str:
    head = ("sequence", "frames", "light frames found", "false light frames",
            "column error median (px)", "within 2 px", "stops / views")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for seq, r in results.items():
        li = r["lights"]
        found = (f"{li['found']}/{li['labelled_light_frames']}" if li["labelled_light_frames"]
                 else "-")
        false = f"{li['false_frames']}/{li['no_light_frames']}" if li["no_light_frames"] else "-"
        med = "-" if li["col_error_median_px"] is None else f"{li['col_error_median_px']:.2f}"
        w2 = "-" if li["col_within_2px"] is None else f"{100 * li['col_within_2px']:.0f} %"
        if "stops" in r:
            s = r["stops"]
            stop = (f"first stop {s['first_stop'] or 'none'}; expected {s['expected']}: "
                    f"{'right' if s['right'] else 'WRONG'}")
        elif "single_views" in r:
            v = r["single_views"]
            stop = (f"wall close-ups called walls {v['called_wall']}/{v['wall_views']}; "
                    f"corridor views called walls {len(v['corridor_called_wall'])}/"
                    f"{v['corridor_views']}")
        else:
            stop = "-"
        lines.append(f"| {seq} | {r['frames']} | {found} | {false} | {med} | {w2} | {stop} |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
