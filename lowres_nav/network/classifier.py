"""Per-route action classifiers on 32x24 frames (after "Deep Visual Teach and Repeat on
Path Networks": odometry labels, one small classifier per route, no frames stored).

Labelling (:func:`label_actions`): for each frame, the heading ``lookahead_m`` metres
further along the odometry path is compared with the heading now; a change above
``+threshold_deg`` is ``left``, below ``-threshold_deg`` ``right``, else ``forward``.
The heading "there" is that of the last frame whose path position is within
``lookahead_m``: a robot that turns in place at a junction has its new heading
there, so a 90 degree turn is labelled ``left`` from 0.5 m before it. (``rule =
"bearing"`` uses the bearing to the point ``lookahead_m`` ahead instead.) Frames
with less than ``lookahead_m`` of path after them are not labelled.

Model (:class:`RouteModel`): each frame is pooled to 16x12 (2x2 means), normalised to
zero mean and unit variance, and a softmax-linear classifier (3 x 192 weights + 3
biases, class-balanced, L2-regularised, full-batch gradient descent in numpy) predicts
``left`` / ``forward`` / ``right``. For route selection the model also keeps
``prototypes`` k-means centres of the 8x6-pooled normalised frames. Everything is
stored as float16: about 1.9 KB per route with 8 prototypes.

File format (little-endian): magic ``b"LRNROUTE"``, uint16 version (1), uint16 frame
width, height (32, 24), uint16 pool, uint16 number of prototypes, float32 lookahead
m and threshold deg (what it was labelled with), then float16 weights (3 x 192),
biases (3), prototypes (k x 48); then a uint32 CRC-32 of everything before it.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

CLASSES = ("left", "forward", "right")
MAGIC = b"LRNROUTE"
VERSION = 1
FRAME_W, FRAME_H = 32, 24
_HEADER = struct.Struct("<8sHHHHHff")


# ---------------------------------------------------------------------------
# labelling
# ---------------------------------------------------------------------------
def label_actions(x: np.ndarray, y: np.ndarray, theta: np.ndarray, lookahead_m: float = 0.5,
                  threshold_deg: float = 15.0, rule: str = "heading") -> list[str]:
    """One label per pose (``left``/``forward``/``right``, or ``""`` near the end)."""
    if lookahead_m <= 0 or not 0 < threshold_deg < 180:
        raise InputError("labels need lookahead_m > 0 and 0 < threshold_deg < 180")
    if rule not in ("heading", "bearing"):
        raise InputError(f"label rule must be heading or bearing, got {rule!r}")
    x, y, theta = (np.asarray(a, dtype=float) for a in (x, y, theta))
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    thr = math.radians(threshold_deg)
    out = []
    n = len(s)
    for i in range(n):
        if s[-1] - s[i] < lookahead_m - 1e-9:
            out.append("")
            continue
        j = int(np.searchsorted(s, s[i] + lookahead_m + 1e-9, side="right")) - 1
        if rule == "heading":
            d = math.remainder(theta[j] - theta[i], 2 * math.pi)
        else:
            k = min(n - 1, int(np.searchsorted(s, s[i] + lookahead_m - 1e-9)))
            d = math.remainder(math.atan2(y[k] - y[i], x[k] - x[i]) - theta[i], 2 * math.pi)
        out.append("left" if d > thr else ("right" if d < -thr else "forward"))
    return out


# ---------------------------------------------------------------------------
# features
# ---------------------------------------------------------------------------
def _check_frame(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    if a.shape != (FRAME_H, FRAME_W):
        raise InputError(f"route model: frames must be {FRAME_W}x{FRAME_H} grey, got "
                         f"{'x'.join(str(v) for v in a.shape[::-1])}")
    return a.astype(np.float32)


def _pool(a: np.ndarray, k: int) -> np.ndarray:
    h, w = a.shape[-2:]
    return a.reshape(*a.shape[:-2], h // k, k, w // k, k).mean(axis=(-3, -1))


def _normalise(f: np.ndarray) -> np.ndarray:
    f = f - f.mean(axis=-1, keepdims=True)
    return f / (f.std(axis=-1, keepdims=True) + 1e-3)


def features(frames: np.ndarray, pool: int = 2) -> np.ndarray:
    """(n, 24, 32) frames -> (n, 192) normalised 16x12 pooled features."""
    a = np.asarray(frames, dtype=np.float32)
    if a.ndim == 2:
        a = a[None]
    if a.shape[1:] != (FRAME_H, FRAME_W):
        raise InputError(f"route model: frames must be {FRAME_W}x{FRAME_H} grey, got "
                         f"{a.shape[2]}x{a.shape[1]}")
    return _normalise(_pool(a, pool).reshape(len(a), -1))


def place_codes(frames: np.ndarray) -> np.ndarray:
    """(n, 48) normalised 8x6 pooled frames (for route selection)."""
    a = np.asarray(frames, dtype=np.float32)
    if a.ndim == 2:
        a = a[None]
    return _normalise(_pool(a, 4).reshape(len(a), -1))


# ---------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------
@dataclass
class RouteModel:
    weights: np.ndarray  # (3, d)
    bias: np.ndarray  # (3,)
    prototypes: np.ndarray  # (k, 48)
    pool: int = 2
    lookahead_m: float = 0.5
    threshold_deg: float = 15.0

    def probabilities(self, frames: np.ndarray) -> np.ndarray:
        z = features(frames, self.pool) @ self.weights.T.astype(np.float32) + self.bias
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, img: np.ndarray) -> tuple[str, float]:
        """(action, confidence 0-1) for one 24x32 frame."""
        p = self.probabilities(_check_frame(img)[None])[0]
        k = int(np.argmax(p))
        return CLASSES[k], float(p[k])

    def predict_many(self, frames: np.ndarray) -> list[str]:
        return [CLASSES[k] for k in np.argmax(self.probabilities(frames), axis=1)]

    def place_distance(self, frames: np.ndarray) -> float:
        """Mean distance of the frames' place codes to the nearest prototype (lower:
        the sequence looks more like this route)."""
        c = place_codes(frames)
        d = ((c[:, None, :] - self.prototypes[None].astype(np.float32)) ** 2).sum(-1)
        return float(np.sqrt(d.min(axis=1)).mean())

    # -- file ------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        head = _HEADER.pack(MAGIC, VERSION, FRAME_W, FRAME_H, self.pool, len(self.prototypes),
                            self.lookahead_m, self.threshold_deg)
        body = b"".join(np.asarray(a, dtype="<f2").tobytes()
                        for a in (self.weights, self.bias, self.prototypes))
        data = head + body
        return data + struct.pack("<I", zlib.crc32(data))

    def save(self, path: str | Path) -> int:
        data = self.to_bytes()
        Path(path).write_bytes(data)
        return len(data)

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "route model") -> "RouteModel":
        if len(data) < _HEADER.size + 4 or data[:8] != MAGIC:
            raise InputError(f"{source}: not a lowres-nav route model")
        if struct.unpack("<I", data[-4:])[0] != zlib.crc32(data[:-4]):
            raise InputError(f"{source}: route model is corrupt (checksum mismatch)")
        _, ver, w, h, pool, k, look, thr = _HEADER.unpack_from(data)
        if ver != VERSION:
            raise InputError(f"{source}: route model version {ver}, this lowres-nav reads "
                             f"{VERSION}")
        if (w, h) != (FRAME_W, FRAME_H) or pool != 2:
            raise InputError(f"{source}: route model is for {w}x{h} frames (pool {pool}); "
                             f"this navigator works on {FRAME_W}x{FRAME_H}")
        d = (FRAME_W // pool) * (FRAME_H // pool)
        need = _HEADER.size + 2 * (3 * d + 3 + 48 * k) + 4
        if len(data) != need:
            raise InputError(f"{source}: route model is corrupt ({len(data)} bytes, "
                             f"expected {need})")
        body = np.frombuffer(data[_HEADER.size:-4], dtype="<f2").astype(np.float32)
        wts, b, protos = body[:3 * d], body[3 * d:3 * d + 3], body[3 * d + 3:]
        if not np.all(np.isfinite(body)):
            raise InputError(f"{source}: route model is corrupt (non-finite weights)")
        return cls(wts.reshape(3, d), b, protos.reshape(k, 48), pool, float(look), float(thr))


def load_model(path: str | Path) -> RouteModel:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read route model {p}: {exc.strerror}") from None
    return RouteModel.from_bytes(data, str(p))


def train(frames: np.ndarray, labels: list[str], *, prototypes: int = 8, l2: float = 1e-3,
          iterations: int = 400, lr: float = 0.5, seed: int = 0,
          lookahead_m: float = 0.5, threshold_deg: float = 15.0) -> RouteModel:
    """Fit the softmax-linear classifier on labelled frames (``""`` labels skipped)."""
    keep = [i for i, lab in enumerate(labels) if lab]
    if len(keep) < 10:
        raise InputError(f"route train: only {len(keep)} labelled frames (need at least 10)")
    frames = np.asarray(frames)[keep]
    y = np.array([CLASSES.index(labels[i]) for i in keep])
    x = features(frames)
    n, d = x.shape
    onehot = np.eye(3, dtype=np.float32)[y]
    counts = np.bincount(y, minlength=3).astype(np.float32)
    cw = np.where(counts > 0, n / (3.0 * np.maximum(counts, 1.0)), 0.0)  # balanced
    sw = cw[y][:, None]
    w = np.zeros((3, d), np.float32)
    b = np.log(np.maximum(counts, 1.0) / n).astype(np.float32) * 0.0
    for _ in range(iterations):
        z = x @ w.T + b
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=1, keepdims=True)
        g = (p - onehot) * sw / n
        w -= lr * (g.T @ x + l2 * w)
        b -= lr * g.sum(axis=0)
    rng = np.random.default_rng(seed)
    codes = place_codes(frames if len(frames) else np.zeros((1, FRAME_H, FRAME_W)))
    k = min(prototypes, len(codes))
    centres = codes[rng.choice(len(codes), k, replace=False)]
    for _ in range(20):
        a = np.argmin(((codes[:, None] - centres[None]) ** 2).sum(-1), axis=1)
        for c in range(k):
            if np.any(a == c):
                centres[c] = codes[a == c].mean(axis=0)
    return RouteModel(w, b, centres.astype(np.float32), 2, lookahead_m, threshold_deg)
