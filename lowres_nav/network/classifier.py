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

Model (:class:`RouteModel`, a model of *places* along the route): the turn happens at a
place, so the model keeps ``k`` place prototypes in route order. The teach run is cut
into segments of equal progress (odometry path length plus ``rot_m_per_rad`` per radian
turned, so an in-place turn gets segments of its own), never across a change of label,
with turn runs given ``turn_weight`` times their share; each prototype is the mean place
code (the frame pooled to 8x6, zero mean, unit variance) of its segment's frames, and
carries that segment's action and how many teach frames it spanned. No frame is stored,
only the segment means. :meth:`RouteModel.predict` (what the follower calls, once a frame)
reads the current image alone: the action of the nearest prototype, with as confidence
the share of the weight ``exp(-d^2 / (2 (tau sigma)^2))`` (``sigma``: the teach frames'
median distance to their own prototype) that prototypes of that action hold.
``predict_many(frames, prior=True)`` adds a temporal prior along the route instead (a
left-to-right hidden Markov filter over the prototypes: stay, or move on by one or two
at the rate the teach run moved on); measured, it is *less* reliable (a run of frames
that resembles a later place pulls it there and it cannot come back; see
docs/networks.md), so it is not what the follower uses.

File format (little-endian): magic ``b"LRNROUTE"``, uint16 version (2), uint16 frame
width, height (32, 24), uint16 pool of the place code (4), uint16 ``k``, float32
lookahead m and threshold deg (what it was labelled with), float32 code scale, sigma,
tau; then int8 prototypes (k x 48, times the scale), uint8 actions (k), uint16 teach
frames per prototype (k); then a uint32 CRC-32 of everything before it. With ``k`` =
120 (the default cap): 6 162 bytes.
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
VERSION = 2
FRAME_W, FRAME_H = 32, 24
_HEADER = struct.Struct("<8sHHHHHfffff")
CODE_POOL = 4
LL_FLOOR = 10.0  # the least log-likelihood of one frame at one prototype
PRUNE = 1e-3  # belief below this fraction of the peak is dropped
CODE_DIM = (FRAME_W // CODE_POOL) * (FRAME_H // CODE_POOL)  # 48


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
    prototypes: np.ndarray  # (k, 48) place codes in route order
    actions: np.ndarray  # (k,) index into CLASSES
    dwell: np.ndarray  # (k,) teach frames per prototype
    sigma: float  # median distance of teach frames to their own prototype
    tau: float = 4.0  # emission temperature (x sigma)
    lookahead_m: float = 0.5
    threshold_deg: float = 15.0

    def __post_init__(self) -> None:
        self.prototypes = np.asarray(self.prototypes, np.float32)
        self.actions = np.asarray(self.actions, np.int64)
        self.dwell = np.asarray(self.dwell, np.int64)
        k = len(self.prototypes)
        # per frame: move on by one prototype with probability 1/dwell (0.85 of it) or two
        self._advance = np.clip(1.0 / np.maximum(self.dwell, 1), 0.005, 0.9)
        self._start = np.zeros(k)
        self._start[:min(3, k)] = 1.0 / min(3, k)  # a start a little off the teach start
        self.reset()

    def reset(self) -> None:
        """Start the temporal prior again at the route's start."""
        self._belief = self._start.copy()

    def _distances2(self, frames: np.ndarray) -> np.ndarray:
        c = place_codes(frames)
        return ((c[:, None, :] - self.prototypes[None]) ** 2).sum(-1)

    def _filter(self, d2: np.ndarray) -> np.ndarray:
        """One step of the left-to-right filter; returns the new belief."""
        b, a = self._belief, self._advance
        nb = b * (1.0 - a)
        nb[1:] += 0.85 * b[:-1] * a[:-1]
        nb[2:] += 0.15 * b[:-2] * a[:-2]
        nb[-1] += 0.85 * b[-1] * a[-1] + 0.15 * (b[-2:] * a[-2:]).sum()  # the end holds
        # robust emission: a frame unlike every nearby prototype (a person, a glare)
        # weighs at most exp(-LL_FLOOR), so one bad frame cannot throw the belief away
        ll = np.maximum(-(d2 - d2.min()) / (2.0 * (self.tau * self.sigma) ** 2), -LL_FLOOR)
        nb = nb * np.exp(ll)
        total = nb.sum()
        if not total > 0.0 or not math.isfinite(total):  # lost: restart from the evidence
            nb = np.exp(ll)
            total = nb.sum()
        nb = nb / total
        # forget dust: mass far below the peak would otherwise let a run of frames that
        # happen to resemble a distant place pull the belief there (frames are correlated)
        nb[nb < PRUNE * nb.max()] = 0.0
        self._belief = nb / nb.sum()
        return self._belief

    def _action(self, belief: np.ndarray) -> tuple[int, float]:
        k = int(self.actions[int(np.argmax(belief))])
        return k, float(belief[self.actions == k].sum())

    def predict(self, img: np.ndarray) -> tuple[str, float]:
        """(action, confidence 0-1) for one 24x32 frame, from that frame alone: the
        nearest prototype's action; the confidence is the share of the weight
        ``exp(-d^2 / (2 (tau sigma)^2))`` over all prototypes that has that action."""
        d2 = self._distances2(_check_frame(img)[None])[0]
        w = np.exp(np.maximum(-(d2 - d2.min()) / (2.0 * (self.tau * self.sigma) ** 2),
                              -LL_FLOOR))
        k = int(self.actions[int(np.argmin(d2))])
        return CLASSES[k], float(w[self.actions == k].sum() / w.sum())

    def states(self, frames: np.ndarray, prior: bool = False) -> np.ndarray:
        """Most probable prototype per frame of a traversal from its start (``prior``
        False: the nearest prototype to each frame alone)."""
        d2 = self._distances2(frames)
        if not prior:
            return np.argmin(d2, axis=1)
        self.reset()
        out = np.array([int(np.argmax(self._filter(row))) for row in d2], dtype=np.int64)
        self.reset()
        return out

    def predict_many(self, frames: np.ndarray, prior: bool = False) -> list[str]:
        return [CLASSES[int(self.actions[i])] for i in self.states(frames, prior)]

    def frame_distances(self, frames: np.ndarray) -> np.ndarray:
        """Per frame, the distance of its place code to the nearest prototype."""
        return np.sqrt(self._distances2(frames).min(axis=1))

    def place_distance(self, frames: np.ndarray) -> float:
        """Mean distance of the frames' place codes to the nearest prototype (lower:
        the sequence looks more like this route)."""
        return float(self.frame_distances(frames).mean())

    # -- file ------------------------------------------------------------------
    def _scale(self) -> float:
        m = float(np.abs(self.prototypes).max()) if len(self.prototypes) else 1.0
        return max(m, 1e-6) / 127.0

    def to_bytes(self) -> bytes:
        scale = self._scale()
        head = _HEADER.pack(MAGIC, VERSION, FRAME_W, FRAME_H, CODE_POOL, len(self.prototypes),
                            self.lookahead_m, self.threshold_deg, scale, self.sigma, self.tau)
        q = np.clip(np.round(self.prototypes / scale), -127, 127).astype("<i1")
        body = (q.tobytes() + self.actions.astype("<u1").tobytes()
                + np.clip(self.dwell, 0, 65535).astype("<u2").tobytes())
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
        ver = struct.unpack_from("<H", data, 8)[0]
        if ver != VERSION:
            raise InputError(f"{source}: route model version {ver}, this lowres-nav reads "
                             f"{VERSION} (train it again with lowres-nav route train)")
        _, _, w, h, pool, k, look, thr, scale, sigma, tau = _HEADER.unpack_from(data)
        if (w, h) != (FRAME_W, FRAME_H) or pool != CODE_POOL:
            raise InputError(f"{source}: route model is for {w}x{h} frames (pool {pool}); "
                             f"this navigator works on {FRAME_W}x{FRAME_H}")
        need = _HEADER.size + k * (CODE_DIM + 1 + 2) + 4
        if k < 1 or len(data) != need:
            raise InputError(f"{source}: route model is corrupt ({len(data)} bytes, "
                             f"expected {need})")
        if not all(math.isfinite(v) for v in (scale, sigma, tau)) or \
                min(scale, sigma, tau) <= 0:
            raise InputError(f"{source}: route model is corrupt (bad scale or sigma)")
        o = _HEADER.size
        q = np.frombuffer(data, "<i1", k * CODE_DIM, o).reshape(k, CODE_DIM)
        o += k * CODE_DIM
        acts = np.frombuffer(data, "<u1", k, o)
        dwell = np.frombuffer(data, "<u2", k, o + k)
        if acts.max() >= len(CLASSES):
            raise InputError(f"{source}: route model is corrupt (action {int(acts.max())})")
        return cls(q.astype(np.float32) * np.float32(scale), acts.copy(), dwell.copy(),
                   float(sigma), float(tau), float(look), float(thr))


def load_model(path: str | Path) -> RouteModel:
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read route model {p}: {exc.strerror}") from None
    return RouteModel.from_bytes(data, str(p))


def action_scores(pred: list[str], labels: list[str]) -> dict:
    """Accuracy over the labelled frames, per-class recall, balanced accuracy (mean recall
    over the classes present), turn recall (left and right frames) and the accuracy of
    always answering ``forward`` on the same frames."""
    pairs = [(p, lab) for p, lab in zip(pred, labels) if lab]
    if not pairs:
        nan = float("nan")
        return {"accuracy": nan, "balanced": nan, "turn_recall": nan, "always_forward": nan,
                "frames": 0, "turn_frames": 0, "recall": {}}
    recall = {}
    for c in CLASSES:
        hits = [p == lab for p, lab in pairs if lab == c]
        if hits:
            recall[c] = sum(hits) / len(hits)
    turns = [p == lab for p, lab in pairs if lab != "forward"]
    return {"accuracy": sum(p == lab for p, lab in pairs) / len(pairs),
            "balanced": sum(recall.values()) / len(recall),
            "turn_recall": sum(turns) / len(turns) if turns else float("nan"),
            "always_forward": sum(lab == "forward" for _, lab in pairs) / len(pairs),
            "frames": len(pairs), "turn_frames": len(turns), "recall": recall}


def route_progress(odom: np.ndarray, rot_m_per_rad: float = 1.0) -> np.ndarray:
    """Progress along a run: odometry path length plus ``rot_m_per_rad`` per radian
    turned (an in-place turn advances too), starting at 0."""
    o = np.asarray(odom, dtype=float)
    step = np.hypot(np.diff(o[:, 0]), np.diff(o[:, 1]))
    turn = np.abs(np.diff(np.unwrap(o[:, 2])))
    return np.concatenate([[0.0], np.cumsum(step + rot_m_per_rad * turn)])


def train(frames: np.ndarray, labels: list[str], odom: np.ndarray | None = None, *,
          prototypes: int = 120, rot_m_per_rad: float = 1.0, turn_weight: float = 2.0,
          tau: float = 4.0, lookahead_m: float = 0.5,
          threshold_deg: float = 15.0) -> RouteModel:
    """Cut the labelled teach frames into at most ``prototypes`` segments along the
    route and keep each segment's mean place code and action (``""`` labels skipped).
    ``odom`` (n, 3) gives the progress (:func:`route_progress`); without it every
    frame is one unit of progress."""
    frames = np.asarray(frames)
    if len(frames) != len(labels):
        raise InputError(f"route train: {len(frames)} frames but {len(labels)} labels")
    keep = np.array([i for i, lab in enumerate(labels) if lab], dtype=np.int64)
    if len(keep) < 10:
        raise InputError(f"route train: only {len(keep)} labelled frames (need at least 10)")
    if prototypes < 2:
        raise InputError("route train: need at least 2 prototypes")
    prog = (route_progress(odom, rot_m_per_rad) if odom is not None
            else np.arange(len(frames), dtype=float))
    runs: list[tuple[str, np.ndarray]] = []  # runs of one label, in route order
    start = 0
    for j in range(1, len(keep) + 1):
        if j == len(keep) or labels[keep[j]] != labels[keep[start]]:
            runs.append((labels[keep[start]], keep[start:j]))
            start = j
    weight = np.array([(turn_weight if lab != "forward" else 1.0) *
                       max(prog[ix[-1]] - prog[ix[0]], 1e-6) for lab, ix in runs])
    share = weight / weight.sum()
    # at least one segment per run; the rest by share (largest remainders), within the cap
    if len(runs) > prototypes:
        raise InputError(f"route train: {len(runs)} label runs, more than {prototypes} "
                         "prototypes")
    extra = prototypes - len(runs)
    want = share * extra
    n_seg = 1 + np.floor(want).astype(int)
    left = extra - int(np.floor(want).sum())
    n_seg[np.argsort(-(want - np.floor(want)))[:left]] += 1
    codes = place_codes(frames[keep])
    pos = {int(i): r for r, i in enumerate(keep)}
    protos, acts, dwell, resid = [], [], [], []
    for (lab, ix), n in zip(runs, n_seg):
        n = int(min(n, len(ix)))
        edges = np.linspace(prog[ix[0]], prog[ix[-1]], n + 1)
        part = np.clip(np.searchsorted(edges, prog[ix], side="right") - 1, 0, n - 1)
        for seg in range(n):
            members = ix[part == seg]
            if len(members) == 0:
                continue
            c = codes[[pos[int(i)] for i in members]]
            centre = c.mean(axis=0)
            protos.append(centre)
            acts.append(CLASSES.index(lab))
            dwell.append(len(members))
            resid.extend(np.sqrt(((c - centre) ** 2).sum(axis=1)).tolist())
    sigma = max(float(np.median(resid)), 1e-3)
    return RouteModel(np.stack(protos), np.array(acts), np.array(dwell), sigma, tau,
                      lookahead_m, threshold_deg)
