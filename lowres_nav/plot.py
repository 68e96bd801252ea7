"""Plots of a run. Matplotlib is optional (``pip install 'lowres-nav[plot]'``);
the contact sheet needs only OpenCV."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from .errors import UsageError
from .metrics import top_triangle_mask
from .navigator import MODES

INSTALL_HINT = "plotting needs matplotlib: pip install 'lowres-nav[plot]'"


def require_matplotlib():
    """Import matplotlib with a headless backend, or raise UsageError with the hint."""
    try:
        import matplotlib
    except ModuleNotFoundError:
        raise UsageError(INSTALL_HINT) from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt


def plot_run(frames_csv: Path, out_png: Path) -> Path:
    """Entropy, Jeffrey divergence, raw and filtered TTC, light column and mode vs time."""
    from .runlog import read_frames_csv

    plt = require_matplotlib()
    c = read_frames_csv(frames_csv)
    t = c["t"]
    fig, ax = plt.subplots(5, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(t, c["entropy"], lw=1)
    ax[0].set_ylabel("entropy [bits]")
    ax[1].plot(t, c["jeffrey"], lw=1, color="tab:purple")
    ax[1].set_ylabel("Jeffrey to home [nats]")
    ttc = np.where(np.isfinite(c["ttc"]), c["ttc"], np.nan)
    ttcm = np.where(np.isfinite(c["ttc_median"]), c["ttc_median"], np.nan)
    ax[2].plot(t, ttc, ".", ms=2, color="0.6", label="raw")
    ax[2].plot(t, ttcm, lw=1.2, color="tab:red", label="median of 15")
    ax[2].set_ylim(-100, 300)
    ax[2].axhline(0, color="k", lw=0.5)
    ax[2].set_ylabel("TTC [frames]")
    ax[2].legend(loc="upper right", fontsize=8)
    ax[3].plot(t, c["light_col"], ".", ms=2)
    ax[3].axhline(15.5, color="k", lw=0.5, ls="--")
    ax[3].set_ylim(0, 31)
    ax[3].set_ylabel("light column [px]")
    codes = np.array([MODES.index(m) if m in MODES else -1 for m in c["mode"]])
    ax[4].step(t, codes, where="post")
    ax[4].set_yticks(range(len(MODES)), MODES, fontsize=8)
    ax[4].set_ylabel("mode")
    ends = t[c["end_of_corridor"] > 0]
    for a in ax:
        for te in ends:
            a.axvline(te, color="tab:red", lw=0.8, alpha=0.6)
    ax[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
    return out_png


_MODE_COLOURS = {"centering": (0, 200, 0), "homing": (255, 160, 0), "turning": (255, 0, 255),
                 "end_of_corridor": (0, 0, 255), "wall_stop": (0, 0, 160)}


def contact_sheet(samples, out_png: Path, scale: int = 4, per_row: int = 8) -> Path:
    """Grid of 32x24 frames (upscaled) with the light column (yellow line), the
    top triangle outline, frame index and mode drawn on each."""
    if not samples:
        raise ValueError("no frames for the contact sheet")
    h, w = samples[0][0].shape
    cell_h, cell_w = h * scale + 14, w * scale
    rows = math.ceil(len(samples) / per_row)
    sheet = np.full((rows * cell_h, per_row * cell_w, 3), 40, np.uint8)
    edge = top_triangle_mask(h, w)
    for k, (img, rec) in enumerate(samples):
        r, col = divmod(k, per_row)
        big = cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
        big = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)
        tri = cv2.resize(edge.astype(np.uint8) * 255, (w * scale, h * scale),
                         interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(tri, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(big, contours, -1, (90, 90, 90), 1)
        if rec.light_col is not None:
            x = int(round((rec.light_col + 0.5) * scale))
            cv2.line(big, (x, 0), (x, h * scale // 2), (0, 255, 255), 1)
        y0, x0 = r * cell_h, col * cell_w
        sheet[y0:y0 + h * scale, x0:x0 + w * scale] = big
        colour = _MODE_COLOURS.get(rec.mode, (255, 255, 255))
        label = f"{rec.index} {rec.mode[:6]}"
        cv2.putText(sheet, label, (x0 + 2, y0 + h * scale + 11), cv2.FONT_HERSHEY_PLAIN, 0.8,
                    colour, 1, cv2.LINE_AA)
    cv2.imwrite(str(out_png), sheet)
    return out_png
