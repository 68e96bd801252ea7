"""A learned floor-wall boundary for the side-opening percept, trained on the simulator's geometry.

:func:`lowres_nav.network.percepts.floor_rows` finds the floor-wall boundary of each outer
column as the strongest drop of log grey down the column. On a light floor under pale walls
the drop at the foot of the wall is small, a skirting, a door or a pool of light makes a
stronger one elsewhere, and the boundary read is off by rows: an opening to the side does not
rise above its baseline and the junction is not counted (the route bench's most common
failure). Driven with the boundary taken from the true geometry instead (the same aggregation
over the columns), 8 of 12 lost runs on the tuned worlds completed (thirteenth session's
losses, docs/networks.md), so the boundary, not the rules on it, lost most of them; with
this module's boundary 9 of the 12 did.

This module learns that boundary. Per outer column (the ``strip`` columns next to each image
edge; the right side is mirrored, so one model serves both) a small two-layer perceptron reads
the log grey of that column and its two neighbours in the lower rows, each column's median
taken off (so the exposure does not matter), and gives a distribution over the number of floor
rows at the bottom of the column: ``0`` (the wall reaches the bottom row: the robot is close to
it) .. ``MAX_ROWS`` (floor up to the search's top or beyond). Trained on frames rendered along
random drives through the simulator's worlds that the route bench does not hold out, the
surfaces' grey levels and textures drawn at random per drive (light floors under pale walls
included), labelled from the ray cast of each column (which rows see the floor before the
wall). :func:`learned_floor_rows` then aggregates as :func:`floor_rows` does: the side's value
is the mean rows over its columns that see both floor and wall, NaN with fewer than
``min_columns`` of them or when one has ``door_rows`` or more.

The model file (``floor_model.npz`` beside this module, a few KB) is made by
``python -m lowres_nav.network.floor_model train`` (about 10 minutes on one core) and
checked by ``python -m lowres_nav.network.floor_model eval``. Pure numpy at run time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..corridor_offset import LOG_OFFSET

__all__ = ["FloorModel", "MAX_ROWS", "column_features", "default_model", "learned_floor_rows"]

#: the top working-image row read per column (rows ROW0..23 of the 24x32 image)
ROW0 = 8
#: classes 0..MAX_ROWS floor rows (MAX_ROWS: the floor reaches the search's top row, 12)
MAX_ROWS = 12
#: the columns next to each image edge the model was trained for
STRIP = 5
DEFAULT_PATH = Path(__file__).with_name("floor_model.npz")
#: the simulator's ``webcam`` geometry the shipped model was trained through
TRAINED_CAMERA = (64.0, 12.0, 0.40)
_WEIGHTS = ("mean", "scale", "w1", "b1", "w2", "b2")


def _column_index(strip: int, width: int = 32) -> np.ndarray:
    """(2 * strip, 3): per outer column (left ones from the edge, then the right ones from
    the edge, mirrored) the image columns read: its outer neighbour, itself, its inner one."""
    idx = []
    for k in range(strip):
        idx.append((max(k - 1, 0), k, k + 1))
    for k in range(strip):
        c = width - 1 - k
        idx.append((min(c + 1, width - 1), c, c - 1))
    return np.array(idx, dtype=np.int64)


_LAYOUT: dict[int, tuple] = {}


def _layout(strip: int) -> tuple:
    """The image columns read, where each outer column's three sit among them, and the
    place one-hots (cached per strip)."""
    got = _LAYOUT.get(strip)
    if got is None:
        idx = _column_index(strip)
        cols = np.unique(idx)
        got = _LAYOUT[strip] = (cols, np.searchsorted(cols, idx),
                                np.tile(np.eye(strip, dtype=np.float32), (2, 1)))
    return got


def column_features(img: np.ndarray, strip: int = STRIP) -> np.ndarray:
    """(2 * strip, F) features of the outer columns of a 24x32 grey image: the left columns
    from the edge inwards, then the right ones from the edge inwards (mirrored), each the
    log grey of rows ``ROW0``..23 of its outer neighbour, itself and its inner neighbour
    (each column minus its median over those rows) and a one-hot of its place from the
    edge (F = 3 * (24 - ROW0) + strip)."""
    a = np.asarray(img)
    if a.ndim != 2 or a.shape != (24, 32):
        raise ValueError(f"column_features needs a 24x32 image, got {a.shape}")
    cols, where, places = _layout(strip)
    lg = np.log(a[ROW0:, cols].astype(np.float32) + np.float32(LOG_OFFSET))
    srt = np.sort(lg, axis=0)
    m = srt.shape[0] // 2
    med = srt[m] if srt.shape[0] % 2 else 0.5 * (srt[m - 1] + srt[m])
    lg -= med
    n = 2 * strip
    return np.concatenate([lg[:, where].transpose(1, 2, 0).reshape(n, -1), places], axis=1)


@dataclass
class FloorModel:
    """A two-layer perceptron: features -> tanh hidden -> softmax over 0..MAX_ROWS rows."""

    mean: np.ndarray  # (F,) feature standardisation
    scale: np.ndarray  # (F,)
    w1: np.ndarray  # (F, H)
    b1: np.ndarray  # (H,)
    w2: np.ndarray  # (H, C)
    b2: np.ndarray  # (C,)
    #: the pinhole camera it was trained through: horizontal field of view (deg), pitch up
    #: (deg), height of the optical centre above the floor (m)
    camera: tuple[float, float, float] = TRAINED_CAMERA

    def fits(self, camera) -> bool:
        """Whether a camera (a :class:`lowres_nav.sim.camera.CameraSpec`) has the geometry
        this model was trained for: a pinhole within 1 deg of its field of view and pitch
        and 2 cm of its height (the rows of floor depend on all three)."""
        hfov, tilt, height = self.camera
        return (getattr(camera, "lens", "pinhole") == "pinhole"
                and abs(camera.hfov_deg - hfov) <= 1.0 and abs(camera.tilt_deg - tilt) <= 1.0
                and abs(camera.height_m - height) <= 0.02)

    def logits(self, feats: np.ndarray) -> np.ndarray:
        """(n, MAX_ROWS + 1) unnormalised log-probabilities of each row of ``feats``."""
        h = np.tanh(((feats - self.mean) / self.scale) @ self.w1 + self.b1)
        return h @ self.w2 + self.b2

    def probabilities(self, feats: np.ndarray) -> np.ndarray:
        """(n, MAX_ROWS + 1): each row of ``feats``'s distribution over floor rows."""
        z = self.logits(feats)
        p = np.exp(z - z.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    def column_rows(self, img: np.ndarray, strip: int = STRIP) -> np.ndarray:
        """(2 * strip,) most likely floor rows of the outer columns (left, then right, each
        from its edge inwards)."""
        return np.argmax(self.logits(column_features(img, strip)), axis=1)

    @property
    def nbytes(self) -> int:
        """Bytes of the weights as stored (float16)."""
        return int(sum(getattr(self, k).astype(np.float16).nbytes for k in _WEIGHTS))

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, camera=np.asarray(self.camera, dtype=np.float64),
                            **{k: getattr(self, k).astype(np.float16) for k in _WEIGHTS})

    @classmethod
    def load(cls, path: str | Path) -> FloorModel:
        """A model file written by :meth:`save`; :class:`~lowres_nav.errors.InputError`
        (one line) for a missing, corrupt or mismatched file."""
        from ..errors import InputError

        try:
            with np.load(path) as z:
                arrays = {k: z[k].astype(np.float32) for k in _WEIGHTS}
                camera = tuple(float(v) for v in z["camera"])
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"{path}: not a floor model ({exc})") from None
        nf = arrays["w1"].shape[0] if arrays["w1"].ndim == 2 else -1
        if (nf != 3 * (24 - ROW0) + STRIP or arrays["w2"].ndim != 2
                or arrays["w2"].shape[1] != MAX_ROWS + 1 or len(camera) != 3):
            raise InputError(f"{path}: a floor model for another input or output size")
        return cls(**arrays, camera=camera)


@lru_cache(maxsize=1)
def default_model() -> FloorModel:
    """The model shipped beside this module."""
    return FloorModel.load(DEFAULT_PATH)


def aggregate(col_rows: np.ndarray, strip: int = STRIP, door_rows: int = 7,
              min_columns: int = 3, bare: bool = False) -> tuple[float, float]:
    """(left, right) from per-column floor rows as :func:`floor_rows` aggregates them:
    the mean over the columns that see both floor and wall (1..MAX_ROWS-1 rows), NaN with
    fewer than ``min_columns`` such columns or one of ``door_rows`` rows or more. With
    ``bare`` a column whose wall reaches the bottom row (0 rows) counts too, as 0."""
    out = []
    for side in (col_rows[:strip], col_rows[strip:2 * strip]):
        seen = side[((side >= 0) if bare else (side >= 1)) & (side < MAX_ROWS)]
        if seen.size < min_columns or (seen >= door_rows).any():
            out.append(math.nan)
        else:
            out.append(float(seen.mean()))
    return out[0], out[1]


def learned_floor_rows(img: np.ndarray, model: FloorModel | None = None, strip: int = STRIP,
                       door_rows: int = 7, min_columns: int = 3,
                       bare: bool = False) -> tuple[float, float]:
    """(left, right): rows of floor at the bottom of the outer ``strip`` columns, by the
    learned boundary (``model``, default :func:`default_model`); NaN as in :func:`aggregate`."""
    if strip != STRIP:
        raise ValueError(f"the floor model was trained for a strip of {STRIP} columns, not {strip}")
    m = model if model is not None else default_model()
    return aggregate(m.column_rows(img, strip), strip, door_rows, min_columns, bare)


# -- truth and training ----------------------------------------------------------------

def true_column_rows(renderer, x: float, y: float, theta: float,
                     strip: int = STRIP) -> np.ndarray:
    """(2 * strip,) floor rows of the outer columns of the 24x32 working image at a pose, from
    the world's geometry (the ray cast of each column): left columns, then right from its
    edge, in :func:`column_features`'s order."""
    from ..vanishing import camera_geometry

    cam = renderer.camera
    W, H = 32, 24
    f, cx, _, horizon = camera_geometry(W, H, cam.hfov_deg, cam.tilt_deg)
    cols = np.r_[np.arange(strip), W - 1 - np.arange(strip)]
    dist = renderer.wall_distances(x, y, theta, (cx - cols) / f)  # along the optical axis, m
    slope = (horizon - np.arange(H)) / f  # per row: the ray's rise per metre ahead
    floor = slope[None, :] * dist[:, None] < -cam.height_m  # (cols, rows): the ray meets floor
    # rows of floor at the bottom of the column, up to the search's top (row 12)
    bottom = floor[:, ::-1][:, :MAX_ROWS]
    return np.where(bottom.all(axis=1), MAX_ROWS, bottom.argmin(axis=1)).astype(np.int64)


#: worlds the training drives through: the tuning and the suite worlds, none of the
#: route bench's untuned ones (school, library, depot, terminal, lab, court)
TRAIN_WORLDS = ("campus", "wards", "clinic", "annex", "museum", "hotel", "archive", "rise-wide",
                "count13-xhall", "crossings", "straight", "t-junction", "l-turn", "loop", "office",
                "dim", "mixed-lights", "side-lights", "unequal-rows", "offset-row", "distractor",
                "glass-door", "textureless")


def _random_surfaces(world, rng: np.random.Generator):
    """The world with its floor and walls' grey levels and texture drawn at random."""
    from ..sim.world import Surface

    floor = float(rng.uniform(35.0, 190.0))
    ratio = float(rng.choice([rng.uniform(1.05, 1.35), rng.uniform(1.3, 2.6)]))
    wall = min(floor * ratio, 245.0)
    fs, ws = world.floor_surface, world.wall_surface
    return replace(world, texture_seed=int(rng.integers(1, 10_000)),
                   floor_surface=Surface(fs.style if fs.style != "dark" else "textured", floor,
                                         float(rng.uniform(5.0, 45.0))),
                   wall_surface=Surface(ws.style if ws.style != "dark" else "textured", wall,
                                        float(rng.uniform(5.0, 45.0))))


def drive_samples(world_name: str, seed: int, step_m: float = 0.06,
                  keep_original: bool = False):
    """Frames along a drive down every corridor of a world (both ways), the robot wandering
    off the centre-line and off the axis: (features (n*10, F), true rows (n*10,), the
    hand-made boundary's rows (n*10,))"""
    from .. import metrics
    from ..sim.render import Renderer
    from ..sim.world import load_world

    rng = np.random.default_rng(seed)
    world = load_world(world_name, camera="webcam")
    if not keep_original:
        world = _random_surfaces(world, rng)
    r = Renderer(world, camera="webcam", seed=seed)
    feats, labels, hand = [], [], []
    for seg in world.segments:
        for way in (1, -1):
            a, b = (seg.start, seg.end) if way > 0 else (seg.end, seg.start)
            d = (b - a) / np.linalg.norm(b - a)
            n = np.array([-d[1], d[0]])
            axis = math.atan2(d[1], d[0])
            half = max(0.5 * seg.width - 0.4, 0.05)
            lat, head = float(rng.uniform(-half, half)), 0.0
            length = float(np.linalg.norm(b - a))
            for s_m in np.arange(0.3, length - 0.3, step_m):
                lat = float(np.clip(lat + rng.normal(0, 0.03), -half, half))
                head = float(np.clip(0.9 * head + rng.normal(0, 0.04), -0.45, 0.45))
                p = a + d * s_m + n * lat
                if not world.inside(float(p[0]), float(p[1])):
                    continue
                img = metrics.downsample(r.render(float(p[0]), float(p[1]), axis + head, v=0.35))
                feats.append(column_features(img))
                labels.append(true_column_rows(r, float(p[0]), float(p[1]), axis + head))
                hand.append(strongest_drop_rows(img))
    if not feats:
        return np.zeros((0, 0), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(feats), np.concatenate(labels), np.concatenate(hand)


def fit(feats: np.ndarray, labels: np.ndarray, hidden: int = 32, epochs: int = 40,
        batch: int = 512, lr: float = 3e-3, seed: int = 0, progress=None) -> FloorModel:
    """Train the perceptron (cross-entropy, Adam) on features and true floor rows."""
    rng = np.random.default_rng(seed)
    mean = feats.mean(axis=0)
    scale = feats.std(axis=0) + 1e-3
    z = ((feats - mean) / scale).astype(np.float32)
    n, nf = z.shape
    nc = MAX_ROWS + 1
    params = [rng.normal(0, 1 / math.sqrt(nf), (nf, hidden)).astype(np.float32),
              np.zeros(hidden, np.float32),
              rng.normal(0, 1 / math.sqrt(hidden), (hidden, nc)).astype(np.float32),
              np.zeros(nc, np.float32)]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    t = 0
    for ep in range(epochs):
        order = rng.permutation(n)
        rate = lr * (0.5 * (1 + math.cos(math.pi * ep / epochs)))
        for i in range(0, n, batch):
            idx = order[i:i + batch]
            x, y = z[idx], labels[idx]
            h = np.tanh(x @ params[0] + params[1])
            logits = h @ params[2] + params[3]
            logits -= logits.max(axis=1, keepdims=True)
            p = np.exp(logits)
            p /= p.sum(axis=1, keepdims=True)
            g = p  # d(loss)/d(logits): softmax minus the one-hot label, per sample
            g[np.arange(idx.size), y] -= 1.0
            g /= idx.size
            gh = (g @ params[2].T) * (1 - h * h)
            grads = [x.T @ gh + 1e-4 * params[0], gh.sum(0),  # weight decay on the weights
                     h.T @ g + 1e-4 * params[2], g.sum(0)]
            t += 1
            for k in range(4):
                m[k] = 0.9 * m[k] + 0.1 * grads[k]
                v[k] = 0.999 * v[k] + 0.001 * grads[k] ** 2
                mh = m[k] / (1 - 0.9 ** t)
                vh = v[k] / (1 - 0.999 ** t)
                params[k] -= rate * mh / (np.sqrt(vh) + 1e-8)
        if progress:
            progress(ep)
    return FloorModel(mean.astype(np.float32), scale.astype(np.float32), *params,
                      camera=TRAINED_CAMERA)


def strongest_drop_rows(img: np.ndarray) -> np.ndarray:
    """The hand-made boundary's per-column rows (:func:`~lowres_nav.network.percepts.floor_rows`'
    strongest drop in the lower half, 0 where the drop is under 0.2) for the same columns
    in :func:`column_features`'s order, for comparison."""
    from .percepts import _boundary_rows

    a = np.log(np.asarray(img, dtype=np.float32) + np.float32(LOG_OFFSET))
    rows, ok, _ = _boundary_rows(a[a.shape[0] // 2:], 0.2)
    rows = np.where(ok, rows, 0.0).astype(np.int64)
    return np.r_[rows[:STRIP], rows[::-1][:STRIP]]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("train", "eval"))
    ap.add_argument("--out", default=str(DEFAULT_PATH))
    ap.add_argument("--drives", type=int, default=4, help="random-surface drives per world")
    ap.add_argument("--worlds", default=",".join(TRAIN_WORLDS))
    ap.add_argument("--model", default=str(DEFAULT_PATH))
    args = ap.parse_args(argv)
    worlds = [w for w in args.worlds.split(",") if w]
    t0 = time.time()
    feats, labels, hands = [], [], []
    for wi, name in enumerate(worlds):
        for k in range(args.drives):
            seed = 1000 * wi + k + (500 if args.what == "eval" else 0)
            f, y, h = drive_samples(name, seed, keep_original=(k == 0))
            feats.append(f)
            labels.append(y)
            hands.append(h)
        print(f"{name}: {sum(len(y) for y in labels)} columns, {time.time() - t0:.0f} s",
              file=sys.stderr, flush=True)
    x, y, hand = np.concatenate(feats), np.concatenate(labels), np.concatenate(hands)
    if args.what == "train":
        model = fit(x, y, progress=lambda ep: print(f"epoch {ep}", file=sys.stderr, flush=True))
        model.save(args.out)
        pred = np.argmax(model.probabilities(x), axis=1)
        print(f"wrote {args.out}: {model.nbytes} B (float16), training accuracy "
              f"{(pred == y).mean():.3f}, within one row {(abs(pred - y) <= 1).mean():.3f}")
    else:
        model = FloorModel.load(args.model)
        pred = np.argmax(model.probabilities(x), axis=1)
        print(f"{args.model} on {len(worlds)} worlds x {args.drives} drives ({y.size} columns): "
              f"exact {(pred == y).mean():.3f}, within one row {(abs(pred - y) <= 1).mean():.3f}; "
              f"the strongest drop: exact {(hand == y).mean():.3f}, within one row "
              f"{(abs(hand - y) <= 1).mean():.3f}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
