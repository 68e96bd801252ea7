"""Make ``labels.csv`` for the real-footage benchmark from the full-resolution frames.

How the labels were made (run this script to reproduce them exactly):

1. In each full-resolution frame of a sequence in ``../shared/data``, the candidate ceiling
   lights are the connected groups (8-connected) of at least ``MIN_AREA`` saturated pixels
   (grey level >= ``SATURATED``) inside the top triangle (above both image diagonals, the
   region the navigator searches).
2. Every frame was then looked at by eye, full size, with the candidates circled
   (``--sheet OUT.png`` draws such a sheet). Candidates that are not ceiling lights were
   excluded by hand: they are listed in ``EXCLUDED`` below with the reason.
   ``himax_car_approach_test15`` is outdoors: its saturated top is sky, so every frame is
   labelled "no light".
3. A frame is labelled ``light = 1`` when at least one candidate remains. Its
   ``light_col_px`` is the mean column, in 32x24 working-image pixels (0 = left edge,
   15.5 = centre), of the 32x24 cells that hold a saturated pixel of a remaining candidate
   inside the top triangle -- what an ideal 32x24 light detector would average.
4. End walls and obstacles are labelled per sequence in ``events.csv`` (by eye, with the
   sequence's own collision labels where it has them).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
SATURATED = 250
MIN_AREA = 5
SEQUENCES = ("himax_corridor_test2", "pulp_gapflow_corridor", "rtabmap_udes_corridor_loop",
             "himax_car_approach_test15")
OUTDOOR = {"himax_car_approach_test15": "outdoors: the saturated top of the frame is sky"}
#: (sequence, frame file, candidate centroid col, row in 32x24 px) -> why it is not a light
EXCLUDED = {
    ("rtabmap_udes_corridor_loop", "frame_0023.jpg", 16.5, 10.8): "window of the EXIT door",
    ("rtabmap_udes_corridor_loop", "frame_0024.jpg", 16.3, 9.6): "window of the EXIT door",
    ("rtabmap_udes_corridor_loop", "frame_0063.jpg", 14.7, 10.8): "window of the EXIT door",
    ("rtabmap_udes_corridor_loop", "frame_0063.jpg", 14.2, 10.6): "window of the EXIT door",
    ("rtabmap_udes_corridor_loop", "frame_0063.jpg", 0.4, 0.0): "wall glare in the corner",
    ("pulp_gapflow_corridor", "frame_001.png", 21.8, 7.2): "glare on the right wall",
    ("pulp_gapflow_corridor", "frame_002.png", 21.1, 7.5): "glare on the right wall",
    ("pulp_gapflow_corridor", "frame_001.png", 13.1, 9.3): "bright window at the corridor's far end",
    ("pulp_gapflow_corridor", "frame_002.png", 12.4, 9.1): "bright window at the corridor's far end",
    ("pulp_gapflow_corridor", "frame_003.png", 13.4, 9.5): "bright window at the corridor's far end",
    ("pulp_gapflow_corridor", "frame_004.png", 13.4, 9.6): "bright window at the corridor's far end",
    ("pulp_gapflow_corridor", "frame_006.png", 14.2, 10.0): "bright window at the corridor's far end",
    ("pulp_gapflow_corridor", "frame_009.png", 15.4, 10.6): "bright window at the corridor's far end",
}


def frame_files(folder: Path) -> list[Path]:
    """The sequence's frames (files named frame*), in order."""
    return sorted(p for p in folder.iterdir() if p.name.startswith("frame"))


def gray(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def triangle(h: int, w: int) -> np.ndarray:
    rows = np.arange(h)[:, None] + 0.5
    cols = np.arange(w)[None, :] + 0.5
    return (rows < cols * h / w) & (rows < (w - cols) * h / w)


def candidates(g: np.ndarray) -> list[tuple[float, float, np.ndarray]]:
    """(col, row) in 32x24 px and the pixel mask of each saturated blob in the top triangle."""
    h, w = g.shape
    tri = triangle(h, w)
    n, lab, stats, cent = cv2.connectedComponentsWithStats(((g >= SATURATED) & tri).astype(np.uint8), 8)
    out = []
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] >= MIN_AREA:
            out.append((cent[k][0] * 32.0 / w, cent[k][1] * 24.0 / h, lab == k))
    return out


def label_frame(seq: str, path: Path) -> tuple[int, float | None, int, str]:
    """(light 0/1, light column px or None, candidates kept, note)."""
    if seq in OUTDOOR:
        return 0, None, 0, OUTDOOR[seq]
    g = gray(path)
    h, w = g.shape
    kept, notes = [], []
    for col, row, mask in candidates(g):
        why = next((r for (s, f, c, rr), r in EXCLUDED.items()
                    if s == seq and f == path.name and abs(c - col) < 0.3 and abs(rr - row) < 0.3),
                   None)
        if why:
            notes.append(f"excluded at col {col:.1f}: {why}")
        else:
            kept.append(mask)
    if not kept:
        return 0, None, 0, "; ".join(notes)
    union = np.logical_or.reduce(kept)
    ys, xs = np.nonzero(union)
    cells = {(int(y * 24 // h), int(x * 32 // w)) for y, x in zip(ys, xs)}
    col = float(np.mean([c for _, c in cells]))
    return 1, col, len(kept), "; ".join(notes)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(HERE.parents[2] / "shared" / "data"))
    ap.add_argument("--out", default=str(HERE / "labels.csv"))
    args = ap.parse_args(argv)
    data = Path(args.data)
    rows = []
    for seq in SEQUENCES:
        for f in frame_files(data / seq):
            light, col, n, note = label_frame(seq, f)
            rows.append((seq, f.name, light, "" if col is None else f"{col:.2f}", n, note))
    with open(args.out, "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(("sequence", "frame", "light", "light_col_px", "fixtures", "note"))
        wr.writerows(rows)
    print(f"{len(rows)} frames labelled -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
