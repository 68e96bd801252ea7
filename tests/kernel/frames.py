"""Frames for the kernel tests: Hypothesis strategies for 24x32 views and real sequences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lowres_nav import metrics
from lowres_nav.sources import open_source

from ..conftest import REPO, SHARED_DATA

BUNDLED = ("sim_straight_end", "sim_l_turn")
REAL = ("himax_corridor_test2", "pulp_gapflow_corridor", "rtabmap_udes_corridor_loop")

noise = arrays(np.uint8, (24, 32))


@st.composite
def corridor_views(draw) -> np.ndarray:
    """A 24x32 view with the structures the light test looks at: a shaded background,
    a few small bright spots (lights) in the upper half, sometimes a bright wall column
    or a bright patch low down, and noise."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    rows = np.arange(24)[:, None]
    cols = np.arange(32)[None, :]
    base = draw(st.integers(10, 200))
    img = base + draw(st.floats(-4, 4)) * (rows - 12) + draw(st.floats(-3, 3)) * (cols - 16)
    for _ in range(draw(st.integers(0, 5))):  # lights: 1-3 px spots
        r, c = rng.integers(0, 13), rng.integers(0, 32)
        s = rng.integers(1, 4)
        img[r:r + s, c:c + s] += rng.integers(30, 200)
    if draw(st.booleans()):  # a bright wall strip running down
        c = rng.integers(0, 30)
        img[rng.integers(0, 12):, c:c + rng.integers(1, 6)] += rng.integers(20, 150)
    if draw(st.booleans()):  # a bright box low down
        r, c = rng.integers(12, 22), rng.integers(0, 28)
        img[r:r + 4, c:c + 5] += rng.integers(50, 255)
    img = img + rng.normal(0, draw(st.floats(0, 12)), img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


views = st.one_of(noise, corridor_views())


def sequence_frames(folder: Path, limit: int | None = None) -> list[np.ndarray]:
    """The decodable frames of a folder, as the sources give them (gray or BGR)."""
    out = []
    for _name, frame, _reason in open_source(folder):
        if frame is not None:
            out.append(frame)
        if limit is not None and len(out) >= limit:
            break
    return out


def bundled(name: str) -> Path:
    return REPO / "data" / name


def real_views() -> list[np.ndarray]:
    """Every bundled and (when present) real frame, downsampled by the reference."""
    folders = [bundled(n) for n in BUNDLED] + [SHARED_DATA / n for n in REAL
                                               if (SHARED_DATA / n).is_dir()]
    return [metrics.downsample(f) for d in folders for f in sequence_frames(d)]
