"""A contact sheet of an event recording: ON/OFF windows beside the navigator's 32x24 frames.

Each tile is one window of the stream, evenly spaced over the recording: left the
events at the sensor's resolution (ON red, OFF blue, see
:func:`~lowres_nav.events.frames.colour_frame`), right the frame the navigator steps
on, enlarged. Drawn with OpenCV only (no matplotlib needed).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .frames import colour_frame


def event_sheet(stream, out_png: str | Path, tiles: int = 12, columns: int = 3,
                tile_height: int = 180) -> Path:
    """Write the sheet of an :class:`~lowres_nav.sources.events.EventStream` to ``out_png``."""
    ev = stream.file.events
    size = stream.file.sensor_size
    spec = stream.spec.check()
    n = stream.frame_count()
    picks = set(np.linspace(0, n - 1, min(tiles, n)).round().astype(int).tolist())
    t0, win = int(ev.t[0]), spec.window_us
    cells = []
    ends = stream.frame_ends()
    for k, (_, nav, _) in enumerate(stream.frames()):
        if k not in picks:
            continue
        t_end = int(ends[k])
        window = ev.between(t_end - win, t_end)
        left = colour_frame(window, size)
        scale = tile_height / left.shape[0]
        left = cv2.resize(left, (max(1, int(round(left.shape[1] * scale))), tile_height),
                          interpolation=cv2.INTER_NEAREST)
        small = cv2.resize(nav, (32, 24), interpolation=cv2.INTER_AREA) if nav.shape != (24, 32) \
            else nav
        right = cv2.cvtColor(cv2.resize(small, (tile_height * 4 // 3, tile_height),
                                        interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)
        tile = np.concatenate([left, np.full((tile_height, 4, 3), 255, np.uint8), right], axis=1)
        label = f"{(t_end - win - t0) / 1e6:.3f}-{(t_end - t0) / 1e6:.3f} s  {len(window)} ev"
        cv2.putText(tile, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                    cv2.LINE_AA)
        cells.append(tile)
    w = max(c.shape[1] for c in cells)
    cells = [np.pad(c, ((0, 0), (0, w - c.shape[1]), (0, 0)), constant_values=255) for c in cells]
    while len(cells) % columns:
        cells.append(np.full_like(cells[0], 255))
    rows = []
    for r in range(0, len(cells), columns):
        parts = []
        for c in cells[r:r + columns]:
            parts += [c, np.full((c.shape[0], 6, 3), 255, np.uint8)]
        rows += [np.concatenate(parts[:-1], axis=1), np.full((6, parts[0].shape[1] * columns
                                                              + 6 * (columns - 1), 3), 255,
                                                             np.uint8)]
    sheet = np.concatenate(rows[:-1], axis=0)
    header = np.full((26, sheet.shape[1], 3), 255, np.uint8)
    cv2.putText(header, f"{stream.path.name}: {len(ev)} events, {size[0]}x{size[1]}, "
                f"{spec.representation}/{spec.binning}, {1000 * spec.window_s:g} ms windows",
                (4, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    out_png = Path(out_png)
    cv2.imwrite(str(out_png), np.concatenate([header, sheet], axis=0))
    return out_png


def main(argv=None) -> int:
    """``python -m lowres_nav.events.sheet RECORDING OUT.png [--tiles N] [--columns N]
    [--tile-height PX]``: the sheet of any recording ``replay`` reads (the same as
    ``replay --plot``'s ``event_sheet.png``, with its size chosen)."""
    import argparse
    import sys

    from ..errors import InputError

    ap = argparse.ArgumentParser(prog="python -m lowres_nav.events.sheet",
                                 description="contact sheet of an event recording")
    ap.add_argument("recording", help="an event file or a folder holding one")
    ap.add_argument("out", help="PNG to write")
    ap.add_argument("--tiles", type=int, default=12)
    ap.add_argument("--columns", type=int, default=3)
    ap.add_argument("--tile-height", type=int, default=180)
    ap.add_argument("--palette", type=int, metavar="N",
                    help="store the PNG with an N-colour palette (small files for docs; "
                         "needs Pillow, which matplotlib brings)")
    args = ap.parse_args(argv)
    from ..sources import open_source

    try:
        if args.tiles < 1 or args.columns < 1 or args.tile_height < 24:
            raise InputError("--tiles and --columns must be >= 1, --tile-height >= 24")
        source = open_source(Path(args.recording))
        if source.kind != "events":
            raise InputError(f"{args.recording}: not an event recording")
        out = event_sheet(source.events, args.out, tiles=args.tiles, columns=args.columns,
                          tile_height=args.tile_height)
        if args.palette:
            try:
                from PIL import Image
            except ImportError:
                raise InputError("--palette needs Pillow (pip install 'lowres-nav[plot]')")
            img = Image.open(out).convert("RGB").quantize(colors=max(2, min(256, args.palette)))
            img.save(out, optimize=True)
    except InputError as exc:
        print(f"lowres-nav: error: {exc}", file=sys.stderr)
        return 2
    print(f"event sheet -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
