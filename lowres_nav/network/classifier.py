"""Per-route action classifiers on 32x24 frames (after "Deep Visual Teach and Repeat on
Path Networks": odometry labels, one small classifier per route, no frames stored).

Labelling (:func:`label_actions`): for each frame, the heading ``lookahead_m`` metres
further along the odometry path is compared with the heading now; a change above
``+threshold_deg`` is ``left``, below ``-threshold_deg`` ``right``, else ``forward``.
The heading "there" is that of the last frame whose path position is within
``lookahead_m``: a robot that turns in place at a junction has its new heading
there, so a 90 degree turn is labelled ``left`` from 0.5 m before it. (``rule =
"bearing"`` uses the bearing to the point ``lookahead_m`` ahead instead.) Frames
with less than ``lookahead_m`` of path after them are not labelled. A *look* (an
in-place turn out and back, :func:`look_spans`: the follower looks into a side before a
``forward``) is not a turn of the route: its frames keep the label of the pose it began
from (``looks``, the default since version 5; the plain rule labelled them with the
turn back, and the model then said "left" at a junction its teach run had passed after
looking right).

Model (:class:`RouteModel`, a model of *places* along the route): the turn happens at a
place, so the model keeps ``k`` place prototypes in route order. The teach run is cut
into segments of equal progress (odometry path length plus 1 m per radian turned, so an in-place turn gets segments of its own), never across a change of label,
with turn runs given ``turn_weight`` (2) times their share; each prototype is the mean place
code of its segment's frames and carries that segment's action and its progress. The
place code (:func:`place_codes`, 90 values) is the frame pooled to 8x6 (4x4 means) and
the magnitude of its horizontal gradient (on the 16x12 pooling) pooled to 7x6, the 90
together at zero mean and unit variance: the gradients carry the wall edges and the
floor-wall boundary that place a junction. No frame is stored, only the segment means.

Prediction (:meth:`RouteModel.predict`, once a frame, as the follower calls it, with the
wheel odometry): the nearest prototype among those within ``window_m`` (1 m) of the
odometry's progress since the start. The place along the route comes from the odometry,
and the action from the image matched there: from 32x24 frames of a network of look-alike
corridors, images alone do not keep the place (measured: lost by more than 2 m on 26-37 %
of a second traversal's frames; with the odometry window never, median error 0.15 m).
Without odometry, ``predict(img)`` holds the search to a window of prototypes around the
last match (``back`` behind, ``ahead`` ahead, moving at most ``max_rate`` prototypes a
frame) and jumps to the best of the whole route when, over ``relocalise_frames`` frames,
the window's best was on average more than ``relocalise_sigma`` sigma worse (sigma: the
teach frames' median distance to their own prototype). ``predict_many(frames,
prior=False)`` is the current image alone (nearest prototype of the whole route). The
confidence is the share of the weight ``exp(-d^2 / (2 (tau sigma)^2))`` over the searched
prototypes that those with the chosen action hold. :meth:`reset` starts again at the
route's start. :meth:`RouteModel.junction_action` answers what the teach run did *at this
junction*: the first turn among the prototypes from ``behind_m`` before to ``ahead_m``
after the matched one (the per-frame label turns only 0.5 m before the turn, and the
follower asks at the junction's centre, where the match can be a prototype or two early).

The route's end: the model keeps the teach run's odometry path length at its last frame
(``end_m``); :meth:`RouteModel.at_end` says when a traversal's odometry has come that far
(less ``end_margin_m``), and the follower, driving by the model alone, stops there (the
teach run's route ended there: driving on looks for junctions the route never had).

Prediction rule options (stored in the file, version 4; 0 = version 3's rule, the
default): ``turn_lead_m``, a ``forward`` match with odometry answers the first turn among
the prototypes up to that far ahead on the same leg; ``turn_bias``, turn prototypes'
squared distances times ``1 - turn_bias``. Both trade turn precision and accuracy for
turn recall (measured in docs/networks.md); neither is on by default.

Route selection (:func:`route_evidence`, :func:`select_route`, :func:`selection_trace`):
per frame of a traversal from its start, each model's :meth:`RouteModel.route_costs`;
the evidence against a model is the sum (or, with a forgetting factor, the fading sum)
of its costs above the best model's at each frame less a dead band
(``SELECT_DEADBAND``: only clear differences count); the least evidence is chosen, and
the choice is *sure* where the runner-up's evidence is ``SELECT_SURE`` more.

File format (little-endian): magic ``b"LRNROUTE"``, uint16 version (5), uint16 frame
width, height (32, 24), uint16 place-code id (1: the 90-value code above), uint16 ``k``,
float32 lookahead m and threshold deg, uint8 rule (0 heading, 1 bearing: the labelling
rule the model was trained with), uint8 flags (bit 0: looks labelled as where they
began; version 4's pad byte, read as 0), float32 the route's end (odometry path,
m), float32 code scale, sigma, tau, turn lead (m), turn bias; then the prototypes as
4-bit codes (two a byte, low nibble first; value ``(q - 8) * scale``; k x 45 bytes),
uint8 actions (k), uint16 path along the route in cm (k), uint8 heading (k, 256 steps a
turn); then a uint32 CRC-32 of everything before it. With ``k`` = 120 (the default
cap): 5 936 bytes. Version 4 files (the same bytes, looks labelled by the plain rule) load
as such; version 3 files (no turn lead nor bias: 5 928 bytes) load with the
version-3 rule; version 2 files (no rule, no end: 5 922 bytes) are refused with a line
that says to train again.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..mapping.odometry import true_runs

CLASSES = ("left", "forward", "right")
MAGIC = b"LRNROUTE"
VERSION = 5
FRAME_W, FRAME_H = 32, 24
#: version 4: version 3's header and the prediction rule's turn lead (m) and turn bias;
#: version 5: the same, its pad byte holding flags
_HEADER = struct.Struct("<8sHHHHHffBBffffff")
FLAG_LOOKS = 1  # header flag (version 5): the labels kept looks to their start's label
_HEADER_V3 = struct.Struct("<8sHHHHHffBxffff")
RULES = ("heading", "bearing")  # the labelling rule's code in the header
CODE_ID = 1  # the place code: 8x6 means + 7x6 |horizontal gradient|
CODE_DIM = 48 + 42
ROT_M_PER_RAD = 1.0  # progress: one metre per radian turned (an in-place turn advances)
#: route selection: the cost of a frame where the route has no prototype near its path and
#: heading (place-code distances: 1.5-2 on the frame's own route, 2.5-3 on another's);
#: 3, 4 and 6 chose the same routes on the campus second traversals, 4 the most often
SELECT_MISMATCH = 4.0
#: route selection is *sure* once the runner-up's evidence exceeds the chosen route's by
#: this much (place-code distance summed over frames: some 20-40 frames of a clear
#: difference, or 10 frames where the runner-up has no prototype)
SELECT_SURE = 20.0
#: route selection: a frame's cost counts against a route only this far above the best
#: route's at that frame (two routes' models on the same corridor differ by 0.2-0.3 std
#: with a bias up to 0.23; on different corridors by a median 1.3-2.5). 0.5, 0.75, 1.0
#: and 1.25 tried on campus second traversals (seed 1): 1.0 the fewest sure-and-wrong frames
SELECT_DEADBAND = 1.0
#: the prediction rule's defaults for new models (:meth:`RouteModel._match_cost`)
TURN_LEAD_M = 0.0
TURN_BIAS = 0.0
LL_FLOOR = 30.0  # confidence weights: the least log-weight of one prototype


# ---------------------------------------------------------------------------
# labelling
# ---------------------------------------------------------------------------
STILL_M = 0.002  # a frame that moved less than this (m) from the one before stands still


def look_spans(x: np.ndarray, y: np.ndarray, theta: np.ndarray,
               threshold_deg: float = 15.0, still_m: float = STILL_M) -> list[tuple[int, int]]:
    """The *looks* of a run: in-place turns out and back. A look is a stretch of frames
    standing still (each moved less than ``still_m`` m from the one before) in which the
    heading went more than ``threshold_deg`` off the heading the stretch began with and
    ended within ``threshold_deg`` of it (the follower's look into a side before a
    ``forward``, or at a branch it found walled). Returns ``(first, last)`` frame index
    pairs, ``first`` the last frame before the robot stood (the pose the look began from)."""
    x, y, theta = (np.asarray(a, dtype=float) for a in (x, y, theta))
    still = np.hypot(np.diff(x), np.diff(y)) < still_m  # still[i]: frame i+1 did not move
    thr = math.radians(threshold_deg)
    spans = []
    for a, b in true_runs(still):  # frames a (where it stopped) .. b stood at one place
        off = np.abs(np.remainder(theta[a:b + 1] - theta[a] + math.pi, 2 * math.pi) - math.pi)
        if off.max() > thr and off[-1] <= thr:
            spans.append((a, b))
    return spans


def label_actions(x: np.ndarray, y: np.ndarray, theta: np.ndarray, lookahead_m: float = 0.5,
                  threshold_deg: float = 15.0, rule: str = "heading",
                  looks: bool = True) -> list[str]:
    """One label per pose (``left``/``forward``/``right``, or ``""`` near the end).
    ``looks``: the frames of a look (:func:`look_spans`: an in-place turn out and back,
    which the route does not take) keep the label of the pose the look began from;
    without it (the reference's rule as it stands) the frames turned away are labelled
    with the turn back (a look right at a junction the route goes straight through
    made "left" frames there: the teach runs' looks of a one-sided ``forward``)."""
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
    if looks:
        for a, b in look_spans(x, y, theta, threshold_deg):
            out[a:b + 1] = [out[a]] * (b + 1 - a)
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


def place_codes(frames: np.ndarray) -> np.ndarray:
    """(n, 90) place codes: the 8x6 pooled frame and the 7x6 pooled magnitude of the
    horizontal gradient of the 16x12 pooled frame, together at zero mean, unit variance."""
    a = np.asarray(frames, dtype=np.float32)
    if a.ndim == 2:
        a = a[None]
    if a.shape[1:] != (FRAME_H, FRAME_W):
        raise InputError(f"route model: frames must be {FRAME_W}x{FRAME_H} grey, got "
                         f"{a.shape[2]}x{a.shape[1]}")
    n = len(a)
    coarse = _pool(a, 4).reshape(n, -1)
    grad = np.abs(np.diff(_pool(a, 2), axis=2))[:, :, :14]  # (n, 12, 14)
    grad = _pool(grad, 2).reshape(n, -1)  # (n, 42)
    return _normalise(np.concatenate([coarse, grad], axis=1))


# ---------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------
@dataclass
class RouteModel:
    prototypes: np.ndarray  # (k, 90) place codes in route order
    actions: np.ndarray  # (k,) index into CLASSES
    #: (k,) m of odometry path along the route (turns in place add nothing: a run that
    #: turns more or less than the teach run, e.g. at a corner it took for a junction,
    #: keeps its place; the turn's prototypes share the place and the image tells them)
    progress: np.ndarray
    heading: np.ndarray  # (k,) rad, the teach odometry's mean heading over the segment
    sigma: float  # median distance of teach frames to their own prototype
    tau: float = 2.0  # confidence weights: exp(-d^2 / (2 (tau sigma)^2))
    lookahead_m: float = 0.5
    threshold_deg: float = 15.0
    rule: str = "heading"  # the labelling rule (label_actions) the model was trained with
    looks: bool = False  # ... with looks labelled as where they began (version 5)
    #: the route's end: the teach run's odometry path length at its last frame, m
    end_m: float = math.nan
    end_margin_m: float = 0.5  # at_end() this far before it
    #: the along-route search window: prototypes behind / ahead of the last match
    back: int = 3
    ahead: int = 8
    relocalise_frames: int = 30
    relocalise_sigma: float = 0.75
    max_rate: float = 0.25  # prototypes a frame
    #: with odometry: the search window around the odometry's progress, m, and heading
    window_m: float = 1.0
    window_rad: float = math.radians(40.0)
    #: with odometry: a forward match answers the turn of a prototype up to this far
    #: ahead of it on the same leg (heading within ``window_rad``), m (0: version 3)
    turn_lead_m: float = 0.0
    #: with odometry: turn prototypes' squared distances are multiplied by
    #: ``1 - turn_bias`` (0: none, version 3)
    turn_bias: float = 0.0

    def __post_init__(self) -> None:
        self.prototypes = np.asarray(self.prototypes, np.float32)
        self.actions = np.asarray(self.actions, np.int64)
        self.progress = np.asarray(self.progress, np.float64)
        self.heading = np.asarray(self.heading, np.float64)
        if self.rule not in RULES:
            raise InputError(f"route model: label rule must be one of {RULES}, got {self.rule!r}")
        self.reset()

    def reset(self) -> None:
        """Start the temporal prior again at the route's start."""
        self._cur = 0
        self._pos = 0.0
        self._gaps: list[float] = []
        self._odo = 0.0  # progress from the odometry since the start
        self._last_odom: tuple[float, float, float] | None = None
        self._anchored = -1  # the last prototype of the last turn re-anchored to

    def _odometry(self, odom) -> None:
        x, y, th = (float(v) for v in odom)
        if self._last_odom is not None:
            px, py, pth = self._last_odom
            self._odo += math.hypot(x - px, y - py)  # path length: see ``progress``
        self._last_odom = (x, y, th)

    def _track_odometry(self, d2: np.ndarray) -> tuple[int, np.ndarray]:
        """One frame of the search with odometry: the nearest prototype among those
        within ``window_m`` of the odometry's path along the route and ``window_rad`` of
        its heading (an in-place turn: the turn's prototypes by heading); with none that
        near in heading, those near in path."""
        near = np.abs(self.progress - self._odo) <= self.window_m
        if not near.any():
            near[int(np.argmin(np.abs(self.progress - self._odo)))] = True
        th = self._last_odom[2] if self._last_odom is not None else 0.0
        dth = np.abs(np.remainder(self.heading - th + math.pi, 2 * math.pi) - math.pi)
        if (near & (dth <= self.window_rad)).any():
            near &= dth <= self.window_rad
        idx = np.nonzero(near)[0]
        j = int(idx[np.argmin(self._match_cost(d2[idx], idx))])
        self._cur = j
        return j, idx

    def _match_cost(self, d2: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The cost of matching prototypes ``idx`` (squared image distances ``d2``) at
        the odometry's progress: the image distance, turn prototypes' lessened by
        ``turn_bias``."""
        if self.turn_bias:
            return np.where(self.actions[idx] != 1, d2 * (1.0 - self.turn_bias), d2)
        return d2

    def _action(self, j: int, lead: bool) -> int:
        """The action answered for a match on prototype ``j``: its own, or with ``lead``
        (the odometry rule) and a ``forward`` match, the first turn among the prototypes
        up to ``turn_lead_m`` ahead of it on the same leg (the teach run turned there: a
        second traversal's turn is a few tenths of a metre earlier or later)."""
        a = int(self.actions[j])
        if not lead or self.turn_lead_m <= 0 or a != 1:
            return a
        p = self.progress[j]
        dth = np.abs(np.remainder(self.heading - self.heading[j] + math.pi, 2 * math.pi)
                     - math.pi)
        ahead = np.nonzero((self.progress > p) & (self.progress <= p + self.turn_lead_m)
                           & (dth <= self.window_rad) & (self.actions != 1))[0]
        return int(self.actions[ahead[0]]) if len(ahead) else a

    def _distances2(self, frames: np.ndarray) -> np.ndarray:
        c = place_codes(frames)
        return ((c[:, None, :] - self.prototypes[None]) ** 2).sum(-1)

    def _track(self, d2: np.ndarray) -> tuple[int, np.ndarray]:
        """One frame of the along-route search: (match, the window's prototypes). The
        window's best pulls the position along at most ``max_rate`` prototypes a frame
        (several times the teach run's pace), so a few frames that happen to look like
        a later place cannot carry it away."""
        k = len(self.prototypes)
        lo, hi = max(0, self._cur - self.back), min(k, self._cur + self.ahead + 1)
        j = lo + int(np.argmin(d2[lo:hi]))
        g = int(np.argmin(d2))
        self._gaps.append(math.sqrt(d2[j]) - math.sqrt(d2[g]))
        if len(self._gaps) > self.relocalise_frames:
            del self._gaps[0]
        if len(self._gaps) == self.relocalise_frames and \
                sum(self._gaps) / len(self._gaps) > self.relocalise_sigma * self.sigma:
            self._pos, self._gaps = float(g), []  # lost (or started elsewhere)
        else:
            self._pos += max(-self.max_rate, min(self.max_rate, j - self._pos))
        self._cur = int(round(self._pos))
        lo, hi = max(0, self._cur - self.back), min(k, self._cur + self.ahead + 1)
        return self._cur, np.arange(lo, hi)

    def _confidence(self, d2: np.ndarray, a: int, idx: np.ndarray) -> float:
        """The share of the searched prototypes' weight held by those of action ``a``."""
        w = np.exp(np.maximum(-(d2[idx] - d2[idx].min()) /
                              (2.0 * (self.tau * self.sigma) ** 2), -LL_FLOOR))
        return float(w[self.actions[idx] == a].sum() / w.sum())

    def predict(self, img: np.ndarray, odom=None) -> tuple[str, float]:
        """(action, confidence 0-1) for the next 24x32 frame of a traversal (the search
        along the route carries over from the previous call; :meth:`reset` restarts).
        ``odom`` (x, y, theta), when given on every frame, holds the search to the
        odometry's progress along the route."""
        d2 = self._distances2(_check_frame(img)[None])[0]
        if odom is not None:
            self._odometry(odom)
            j, idx = self._track_odometry(d2)
        else:
            j, idx = self._track(d2)
        a = self._action(j, odom is not None)
        return CLASSES[a], self._confidence(d2, a, idx)

    def at_end(self) -> bool:
        """Has the traversal's odometry (as given to :meth:`predict`) come as far along
        the route as the teach run went (less ``end_margin_m``)? False when the end is
        not known."""
        return bool(self._odo >= self.end_m - self.end_margin_m)

    def junction_action(self, behind_m: float = 0.3, ahead_m: float = 1.2) -> str:
        """What the teach run did at the place of the last match: the first ``left`` or
        ``right`` among the prototypes from ``behind_m`` before to ``ahead_m`` after it
        (in progress), else ``forward``."""
        p = self.progress[self._cur]
        near = np.nonzero((self.progress >= p - behind_m) & (self.progress <= p + ahead_m))[0]
        for i in near:
            if CLASSES[int(self.actions[i])] != "forward":
                return CLASSES[int(self.actions[i])]
        return "forward"

    @property
    def odometry_m(self) -> float:
        """The traversal's odometry path length so far (m, as given to :meth:`predict`)."""
        return self._odo

    def anchor_turn(self, action: str, within_m: float = 3.0) -> tuple[float, float] | None:
        """The traversal has just taken turn ``action`` (``left`` / ``right``) at a
        junction or a corner: re-anchor the odometry's place along the route to where
        the teach run took that turn. The taught turn is the run of ``action``
        prototypes, after the last one anchored to, whose place (the progress of its
        last prototype, where the teach run turned in place) is nearest the odometry's
        path now, if within ``within_m``; the path is then set to that place. Why: the place drifts with every metre the traversal
        drives more or less than the teach run (a start 0.3 m aside, a turn taken 1 m
        further on, a dead end and back: 1.3-2.1 m by the route's later turns on
        select7's branch, library-2 seed 1, wards-1 seed 3), and each turn taken is a
        place both runs share. Returns ``(path before, path after)`` in m, or None (no
        such turn: the path is left as it was)."""
        a = CLASSES.index(action)
        best: tuple[float, int] | None = None
        k = self._anchored + 1
        while k < len(self.actions):
            if int(self.actions[k]) != a:
                k += 1
                continue
            last = k
            while last + 1 < len(self.actions) and int(self.actions[last + 1]) == a:
                last += 1
            gap = abs(float(self.progress[last]) - self._odo)
            if gap <= within_m and (best is None or gap < best[0]):
                best = (gap, last)
            k = last + 1
        if best is None:
            return None
        before = self._odo
        self._odo = float(self.progress[best[1]])
        self._anchored = best[1]
        return before, self._odo

    def turn_place(self, ahead_m: float = 1.5) -> tuple[str, float] | None:
        """The teach run's turn at the last match: ``(action, progress)``, the turn
        (``left`` / ``right``) of the matched prototype, or of the first turn prototype
        up to ``ahead_m`` after it, and the odometry path length (m) of the last
        prototype of that turn's run, i.e. where the teach run stood turning in place
        (the label turns ``lookahead_m`` before it). None: no turn there."""
        j = self._cur
        if int(self.actions[j]) == 1:
            after = np.nonzero((np.arange(len(self.actions)) > j) &
                               (self.progress <= self.progress[j] + ahead_m) &
                               (self.actions != 1))[0]
            if not len(after):
                return None
            j = int(after[0])
        a = int(self.actions[j])
        k = j
        while k + 1 < len(self.actions) and int(self.actions[k + 1]) == a:
            k += 1
        return CLASSES[a], float(self.progress[k])

    def states(self, frames: np.ndarray, prior: bool = True,
               odom: np.ndarray | None = None) -> np.ndarray:
        """The matched prototype per frame of a traversal from its start (``prior``
        False: the nearest prototype to each frame alone; ``odom`` (n, 3): the search
        held to the odometry's progress). Leaves the search reset."""
        d2 = self._distances2(frames)
        if not prior:
            return np.argmin(d2, axis=1)
        self.reset()
        if odom is not None:
            out = []
            for row, pose in zip(d2, np.asarray(odom, dtype=float)):
                self._odometry(pose)
                out.append(self._track_odometry(row)[0])
        else:
            out = [self._track(row)[0] for row in d2]
        self.reset()
        return np.array(out, dtype=np.int64)

    def predict_many(self, frames: np.ndarray, prior: bool = True,
                     odom: np.ndarray | None = None) -> list[str]:
        lead = prior and odom is not None
        return [CLASSES[self._action(int(i), lead)] for i in self.states(frames, prior, odom)]

    def frame_distances(self, frames: np.ndarray, odom: np.ndarray | None = None,
                        mismatch: float | None = None) -> np.ndarray:
        """Per frame, the distance of its place code to the nearest prototype (``odom``
        (n, 3) of the traversal from its start: the nearest within ``window_m`` of the
        frame's odometry path along the route and ``window_rad`` of its heading).
        ``mismatch`` None: a frame with no prototype that near in heading takes the
        nearest of those near in path; else such a frame (the traversal is not where
        this route went at that point of its path: turned elsewhere, or beyond the
        route's end) costs ``mismatch``, the choice of :meth:`route_costs`."""
        d2 = self._distances2(frames)
        if odom is None:
            return np.sqrt(d2.min(axis=1))
        o = np.asarray(odom, dtype=float)
        prog = route_progress(o, 0.0)
        near = np.abs(self.progress[None, :] - prog[:, None]) <= self.window_m
        dth = np.abs(np.remainder(self.heading[None, :] - o[:, 2:3] + math.pi, 2 * math.pi)
                     - math.pi)
        both = near & (dth <= self.window_rad)
        has = both.any(axis=1)
        if mismatch is not None:
            d = np.sqrt(np.where(both, d2, np.inf).min(axis=1))
            return np.where(has, d, float(mismatch))
        near[has] = both[has]
        empty = ~near.any(axis=1)  # beyond the route's end: its last prototype
        near[empty, -1] = True
        return np.sqrt(np.where(near, d2, np.inf).min(axis=1))

    def route_costs(self, frames: np.ndarray, odom: np.ndarray) -> np.ndarray:
        """Per frame of a traversal from its start (odometry ``odom`` (n, 3)), how badly
        it fits this route: the distance to the nearest prototype within ``window_m``
        of its path and ``window_rad`` of its heading, or ``SELECT_MISMATCH`` when there
        is none (route selection sums these: :func:`select_route`)."""
        return self.frame_distances(frames, odom, mismatch=SELECT_MISMATCH)

    def place_distance(self, frames: np.ndarray) -> float:
        """Mean distance of the frames' place codes to the nearest prototype (lower:
        the sequence looks more like this route)."""
        return float(self.frame_distances(frames).mean())

    # -- file ------------------------------------------------------------------
    def _scale(self) -> float:
        m = float(np.abs(self.prototypes).max()) if len(self.prototypes) else 1.0
        return max(m, 1e-6) / 7.0

    def to_bytes(self) -> bytes:
        scale = self._scale()
        head = _HEADER.pack(MAGIC, VERSION, FRAME_W, FRAME_H, CODE_ID, len(self.prototypes),
                            self.lookahead_m, self.threshold_deg, RULES.index(self.rule),
                            FLAG_LOOKS if self.looks else 0, self.end_m, scale, self.sigma, self.tau, self.turn_lead_m,
                            self.turn_bias)
        q = (np.clip(np.round(self.prototypes / scale), -8, 7) + 8).astype(np.uint8)
        packed = (q[:, 0::2] | (q[:, 1::2] << 4)).astype("<u1")
        cm = np.clip(np.round(self.progress * 100.0), 0, 65535).astype("<u2")
        hd = (np.round(np.remainder(self.heading, 2 * math.pi) / (2 * math.pi) * 256.0)
              .astype(np.int64) % 256).astype("<u1")
        data = (head + packed.tobytes() + self.actions.astype("<u1").tobytes() + cm.tobytes()
                + hd.tobytes())
        return data + struct.pack("<I", zlib.crc32(data))

    def quantised(self) -> "RouteModel":
        """The model as its file stores it (4-bit codes, cm progress)."""
        return RouteModel.from_bytes(self.to_bytes())

    def save(self, path: str | Path) -> int:
        data = self.to_bytes()
        Path(path).write_bytes(data)
        return len(data)

    @classmethod
    def from_bytes(cls, data: bytes, source: str = "route model") -> "RouteModel":
        if len(data) < _HEADER_V3.size + 4 or data[:8] != MAGIC:
            raise InputError(f"{source}: not a lowres-nav route model")
        if struct.unpack("<I", data[-4:])[0] != zlib.crc32(data[:-4]):
            raise InputError(f"{source}: route model is corrupt (checksum mismatch)")
        ver = struct.unpack_from("<H", data, 8)[0]
        if ver not in (3, 4, VERSION):
            why = " (it does not say its labelling rule nor where its route ends)" \
                if ver == 2 else ""
            raise InputError(f"{source}: route model version {ver}, this lowres-nav reads "
                             f"3 to {VERSION}{why}: train it again with lowres-nav route "
                             "train")
        header = _HEADER if ver >= 4 else _HEADER_V3
        if len(data) < header.size + 4:
            raise InputError(f"{source}: route model is corrupt ({len(data)} bytes)")
        lead = bias = 0.0  # version 3: the image alone within the odometry's window
        flags = 0  # versions 3, 4: looks labelled by the plain rule
        if ver >= 4:
            (_, _, w, h, code, k, look, thr, rule, flags, end, scale, sigma, tau, lead,
             bias) = header.unpack_from(data)
            flags = flags if ver >= 5 else 0
        else:
            _, _, w, h, code, k, look, thr, rule, end, scale, sigma, tau = \
                header.unpack_from(data)
        if (w, h) != (FRAME_W, FRAME_H):
            raise InputError(f"{source}: route model is for {w}x{h} frames; this navigator "
                             f"works on {FRAME_W}x{FRAME_H}")
        if code != CODE_ID:
            raise InputError(f"{source}: route model uses place code {code}, this "
                             f"lowres-nav knows {CODE_ID}")
        half = CODE_DIM // 2
        need = header.size + k * (half + 1 + 2 + 1) + 4
        if k < 1 or len(data) != need:
            raise InputError(f"{source}: route model is corrupt ({len(data)} bytes, "
                             f"expected {need})")
        if not all(math.isfinite(v) for v in (scale, sigma, tau)) or \
                min(scale, sigma, tau) <= 0:
            raise InputError(f"{source}: route model is corrupt (bad scale or sigma)")
        if rule >= len(RULES) or not (look > 0 and 0 < thr < 180) or end < 0 or \
                flags & ~FLAG_LOOKS:
            raise InputError(f"{source}: route model is corrupt (bad labelling rule or end)")
        if not (math.isfinite(lead) and 0 <= lead <= 5 and 0 <= bias < 1):
            raise InputError(f"{source}: route model is corrupt (bad turn lead or turn "
                             "bias)")
        o = header.size
        packed = np.frombuffer(data, "<u1", k * half, o).reshape(k, half)
        q = np.empty((k, CODE_DIM), np.float32)
        q[:, 0::2] = packed & 0x0F
        q[:, 1::2] = packed >> 4
        o += k * half
        acts = np.frombuffer(data, "<u1", k, o)
        cm = np.frombuffer(data, "<u2", k, o + k)
        hd = np.frombuffer(data, "<u1", k, o + 3 * k)
        if acts.max() >= len(CLASSES):
            raise InputError(f"{source}: route model is corrupt (action {int(acts.max())})")
        return cls((q - 8.0) * np.float32(scale), acts.copy(), cm.astype(np.float64) / 100.0,
                   hd.astype(np.float64) * (2 * math.pi / 256.0),
                   float(sigma), float(tau), float(look), float(thr), rule=RULES[rule],
                   looks=bool(flags & FLAG_LOOKS), end_m=float(end), turn_lead_m=float(lead), turn_bias=float(bias))


def route_evidence(costs: np.ndarray, forget: float = 1.0,
                   deadband: float = SELECT_DEADBAND) -> np.ndarray:
    """``costs`` (models, frames) of :meth:`RouteModel.route_costs` -> the evidence
    against each model at every frame: ``a[t] = forget * a[t-1] + e[t]``, where ``e`` is
    a frame's cost above the best model's at that frame, less ``deadband`` (at least 0):
    only a clear difference counts, not the small, often one-sided ones of two routes'
    models on the same corridor (with ``deadband`` 0 the choice is that of the plain
    sum of costs). ``forget`` 1: all frames since the start; below 1 the past fades with
    a time constant of ``1 / (1 - forget)`` frames, a sliding window that needs no
    buffer."""
    c = np.asarray(costs, dtype=float)
    if not 0.0 < forget <= 1.0:
        raise InputError(f"route selection: forgetting factor must be in (0, 1], got {forget}")
    if deadband < 0:
        raise InputError(f"route selection: dead band must be >= 0, got {deadband}")
    if c.shape[0]:
        c = np.maximum(c - c.min(axis=0, keepdims=True) - deadband, 0.0)
    return faded_cumsum(c, forget)


def faded_cumsum(x: np.ndarray, forget: float) -> np.ndarray:
    """(rows, frames) -> ``a[:, t] = forget * a[:, t-1] + x[:, t]`` (``forget`` 1: the
    plain cumulative sum along the frames)."""
    x = np.asarray(x, dtype=float)
    if forget == 1.0:
        return np.cumsum(x, axis=1)
    out = np.empty_like(x)
    acc = np.zeros(x.shape[0])
    for t in range(x.shape[1]):
        acc = forget * acc + x[:, t]
        out[:, t] = acc
    return out


def select_route(costs: np.ndarray, forget: float = 1.0,
                 deadband: float = SELECT_DEADBAND) -> np.ndarray:
    """``costs`` (models, frames) of :meth:`RouteModel.route_costs` -> per frame, the
    index of the model chosen: the least evidence of :func:`route_evidence` (``forget``
    1: from all frames since the traversal's start)."""
    return np.argmin(route_evidence(costs, forget, deadband), axis=0)


@dataclass
class Selection:
    """Route selection along a traversal (:func:`selection_trace`), per frame."""
    chosen: np.ndarray  # (n,) index of the model with the least evidence
    #: (n,) the runner-up's evidence less the chosen one's (place-code distance units;
    #: a frame on its own route costs 1.5-2, on another's 2.5-3, off it SELECT_MISMATCH)
    margin: np.ndarray
    sure: np.ndarray  # (n,) margin >= the sure margin
    #: the frame from which the choice was sure and stayed so (and the same) to the end,
    #: None if it never did
    sure_from: int | None
    evidence: np.ndarray  # (M, n) each model's evidence (:func:`route_evidence`)


def selection_trace(costs: np.ndarray, forget: float = 1.0,
                    sure_margin: float = SELECT_SURE,
                    deadband: float = SELECT_DEADBAND) -> Selection:
    """Per frame of a traversal from its start, the model chosen (:func:`select_route`),
    its margin over the runner-up and whether the choice is *sure*: the margin at least
    ``sure_margin``. Where routes share their start the margins stay small (no image
    tells them apart there): the choice is a guess and is reported as not sure."""
    a = route_evidence(costs, forget, deadband)
    if a.shape[0] < 2:
        n = a.shape[1]
        return Selection(np.zeros(n, np.int64), np.full(n, np.inf), np.ones(n, bool),
                         0 if n else None, a)
    chosen = np.argmin(a, axis=0)
    part = np.partition(a, 1, axis=0)
    margin = part[1] - part[0]
    sure = margin >= sure_margin
    sure_from = None
    if len(chosen) and sure[-1]:
        steady = sure & (chosen == chosen[-1])
        bad = np.nonzero(~steady)[0]
        sure_from = int(bad[-1] + 1) if len(bad) else 0
    return Selection(chosen, margin, sure, sure_from, a)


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


def route_progress(odom: np.ndarray, rot_m_per_rad: float = ROT_M_PER_RAD) -> np.ndarray:
    """Progress along a run: odometry path length plus ``rot_m_per_rad`` per radian
    turned (an in-place turn advances too), starting at 0."""
    o = np.asarray(odom, dtype=float)
    step = np.hypot(np.diff(o[:, 0]), np.diff(o[:, 1]))
    turn = np.abs(np.diff(np.unwrap(o[:, 2])))
    return np.concatenate([[0.0], np.cumsum(step + rot_m_per_rad * turn)])


def train(frames: np.ndarray, labels: list[str], odom: np.ndarray, *,
          prototypes: int = 120, turn_weight: float = 2.0,
          tau: float = 2.0, lookahead_m: float = 0.5,
          threshold_deg: float = 15.0, rule: str = "heading", looks: bool = True,
          turn_lead_m: float = TURN_LEAD_M, turn_bias: float = TURN_BIAS) -> RouteModel:
    """Cut the labelled teach frames into at most ``prototypes`` segments along the
    route and keep each segment's mean place code and action (``""`` labels skipped).
    ``odom`` (n, 3): the poses the labels were made from (the prototypes' path along the
    route and heading, and the progress that cuts the segments, :func:`route_progress`).
    ``lookahead_m``, ``threshold_deg``, ``rule`` and ``looks`` are what the labels were made with
    (stored, so that ``route eval`` labels a sequence the same way); the route's end is
    the odometry path length at the last frame. Returns the model as its file stores it."""
    frames = np.asarray(frames)
    if len(frames) != len(labels):
        raise InputError(f"route train: {len(frames)} frames but {len(labels)} labels")
    keep = np.array([i for i, lab in enumerate(labels) if lab], dtype=np.int64)
    if len(keep) < 10:
        raise InputError(f"route train: only {len(keep)} labelled frames (need at least 10)")
    if prototypes < 2:
        raise InputError("route train: need at least 2 prototypes")
    odom = np.asarray(odom, dtype=float)
    if odom.shape != (len(frames), 3):
        raise InputError(f"route train: {len(frames)} frames but poses of shape {odom.shape}")
    prog = route_progress(odom)
    path = route_progress(odom, 0.0)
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
    protos, acts, where, heads, resid = [], [], [], [], []
    theta = odom[:, 2]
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
            where.append(float(path[members].mean()))
            heads.append(math.atan2(np.sin(theta[members]).mean(), np.cos(theta[members]).mean()))
            resid.extend(np.sqrt(((c - centre) ** 2).sum(axis=1)).tolist())
    sigma = max(float(np.median(resid)), 1e-3)
    model = RouteModel(np.stack(protos), np.array(acts), np.array(where), np.array(heads),
                       sigma, tau, lookahead_m, threshold_deg, rule=rule, looks=looks,
                       end_m=float(path[-1]),
                       turn_lead_m=turn_lead_m, turn_bias=turn_bias)
    return model.quantised()  # predict with what the file holds
