"""Figure of a network map, optionally with a planned route: edges with their lengths and
door landmarks (red squares on the left of the edge's from -> to direction, green crosses on
the right), junction nodes with a short stub in each corridor direction seen there."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any


def draw_network(net: dict[str, Any], out_png: str | Path, route: list[int] | None = None,
                 title: str = "") -> Path:
    try:
        import matplotlib
    except ImportError:
        from ..errors import UsageError

        raise UsageError("drawing the network map needs matplotlib: pip install "
                         "'lowres-nav[plot]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    nodes = {n["id"]: n for n in net["nodes"]}
    fig, ax = plt.subplots(figsize=(8, 6))
    for e in net["edges"]:
        a, b = nodes[e["from"]], nodes[e["to"]]
        ax.plot([a["x"], b["x"]], [a["y"], b["y"]], color="0.5", lw=2, zorder=1)
        ax.text(0.5 * (a["x"] + b["x"]), 0.5 * (a["y"] + b["y"]), f"{e['length_m']:.1f} m",
                fontsize=7, color="0.3")
        span = math.hypot(b["x"] - a["x"], b["y"] - a["y"])
        if span > 0 and e.get("length_m"):
            ux, uy = (b["x"] - a["x"]) / span, (b["y"] - a["y"]) / span
            for lm in e.get("landmarks", []):
                f = min(1.0, max(0.0, lm["at_m"] / e["length_m"]))
                side = 1.0 if lm["side"] == "left" else -1.0
                x = a["x"] + f * (b["x"] - a["x"]) - 0.45 * side * uy
                y = a["y"] + f * (b["y"] - a["y"]) + 0.45 * side * ux
                ax.plot(x, y, "s" if side > 0 else "x", color="tab:red" if side > 0 else
                        "tab:green", ms=4, zorder=2)
    axis = float(net.get("axis_rad", 0.0))
    heading = {"east": 0.0, "north": math.pi / 2, "west": math.pi, "south": -math.pi / 2}
    for n in net["nodes"]:
        if n["kind"] != "junction":
            continue
        for d in n.get("directions", []):
            a = axis + heading[d]
            ax.plot([n["x"], n["x"] + 1.2 * math.cos(a)], [n["y"], n["y"] + 1.2 * math.sin(a)],
                    color="tab:blue", lw=4, alpha=0.5, zorder=2)
    if route:
        xs = [nodes[k]["x"] for k in route]
        ys = [nodes[k]["y"] for k in route]
        ax.plot(xs, ys, color="tab:red", lw=3, alpha=0.6, zorder=2, label="planned route")
    style = {"junction": ("o", "tab:blue"), "corner": ("s", "tab:green"),
             "end": ("v", "k"), "node": ("^", "0.4")}
    for n in net["nodes"]:
        m, c = style.get(n["kind"], ("o", "k"))
        ax.plot(n["x"], n["y"], m, color=c, ms=9, zorder=3)
        ax.text(n["x"] + 0.4, n["y"] + 0.4, n.get("name", str(n["id"])), fontsize=9, zorder=4)
    for kind, (m, c) in style.items():
        ax.plot([], [], m, color=c, label=kind)
    ax.plot([], [], "s", color="tab:red", ms=4, label="door, left")
    ax.plot([], [], "x", color="tab:green", ms=4, label="door, right")
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3)
    ax.set_xlabel("x [m] (corrected odometry)")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
    return Path(out_png)
