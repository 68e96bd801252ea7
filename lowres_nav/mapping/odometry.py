"""Heading-corrected odometry, and reading the odometry of any run folder.

The wheel odometry gives, per frame ``i``, a pose ``(x_i, y_i, theta_i)``
(m, m, rad) at the frame time ``t_i`` (s). The corrected path starts at the
first odometry pose and, for every frame interval ``i -> i+1``:

* heading: if the navigator's mode on frame ``i`` is ``centering`` or
  ``homing``, the heading changes by the commanded rotation
  ``theta_r = omega_i * t_module`` with ``omega_i`` the yaw rate (rad/s)
  commanded on frame ``i`` and ``t_module = t_{i+1} - t_i`` the time that
  command controlled the base (the frame interval); in every other mode
  (``turning``, and standing still in ``end_of_corridor`` / ``wall_stop``)
  the wheel odometry's own heading change ``theta_{i+1} - theta_i`` is
  trusted;
* position: the odometry distance of the interval, ``|p_{i+1} - p_i|``
  (negative when the odometry moved backwards), is laid along the corrected
  heading at the middle of the interval.

The correction assumes the commands in ``frames.csv`` are the ones that drove
the base (true for ``sim``, for the live loop, and for a replay of a sequence
that the same navigator drove).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

CORRECTED_MODES = ("centering", "homing")
ODOMETRY_FILES = ("trajectory.csv", "odometry.csv")
# what the wheel odometry's heading error and the robot's misalignment to a corridor's axis
# can explain (:func:`drift_explains`): the misalignment is the centring's weave (+-4 deg in
# the simulator), over the run's first DRIFT_START_M a start angled off the axis (near-wall:
# 8 +- 2 deg toward its wall); the drift 0.8 deg/m at most in the simulator's 20 m
# corridors, turns read 2 % off
DRIFT_MISALIGN_RAD = math.radians(8.0)
DRIFT_START_MISALIGN_RAD = math.radians(12.0)
DRIFT_START_M = 2.0
DRIFT_RAD_PER_M = math.radians(1.0)
DRIFT_TURN_ERROR = 0.05
# the path over which the drift check takes the median difference: a wrong axis (a seen
# first axis off, a turn rounded to the wrong multiple of 90 degrees) holds for the rest of
# a corridor, while a real swerve off the axis in a driving mode (the fisheye's `clinic` s0:
# 24 degrees out and back within a metre), which the flat axis erases, is shorter; at 0.5 m
# the check sent `clinic` and `library` s0 (wide) to raw although their corrected paths were
# 2-10 times better
DRIFT_WINDOW_M = 3.0
# a swerve (see _hold_swerves): the odometry's heading this far off its stretch's for at
# least SWERVE_MIN_M of path, on at most SWERVE_MAX_FRACTION of the stretch
SWERVE_RAD = math.radians(12.0)
#: the window (m) of the noisy-but-steady first view (:func:`_steady_axis`; 0: off)
STEADY_VIEW_M = 2.0
#: a stretch whose seen misalignment scatters more than this (rad, robust spread frame to
#: frame) is not followed (:func:`_view_noise`; 0: always followed)
FOLLOW_NOISE_RAD = math.radians(2.0)
SWERVE_MIN_M = 0.3
SWERVE_MAX_FRACTION = 0.4
# where the lights are lost at a corridor's end (see _follow_where_lost): the odometry's
# heading error along the path is fitted as a line (one drift rate per metre for the run,
# one offset per corridor) to the correction of the frames where the lights are seen,
# leaving out those this far off it (the weave, the view's outliers, swerves)
LOST_FIT_RAD = math.radians(3.0)
# ... and followed only where it leaves the axis by more than the centring's weave (+-4 deg
# in the simulator): a smaller departure is not told from it
LOST_MIN_RAD = math.radians(4.0)


@dataclass
class Path2D:
    """A path sampled per frame: x, y (m), theta (rad, unwrapped)."""

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    source: str = ""  # how a corrected path was made (correct_heading_axes): seen|odometry|raw

    def __len__(self) -> int:
        return len(self.x)

    def final_error(self, other: "Path2D") -> float:
        """Distance (m) between the last positions of two paths."""
        return float(math.hypot(self.x[-1] - other.x[-1], self.y[-1] - other.y[-1]))

    def length(self) -> float:
        """Path length, m."""
        return float(np.hypot(np.diff(self.x), np.diff(self.y)).sum())


def wrap(a):
    """Angle(s) wrapped to (-pi, pi], rad."""
    return np.arctan2(np.sin(a), np.cos(a))


def correct_heading(t, mode, omega, raw: Path2D,
                    corrected_modes: tuple[str, ...] = CORRECTED_MODES) -> Path2D:
    """The heading-corrected path (see the module docstring).

    ``t`` frame times (s), ``mode`` per-frame mode strings, ``omega`` the
    commanded yaw rate per frame (rad/s, > 0 turns left), ``raw`` the wheel
    odometry sampled at the frame times.
    """
    t = np.asarray(t, dtype=float)
    omega = np.nan_to_num(np.asarray(omega, dtype=float))
    n = len(t)
    if not (len(mode) == len(omega) == len(raw) == n):
        raise ValueError("t, mode, omega and the odometry must have one entry per frame")
    if n == 0:
        return Path2D(np.zeros(0), np.zeros(0), np.zeros(0))
    dx, dy = np.diff(raw.x), np.diff(raw.y)
    dth_odo = wrap(np.diff(raw.theta))
    mid_odo = raw.theta[:-1] + 0.5 * dth_odo
    ds = np.hypot(dx, dy)
    backwards = dx * np.cos(mid_odo) + dy * np.sin(mid_odo) < 0
    ds = np.where(backwards, -ds, ds)
    use_cmd = np.array([m in corrected_modes for m in mode[:-1]], dtype=bool)
    dth = np.where(use_cmd, omega[:-1] * np.diff(t), dth_odo)
    theta = np.concatenate(([raw.theta[0]], raw.theta[0] + np.cumsum(dth)))
    mid = theta[:-1] + 0.5 * dth
    x = np.concatenate(([raw.x[0]], raw.x[0] + np.cumsum(ds * np.cos(mid))))
    y = np.concatenate(([raw.y[0]], raw.y[0] + np.cumsum(ds * np.sin(mid))))
    return Path2D(x, y, theta)


def true_runs(mask) -> list[tuple[int, int]]:
    """The runs ``[i, j)`` of consecutive true entries of a boolean sequence."""
    runs = []
    i, n = 0, len(mask)
    while i < n:
        if not mask[i]:
            i += 1
            continue
        j = i
        while j < n and mask[j]:
            j += 1
        runs.append((i, j))
        i = j
    return runs


def _driving_stretches(mode, ds, dist, th, driving_modes, min_stretch_m, turn_rad_per_m):
    """Runs ``[a, b)`` of driving intervals at least ``min_stretch_m`` long, cut where
    the odometry heading turns faster than ``turn_rad_per_m`` over the metre of path
    around an interval (a turn made while the navigator was in a driving mode is not
    a corridor)."""
    n1 = len(ds)
    drive = np.array([m in driving_modes for m in mode[:n1]], dtype=bool)
    runs = true_runs(drive)
    out = []
    for i, j in runs:
        k = np.arange(i, j)
        if turn_rad_per_m > 0:
            lo = np.clip(np.searchsorted(dist, dist[k] - 0.5), i, j)
            hi = np.clip(np.searchsorted(dist, dist[k + 1] + 0.5), i, j)
            span = np.maximum(dist[hi] - dist[lo], 0.5)
            straight = np.abs(th[hi] - th[lo]) <= turn_rad_per_m * span
        else:
            straight = np.ones(len(k), dtype=bool)
        a = None
        for kk, ok in zip(k, straight):
            if ok and a is None:
                a = kk
            elif not ok and a is not None:
                out.append((a, kk))
                a = None
        if a is not None:
            out.append((a, j))
    return [(a, b) for a, b in out if dist[b] - dist[a] >= min_stretch_m]


def correct_heading_axes(t, mode, raw: Path2D, min_stretch_m: float = 1.0,
                         angle_step_rad: float = math.pi / 2, settle_m: float = 2.0,
                         axis_window_m: float = 3.0, turn_rad_per_m: float = 0.8,
                         start_turn_rad: float = 0.35,
                         driving_modes: tuple[str, ...] = CORRECTED_MODES,
                         view_heading=None, min_view_frames: int = 10,
                         min_view_fraction: float = 0.25, view_agree_rad: float = math.radians(2.0),
                         min_view_agree: float = 0.7, follow_view_m: float = 1.0,
                         view_modes: tuple[str, ...] | None = ("centering",),
                         view_window_m: float = 1.0,
                         hold_modes: tuple[str, ...] = ("homing",), drift_check: bool = True,
                         misalign_rad: float = DRIFT_MISALIGN_RAD,
                         start_misalign_rad: float = DRIFT_START_MISALIGN_RAD,
                         drift_rad_per_m: float = DRIFT_RAD_PER_M,
                         turn_error: float = DRIFT_TURN_ERROR,
                         swerve_rad: float = SWERVE_RAD, wall_heading=None,
                         steady_view_m: float = STEADY_VIEW_M,
                         follow_noise_rad: float = FOLLOW_NOISE_RAD) -> Path2D:
    """Heading-corrected odometry for a corridor network (the default of the maps).

    What a corridor gives: while the navigator follows one (``centering`` /
    ``homing``), its centring keeps the robot on the corridor's centre line, so the
    robot's heading there *is* the corridor's axis, and the axes of a building are
    few and meet at ``angle_step_rad`` (90 degrees). The wheel odometry's heading
    error, by contrast, grows without bound (unequal wheel radii make it drift at a
    steady rate per metre; wheel slip adds a random walk); its distances and its
    short-term heading changes are good.

    The path is cut into *stretches*: runs of driving intervals at least
    ``min_stretch_m`` long in which the odometry heading turns less than
    ``turn_rad_per_m`` per metre. On a stretch, past its first ``settle_m`` (where
    the robot may still be swinging onto the centre line after a turn or from an
    off-centre start), the corrected heading is the stretch's axis; over those first
    ``settle_m`` it follows the odometry's heading changes relative to the end of
    the settling. The first stretch's axis is the mean odometry heading over its
    first ``axis_window_m`` (the odometry starts at the true pose: it is freshest
    there; the wheel slip's random walk makes every later window worse), or, when
    the odometry turned by ``start_turn_rad`` or more before the first stretch (a
    start facing a wall), over the ``axis_window_m`` past its settling; this first
    axis is the one error left, a rotation of the whole path about the start (the
    robot's misalignment and weave over the window, the odometry's drift by its
    end). Each next axis is the previous one plus the
    odometry's rotation between the two (end of one, settled start of the next)
    rounded to a multiple of ``angle_step_rad``. Between stretches (turns, stops,
    short drives) the heading correction goes linearly from one stretch's to the
    next's; before the first it grows from zero. Distances are the odometry's; with
    no stretch the raw path is returned.

    ``view_heading``: what the camera sees of that misalignment, per frame: an array
    with one entry per frame, or a callable taking frame indices and returning their
    entries (e.g. :class:`lowres_nav.mapping.view_heading.FrameHeadings`), each the
    robot's heading minus the corridor's axis measured in the image (rad, NaN where
    not measured). The first axis is then taken over the first ``view_window_m`` of
    the first stretch (from its start: seen, the robot's swing onto the centre line
    does not matter, and the odometry's own heading error, zero at the start pose,
    is smallest there; the window is a metre, not less: at 32x24 pixels the seen
    heading's error depends on where the lights fall on the pixel grid, so the frames of
    one pose share one error, and only more path averages it): when at least
    ``min_view_frames`` and ``min_view_fraction``
    of those frames (and ``min_view_fraction`` of the whole first stretch's) have a seen
    misalignment, the first axis is the median over them of the odometry heading minus
    it. That is, unless fewer than ``min_view_agree`` of
    them put the axis within ``view_agree_rad`` of that median (the view follows
    something else than the corridor's lights): then the odometry's axis stays. Only
    frames in ``view_modes`` count (``centering``: the navigator centres on the lights
    ahead; None: every frame). When the first axis was seen, on every stretch the
    corrected heading is the stretch's axis plus the seen misalignment (a running median over
    ``follow_view_m`` of path, of the frames agreeing within ``view_agree_rad`` with the
    odometry's heading changes), where there is one and it is within
    ``start_misalign_rad`` (the most a robot following a corridor is off its axis): the
    path follows the robot's slow swing onto the centre line.

    ``hold_modes`` (``homing``: the navigator has lost the lights, and nothing holds the
    robot on the axis; before a corridor's end it may drive several degrees off it; ``()``:
    off): on a stretch that is at least a quarter in the other driving modes and ends in a
    run of frames in these, the correction over that run is the odometry's heading error
    as the rest of the run shows it, a line along the path (one drift rate per metre for
    the run, fitted to every stretch's frames outside these modes, one offset per
    stretch), so the path follows the odometry's heading changes there less its drift
    (:func:`_follow_where_lost`), where that leaves the axis by more than the weave.

    ``swerve_rad`` (0: off): on a stretch, where the odometry's heading is that far off the
    stretch's own for a while (a real drive off the axis, e.g. toward the lights of the
    corridor ahead of a junction; :func:`_hold_swerves`), the correction is carried over
    from around it, so the path follows the odometry's heading changes there.

    ``steady_view_m`` (0: off): when the first metre's view fails the agreement gate, the
    view over the first ``steady_view_m`` of the stretch may still give the first axis:
    when the midhinges of its thirds (odometry heading minus seen misalignment) lie within
    ``view_agree_rad`` of the whole window's, the view is noisy but steady (:func:`_steady_axis`;
    the held-out `court`, twelfth session: a downlight row with a dim panel row beside it,
    the lights' misalignment spread 4.5-6.7 degrees frame to frame about a median within
    0.05 degrees of the truth, the walls not seen on its light floor, so the odometry's
    first axis came in, 2-3 x raw on the final error).

    ``wall_heading``: the same misalignment seen on the walls (one entry per frame or a
    callable, as ``view_heading``; :func:`lowres_nav.mapping.view_heading.wall_headings`:
    the floor-wall lines' vanishing point). Where the lights' view gives no first axis
    (none seen, or one its gates or the drift check reject: two rows of troffers, small
    downlights, no lights), the first axis is seen on the walls, with the same gates and
    window, before the odometry's is taken: the odometry's mean heading over
    ``axis_window_m`` holds the robot's weave and the drift of the whole window, the
    walls' view over the first ``view_window_m`` neither.

    ``drift_check``: the corrected path must differ from the odometry's only by what the
    odometry's heading error and the robot's misalignment can explain
    (:func:`drift_explains`, with ``misalign_rad``, ``start_misalign_rad``,
    ``drift_rad_per_m``, ``turn_error``):
    where it does not (a first axis seen on something else than the corridor's lights, a
    rotation between corridors rounded to the wrong multiple of ``angle_step_rad``), the
    lights' first axis gives way to the walls', that to the odometry's, and that to the raw
    path. A ``view_heading`` with a ``first`` (:class:`~lowres_nav.mapping.view_heading.
    BothHeadings`: the lights' and the walls' mean) whose first axis its gates or the drift
    check reject gives way to its lights alone before the walls': where the floor-wall lines
    are noisy the mean's frames disagree though the lights' alone agree (the held-out
    `terminal`, tenth session: in the first metre the walls' view 2.6-3.5 degrees of spread
    about the true misalignment, the lights' 0.4-0.7, the mean's 1.8, below the agreement
    gate on 2 of 3 seeds; the odometry's first axis taken instead was worse than raw). The result's ``source`` says which it is: ``seen`` (the lights), ``walls``,
    ``odometry`` or ``raw``.
    """
    args = dict(min_stretch_m=min_stretch_m, angle_step_rad=angle_step_rad, settle_m=settle_m,
                axis_window_m=axis_window_m, turn_rad_per_m=turn_rad_per_m,
                start_turn_rad=start_turn_rad, driving_modes=driving_modes,
                min_view_frames=min_view_frames, min_view_fraction=min_view_fraction,
                view_agree_rad=view_agree_rad, min_view_agree=min_view_agree,
                follow_view_m=follow_view_m, view_modes=view_modes, view_window_m=view_window_m,
                hold_modes=hold_modes, max_follow_rad=max(misalign_rad, start_misalign_rad),
                swerve_rad=swerve_rad, follow_noise_rad=follow_noise_rad)
    bound = dict(misalign_rad=misalign_rad, start_misalign_rad=start_misalign_rad,
                 drift_rad_per_m=drift_rad_per_m, turn_error=turn_error)
    # a combined view (lights and walls, :class:`~lowres_nav.mapping.view_heading.
    # BothHeadings`) whose first axis is rejected falls back to its lights alone first
    lights_alone = getattr(view_heading, "first", None)
    # every view through the first metre's agreement gate first; only then (when none
    # passed) each through the noisy-but-steady test
    for steady in ((0.0, steady_view_m) if steady_view_m > 0.0 else (0.0,)):
        for view, name in ((view_heading, "seen"), (lights_alone, "seen"),
                           (wall_heading, "walls")):
            if view is None:
                continue
            path = _axes_path(t, mode, raw, view_heading=view, steady_view_m=steady, **args)
            if path.source == "raw":
                return path
            if path.source == "seen":
                path.source = name
                if not drift_check or drift_explains(path, raw, **bound):
                    return path
    path = _axes_path(t, mode, raw, view_heading=None, steady_view_m=0.0, **args)
    if drift_check and path.source != "raw" and not drift_explains(path, raw, **bound):
        path = Path2D(raw.x.copy(), raw.y.copy(), _unwrap(np.asarray(raw.theta, dtype=float)),
                      source="raw")
    return path


def _axes_path(t, mode, raw: Path2D, *, min_stretch_m, angle_step_rad, settle_m, axis_window_m,
               turn_rad_per_m, start_turn_rad, driving_modes, view_heading, min_view_frames,
               min_view_fraction, view_agree_rad, min_view_agree, follow_view_m, view_modes,
               view_window_m, hold_modes, max_follow_rad, swerve_rad, steady_view_m,
               follow_noise_rad) -> Path2D:
    """:func:`correct_heading_axes` without its drift check."""
    t = np.asarray(t, dtype=float)
    n = len(t)
    if not (len(mode) == len(raw) == n):
        raise ValueError("t, mode and the odometry must have one entry per frame")
    th = _unwrap(np.asarray(raw.theta, dtype=float))
    if n < 2:
        return Path2D(raw.x.copy(), raw.y.copy(), th, source="raw")
    dx, dy = np.diff(raw.x), np.diff(raw.y)
    mids = th[:-1] + 0.5 * np.diff(th)  # odometry heading per interval
    ds = np.hypot(dx, dy)
    ds = np.where(dx * np.cos(mids) + dy * np.sin(mids) < 0, -ds, ds)
    dist = np.concatenate(([0.0], np.cumsum(np.abs(ds))))
    stretches = _driving_stretches(mode, ds, dist, th, driving_modes, min_stretch_m,
                                   turn_rad_per_m)
    if not stretches:
        return Path2D(raw.x.copy(), raw.y.copy(), th, source="raw")
    corr = np.empty(n - 1)  # corrected minus odometry heading, per interval
    axis = 0.0
    seen = None
    lit = None if view_modes is None else np.array([m in view_modes for m in mode], dtype=bool)
    for k, (a, b) in enumerate(stretches):
        settled = min(b - 1, int(np.searchsorted(dist, dist[a] + settle_m)))
        if k == 0:
            # the axis window: from the start of the run's first drive when the robot
            # has not turned before it (the odometry is freshest there), else past the
            # settling after the turn
            w0 = a if abs(th[a] - th[0]) < start_turn_rad else settled
            w_end = max(w0 + 1, min(b, int(np.searchsorted(dist, dist[w0] + axis_window_m))))
            axis = float(np.mean(mids[w0:w_end]))
            # seen, the robot's swing does not matter: the window starts with the drive
            v_end = max(a + 1, min(b, int(np.searchsorted(dist, dist[a] + view_window_m))))
            seen = _seen_axis(th, a, v_end, view_heading, min_view_frames, min_view_fraction,
                              view_agree_rad, min_view_agree, lit)
            if seen is None and steady_view_m > 0.0:
                s_end = max(a + 1, min(b, int(np.searchsorted(dist, dist[a] + steady_view_m))))
                seen = _steady_axis(th, a, s_end, view_heading, min_view_frames,
                                    min_view_fraction, view_agree_rad, lit)
            if seen is not None and not _seen_along(view_heading, a, b, lit, min_view_fraction):
                seen = None  # a good window on a corridor whose lights the view mostly misses
            if seen is not None:
                axis = seen
        else:
            rot = mids[settled] - mids[stretches[k - 1][1] - 1]
            axis += angle_step_rad * round(rot / angle_step_rad)
        corr[settled:b] = axis - mids[settled:b]
        corr[a:settled] = corr[settled]
        if seen is not None and follow_view_m > 0:
            # the seen misalignment, smoothed, on top of the axis: the path then follows
            # the robot's slow swing onto the centre line, which the axis alone flattens
            # (on every stretch: after a turn the robot swings onto the next corridor's
            # line, before a junction it may drive toward the lights ahead)
            seen_ab = _view_at(view_heading, np.arange(a, b), lit)
            mis = _smoothed_view(seen_ab, th[a:b], dist[a:b], follow_view_m, view_agree_rad)
            if follow_noise_rad > 0.0 and _view_noise(seen_ab, dist[a:b],
                                                      follow_view_m) > follow_noise_rad:
                mis[:] = np.nan  # too noisy to follow: a 1 m median of it wanders by a degree
            # a robot that follows the corridor is never far off its axis: a larger seen
            # misalignment is the view following something else (a glass door's reflection)
            ok = np.isfinite(mis) & (np.abs(mis) <= max_follow_rad)
            corr[a:b][ok] = axis + mis[ok] - mids[a:b][ok]
        if swerve_rad > 0.0:
            _hold_swerves(corr, a, b, dist, swerve_rad)
    if hold_modes:
        _follow_where_lost(corr, mode, stretches, hold_modes, ds, dist)
    a0 = stretches[0][0]
    corr[:a0] = corr[a0] * (np.arange(a0) + 0.5) / max(1, a0)
    for (_, b), (a_next, _) in zip(stretches[:-1], stretches[1:]):
        if a_next > b:
            f = (np.arange(b, a_next) - b + 0.5) / (a_next - b)
            corr[b:a_next] = corr[b - 1] + f * (corr[a_next] - corr[b - 1])
    corr[stretches[-1][1]:] = corr[stretches[-1][1] - 1]
    heading = mids + corr
    theta = np.concatenate(([th[0]], heading))  # frame i+1: the heading of interval i
    x = np.concatenate(([raw.x[0]], raw.x[0] + np.cumsum(ds * np.cos(heading))))
    y = np.concatenate(([raw.y[0]], raw.y[0] + np.cumsum(ds * np.sin(heading))))
    return Path2D(x, y, theta, source="odometry" if seen is None else "seen")



def drift_explains(corrected: Path2D, raw: Path2D, *, misalign_rad: float = DRIFT_MISALIGN_RAD,
                   start_misalign_rad: float = DRIFT_START_MISALIGN_RAD,
                   start_m: float = DRIFT_START_M, drift_rad_per_m: float = DRIFT_RAD_PER_M,
                   turn_error: float = DRIFT_TURN_ERROR, window_m: float = DRIFT_WINDOW_M) -> bool:
    """Whether the corrected path's heading differs from the odometry's, on every frame,
    by no more than the odometry's heading error can have grown to there plus the robot's
    misalignment to the axis: ``misalign_rad + drift_rad_per_m * path_m + turn_error *
    turned_rad`` (rad), with ``path_m`` the odometry's path length and ``turned_rad`` the
    sum of its absolute heading changes up to the frame, ``start_misalign_rad`` for
    ``misalign_rad`` over the first ``start_m`` (a start angled off the axis, before the
    robot has swung onto the centre line); the difference is the median over ``window_m``
    of path around the frame (turning in place, the frames of a turn are one point of
    path: their median; a swerve out and back shorter than half the window, which the
    flat axis erases, does not break it; a wrong axis, which holds for the rest of a
    corridor, does). The odometry starts at the true
    pose, so a correction that moves its heading further than that is wrong (the
    misalignment: the robot's weave about the centre line and its swing onto it, which
    the flat axis leaves out)."""
    th = _unwrap(np.asarray(raw.theta, dtype=float))
    if len(th) < 2:
        return True
    path_m = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(raw.x), np.diff(raw.y)))))
    turned = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(th)))))
    bound = (np.where(path_m < start_m, max(misalign_rad, start_misalign_rad), misalign_rad)
             + drift_rad_per_m * path_m + turn_error * turned)
    # a median over ``window_m`` of path: a frame or two in a turn's transition is not a path
    diff = _running_median(np.abs(wrap(np.asarray(corrected.theta, dtype=float) - th)), path_m,
                           window_m)
    return bool(np.all(~(diff > bound)))


def _follow_where_lost(corr, mode, stretches, hold_modes, ds, dist,
                       min_lit_fraction: float = 0.25, fit_rad: float = LOST_FIT_RAD,
                       min_rad: float = LOST_MIN_RAD) -> None:
    """Over the run of intervals in ``hold_modes`` that ends a stretch (``homing``: the
    navigator has lost the lights before a corridor's end, nothing holds the robot on the
    axis, and it may drive several degrees off it: `t-junction` s0, `hotel` s0), the
    correction (in place) is the odometry's heading error as the rest of the run shows it,
    so the path follows the odometry's heading changes there less its drift. On frames
    where the lights are seen, the correction (corrected minus odometry heading, rad) is
    the odometry's heading error plus the weave and the view's error; unequal wheel radii
    make that error grow at a steady rate per metre of path (the same on every corridor of
    a run), so it is fitted as a line along the path, one slope for the run and one offset
    per stretch, leaving out frames more than ``fit_rad`` off it (three passes). The run keeps
    the axis unless that puts the path more than ``min_rad`` off it somewhere (a median over
    1 m of path): a smaller departure is not told from the weave. A stretch
    less than ``min_lit_fraction`` of whose path (``ds`` per interval, m) is outside
    ``hold_modes`` keeps its axis (a corridor without lights; a few frames that took
    something for a light do not make it lit), and gives no frames to the fit. Lost runs
    inside a stretch keep the axis: the navigator loses the lights for a moment and
    regains them on the same line."""
    s_mid = 0.5 * (dist[:-1] + dist[1:])
    lost = np.array([m in hold_modes for m in mode[:len(ds)]], dtype=bool)
    lit = []  # per stretch: the indices of its lit intervals, or None
    for a, b in stretches:
        step = np.abs(ds[a:b])
        idx = np.arange(a, b)[~lost[a:b]]
        lit.append(idx if idx.size >= 10 and step[~lost[a:b]].sum() >= min_lit_fraction *
                   step.sum() else None)
    groups = [g for g in lit if g is not None]
    if not groups:
        return
    keep = [np.ones(len(g), dtype=bool) for g in groups]
    slope = 0.0
    for _ in range(3):
        num = den = 0.0
        for g, k in zip(groups, keep):
            if k.sum() >= 2:
                sx, cy = s_mid[g][k], corr[g][k]
                num += float(np.sum((sx - sx.mean()) * (cy - cy.mean())))
                den += float(np.sum((sx - sx.mean()) ** 2))
        slope = num / den if den > 0.0 else 0.0
        res = [corr[g] - slope * s_mid[g] for g in groups]
        keep = [np.abs(r - np.median(r[k])) <= fit_rad if k.any() else k
                for r, k in zip(res, keep)]
    offsets = [float(np.median(r[k])) if k.any() else float(np.median(r))
               for r, k in zip(res, keep)]
    off = iter(offsets)
    for (a, b), g in zip(stretches, lit):
        if g is None:
            continue
        o = next(off)
        if lost[b - 1]:
            i = b
            while i > a and lost[i - 1]:
                i -= 1
            line = o + slope * s_mid[i:b]
            if np.nanmax(_running_median(np.abs(line - corr[i:b]), s_mid[i:b], 1.0)) > min_rad:
                corr[i:b] = line


def _bridge(c, i, j) -> None:
    """``c[i:j]`` (in place) from its neighbours: linearly from ``c[i - 1]`` to ``c[j]``,
    or held at the one that exists where the run starts or ends ``c``."""
    before = c[i - 1] if i > 0 else None
    after = c[j] if j < len(c) else None
    if before is None:
        c[i:j] = after
    elif after is None:
        c[i:j] = before
    else:
        c[i:j] = before + (np.arange(i, j) - i + 1.0) / (j - i + 1.0) * (after - before)


def _hold_swerves(corr, a, b, dist, swerve_rad, min_m: float = SWERVE_MIN_M,
                  max_fraction: float = SWERVE_MAX_FRACTION) -> None:
    """On stretch ``[a, b)``, over every *swerve* the correction is carried over from the
    intervals around it, so the path follows the odometry's heading changes there. A
    swerve: at least ``min_m`` of path (m) on which the odometry's heading is more than
    ``swerve_rad`` (rad) off the stretch's own (the correction's robust straight-line fit
    along the path, which takes up the odometry's slow drift), widened to where it is back
    within a quarter of that; together they may cover at most ``max_fraction`` of the
    stretch (more is the stretch's heading, not a swerve). The flat axis holds the robot's
    weave about the centre line; a swerve is a real drive off it (a wide lens's robot turns
    toward the lights of a corridor ahead of a junction for a metre or two), which flattened
    puts the path beside the corridor."""
    c = corr[a:b]
    s = 0.5 * (dist[a:b] + dist[a + 1:b + 1])
    if len(c) < 3 or s[-1] - s[0] < 2.0 * min_m:
        return
    keep = np.ones(len(c), dtype=bool)
    for _ in range(3):  # a straight line through the stretch's correction, swerves left out
        if keep.sum() < 2:
            return
        res = c - np.polyval(np.polyfit(s[keep], c[keep], 1), s)
        keep = np.abs(res) <= 0.5 * swerve_rad
    runs = []
    for i, j in true_runs(np.abs(res) > swerve_rad):
        while i > 0 and abs(res[i - 1]) > 0.25 * swerve_rad:
            i -= 1
        while j < len(c) and abs(res[j]) > 0.25 * swerve_rad:
            j += 1
        if s[j - 1] - s[i] >= min_m and not (runs and i <= runs[-1][1]):
            runs.append((i, j))
    step = np.diff(dist[a:b + 1])
    if not runs or sum(step[i:j].sum() for i, j in runs) > max_fraction * step.sum():
        return
    for i, j in runs:
        _bridge(c, i, j)


def _seen_axis(th, i0, i1, view_heading, min_frames, min_fraction, agree_rad,
               min_agree, lit=None) -> float | None:
    """The first axis from frames ``i0 .. i1 - 1``: the median of their odometry heading
    minus the seen misalignment; None when too few of them have a seen heading, or when
    fewer than ``min_agree`` of those put the axis within ``agree_rad`` of the median
    (over a few metres the odometry's heading changes are good, so where the view is
    right the differences hold still; where they wander, the view is following
    something else: lights of another corridor, lit patches of wall)."""
    if view_heading is None:
        return None
    idx = np.arange(i0, i1)
    seen = _view_at(view_heading, idx, lit)
    ok = np.isfinite(seen)
    if ok.sum() < max(min_frames, min_fraction * len(idx)):
        return None
    axes = th[idx][ok] - seen[ok]
    axis = float(np.median(axes))
    if np.mean(np.abs(axes - axis) <= agree_rad) < min_agree:
        return None
    return axis



def _midhinge(values: np.ndarray) -> float:
    """The mean of the lower and upper quartiles: a centre robust to a quarter of outliers
    that, unlike the median, does not jump to one of two values a view flips between."""
    q1, q3 = np.percentile(values, [25.0, 75.0])
    return float(0.5 * (q1 + q3))


def _steady_axis(th, i0, i1, view_heading, min_frames, min_fraction, agree_rad,
                 lit=None, parts: int = 3) -> float | None:
    """The first axis from a noisy but steady view over frames ``i0 .. i1 - 1``: the
    midhinge (:func:`_midhinge`) of their odometry heading minus the seen misalignment,
    when enough frames have one (as :func:`_seen_axis`) and the midhinges of the window's
    ``parts`` consecutive parts (each with ``min_frames`` seen or more) all lie within
    ``agree_rad`` of it; None otherwise. Frame-to-frame scatter (two rows of lights, the
    centroid flipping between them) leaves the centre where it is; a view that follows
    something else drifts from part to part, which the test rejects."""
    if view_heading is None or i1 - i0 < parts:
        return None
    idx = np.arange(i0, i1)
    seen = _view_at(view_heading, idx, lit)
    ok = np.isfinite(seen)
    if ok.sum() < max(parts * min_frames, min_fraction * len(idx)):
        return None
    axes = th[idx] - seen
    axis = _midhinge(axes[ok])
    for part, good in zip(np.array_split(axes, parts), np.array_split(ok, parts)):
        if good.sum() < min_frames or abs(_midhinge(part[good]) - axis) > agree_rad:
            return None
    return axis


def _view_noise(seen, s, window_m) -> float:
    """The frame-to-frame scatter (rad) of a stretch's seen misalignments ``seen`` (NaN
    where none) at path ``s`` (m): the interquartile range of their differences from
    their running median over ``3 window_m`` of path, / 1.349 (a standard deviation
    robust to outliers that still sees a view flipping between two values, whose median
    absolute deviation can be 0; 0 when fewer than 10 frames have one)."""
    ok = np.isfinite(seen)
    if ok.sum() < 10:
        return 0.0
    dev = (seen - _running_median(seen, s, 3.0 * window_m))[ok]
    q1, q3 = np.percentile(dev, [25.0, 75.0])
    return float((q3 - q1) / 1.349)


def _seen_along(view_heading, a, b, lit, min_fraction) -> bool:
    """Whether the view sees the lights' line on at least ``min_fraction`` of frames
    ``a .. b - 1`` (those in ``lit``, when given): a view that sees it on a few only (the
    fisheye's view of `office`'s small downlights, its white walls as bright as they are:
    18 % of the first corridor's frames, most of them 5 degrees or more off) is following
    something else on those too, also when they agree over the first metre."""
    idx = np.arange(a, b)
    if lit is not None:
        idx = idx[lit[a:b]]
    if idx.size == 0:
        return False
    return bool(np.mean(np.isfinite(_view_at(view_heading, idx))) >= min_fraction)


def _view_at(view_heading, idx, lit=None) -> np.ndarray:
    """The seen misalignments of frames ``idx``; NaN where ``lit`` (per frame of the
    run) is false: only while the navigator centres on the lights ahead are they the
    corridor's (in ``homing`` it has lost them; near a junction, what it sees may be
    the crossing corridor's)."""
    idx = np.asarray(idx)
    out = np.full(len(idx), np.nan)
    keep = np.ones(len(idx), dtype=bool) if lit is None else lit[idx]
    if keep.any():
        got = view_heading(idx[keep]) if callable(view_heading) else \
            np.asarray(view_heading, dtype=float)[idx[keep]]
        out[keep] = np.asarray(got, dtype=float)
    return out


def _running_median(values, s, window_m) -> np.ndarray:
    """Median of the finite ``values`` within ``window_m / 2`` of path ``s`` of each (NaN
    where none)."""
    lo = np.searchsorted(s, s - 0.5 * window_m)
    hi = np.searchsorted(s, s + 0.5 * window_m, side="right")
    out = np.full(len(s), np.nan)
    for k in range(len(s)):
        w = values[lo[k]:hi[k]]
        w = w[np.isfinite(w)]
        if w.size:
            out[k] = np.median(w)
    return out


def _smoothed_view(seen, th, s, window_m, agree_rad) -> np.ndarray:
    """Per frame of a stretch (seen misalignments ``seen``, NaN where none; odometry
    headings ``th``; path ``s``, m): the median over ``window_m`` of path of the seen
    misalignments that agree with the odometry's heading changes (the frame's odometry
    heading minus its seen misalignment within ``agree_rad`` of the median of that
    difference over three times the window); NaN where none."""
    axes = th - seen
    near = np.abs(axes - _running_median(axes, s, 3.0 * window_m)) <= agree_rad
    return _running_median(np.where(near, seen, np.nan), s, window_m)


# ---------------------------------------------------------------------------
# reading odometry
# ---------------------------------------------------------------------------
def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise InputError(f"{path}: empty file")
    return rows[0], rows[1:]


def _column(path: Path, header: list[str], body: list[list[str]], name: str) -> np.ndarray:
    if name not in header:
        raise InputError(f"{path}: no column {name!r} (columns: {', '.join(header)})")
    j = header.index(name)
    out = np.empty(len(body))
    for i, r in enumerate(body):
        cell = r[j] if j < len(r) else ""
        try:
            out[i] = float(cell) if cell != "" else math.nan
        except ValueError:
            raise InputError(f"{path}: row {i + 2} column {name!r}: not a number: {cell!r}") from None
    return out


@dataclass
class RunOdometry:
    """Odometry of a run, sampled at the frame times, and where it came from.

    ``truth`` is the true path (sim runs: trajectory.csv's x, y, theta), else None.
    """

    raw: Path2D
    source: str
    truth: Path2D | None = None


def _unwrap(theta: np.ndarray) -> np.ndarray:
    ok = np.isfinite(theta)
    out = theta.copy()
    if ok.any():
        out[ok] = np.unwrap(theta[ok])
    return out


def _interp(t_frames: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.interp(t_frames, t, x)


def load_run_odometry(run_dir: str | Path, frame_t: np.ndarray) -> RunOdometry:
    """The wheel odometry of a run folder at the frame times.

    Looks for ``trajectory.csv`` (sim: one row per frame with ``odom_x``,
    ``odom_y``, ``odom_theta`` and the true ``x``, ``y``, ``theta``), then
    ``odometry.csv`` (replay or live: ``t,x,y,theta,v_left,v_right``, sampled
    at any times; linearly interpolated at the frame times, held constant
    outside its time range). Raises :class:`InputError` with a one-line
    message when the folder has neither.
    """
    run_dir = Path(run_dir)
    frame_t = np.asarray(frame_t, dtype=float)
    traj = run_dir / "trajectory.csv"
    if traj.is_file():
        header, body = _read_csv(traj)
        if len(body) != len(frame_t):
            raise InputError(f"{traj}: {len(body)} rows but frames.csv has {len(frame_t)} frames")
        raw = Path2D(_column(traj, header, body, "odom_x"), _column(traj, header, body, "odom_y"),
                     _unwrap(_column(traj, header, body, "odom_theta")))
        truth = None
        if all(k in header for k in ("x", "y", "theta")):
            truth = Path2D(_column(traj, header, body, "x"), _column(traj, header, body, "y"),
                           _unwrap(_column(traj, header, body, "theta")))
        _check_finite(raw, traj)
        return RunOdometry(raw, "trajectory.csv", truth)
    odo = run_dir / "odometry.csv"
    if odo.is_file():
        t, x, y, th = read_odometry_samples(odo)
        if len(frame_t) and (t[-1] < frame_t[0] or t[0] > frame_t[-1]):
            if len(t) != len(frame_t):
                raise InputError(f"{odo}: odometry times {t[0]:.3f}..{t[-1]:.3f} s do not overlap "
                                 f"the frame times {frame_t[0]:.3f}..{frame_t[-1]:.3f} s")
            raw = Path2D(x, y, th)  # another clock but one row per frame: align by index
            return RunOdometry(raw, "odometry.csv (by row)")
        raw = Path2D(_interp(frame_t, t, x), _interp(frame_t, t, y), _interp(frame_t, t, th))
        return RunOdometry(raw, "odometry.csv")
    raise InputError(f"{run_dir}: no odometry in this run folder (expected trajectory.csv or "
                     "odometry.csv beside frames.csv)")


def read_odometry_samples(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The complete rows of an ``odometry.csv``-style file (columns ``t,x,y,theta``, s, m,
    rad), in time order, the heading unwrapped; one-line errors for an empty file or one
    without a complete row."""
    header, body = _read_csv(path)
    if not body:
        raise InputError(f"{path}: no odometry rows")
    t, x, y, th = (_column(path, header, body, c) for c in ("t", "x", "y", "theta"))
    ok = np.isfinite(t) & np.isfinite(x) & np.isfinite(y) & np.isfinite(th)
    if not ok.any():
        raise InputError(f"{path}: no complete odometry row")
    t, x, y, th = t[ok], x[ok], y[ok], np.unwrap(th[ok])
    order = np.argsort(t, kind="stable")
    return t[order], x[order], y[order], th[order]


def _check_finite(p: Path2D, path: Path) -> None:
    if not (np.isfinite(p.x).all() and np.isfinite(p.y).all() and np.isfinite(p.theta).all()):
        raise InputError(f"{path}: odometry has empty or non-numeric cells")


def write_corrected_trajectory(run_dir: str | Path, corrected: Path2D) -> bool:
    """Fill the ``corr_x``, ``corr_y``, ``corr_theta`` columns of a sim trajectory.csv.

    Rewrites the file atomically; returns False (and changes nothing) when the
    folder has no trajectory.csv with those columns or its rows do not match.
    """
    path = Path(run_dir) / "trajectory.csv"
    if not path.is_file():
        return False
    header, body = _read_csv(path)
    cols = [header.index(c) if c in header else -1 for c in ("corr_x", "corr_y", "corr_theta")]
    if min(cols) < 0 or len(body) != len(corrected):
        return False
    th = wrap(corrected.theta)
    for i, r in enumerate(body):
        r.extend([""] * (len(header) - len(r)))
        r[cols[0]] = f"{corrected.x[i]:.5f}"
        r[cols[1]] = f"{corrected.y[i]:.5f}"
        r[cols[2]] = f"{th[i]:.5f}"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(body)
    tmp.replace(path)
    return True
