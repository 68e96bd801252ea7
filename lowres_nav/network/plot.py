"""Figure of a network map, optionally with a planned route."""

from __future__ import annotations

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
