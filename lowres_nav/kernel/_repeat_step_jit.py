"""The compiled repeat step: :meth:`RepeatController.step`'s per-frame state update
(odometry prediction, matching, along-route correction, heading, lateral filter, PI,
replay, stops) in one call, on the state the Python controller keeps in attributes.

Every function mirrors one method of :mod:`lowres_nav.repeat.repeat` (or
:mod:`lowres_nav.repeat.controller`), named in its docstring, operation for operation
and in the same order, so that the numbers are the reference's bit for bit when both
are fed the same correlations (``tests/kernel/test_repeat_step_kernel.py``). No
``fastmath`` here: the compiler may not reorder or contract the arithmetic.

Layout of the arrays the Python side (:mod:`lowres_nav.kernel.repeat`) passes in:

``state`` (float64, ``N_STATE``): the ``S_*`` indices; ``S_X`` .. ``S_X + 1`` is the
controller's ``x`` (s, scale), ``S_P`` .. ``S_P + 3`` its ``P`` row by row (the along
update leaves it very slightly asymmetric, as the reference's ``np.outer`` does),
``S_LAT`` its ``lat_x``, ``S_LP`` its ``lat_P`` (the Python side keeps numpy views of
these, so ``ctrl.x`` and ``ctrl.P`` read the compiled state);
``prm`` (float64, ``N_PRM``): the ``C_*`` configuration values;
``seg`` (float64, (``N_SEG``, N)): per keyframe the ``G_*`` rows (route coordinate,
replayed speed and yaw rate, taught distance and rotation, route per odometry unit,
turn flag);
``out`` (float64, ``N_OUT``): the ``O_*`` values of the frame's record.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _repeat_jit as R

# state
(S_X, S_X1, S_P, S_P01, S_P10, S_P11, S_LAT, S_LAT1, S_LP, S_LP01, S_LP10, S_LP11,
 S_ODOM_M, S_DS_ODO, S_DTH_ODO, S_HAVE_PREV, S_PREV_X, S_PREV_Y, S_PREV_TH,
 S_HAVE_PREV_T, S_PREV_T, S_LOST_S, S_PI_INTEGRAL, S_PI_P, S_PI_I, S_PI_OUT) = range(26)
N_STATE = 26

# configuration (booleans as 0.0 / 1.0)
(C_HEADING, C_ALONG, C_LATERAL, C_IN_TURNS, C_ESTIMATE_SCALE, C_MAX_SHIFT, C_PATCH,
 C_FOCAL, C_WINDOW_MIN, C_WINDOW_MAX, C_MIN_SCORE, C_MIN_CONTRAST, C_PRIOR_WEIGHT,
 C_MEASURE_VAR, C_ALONG_NOISE2, C_SCALE_NOISE2, C_LAT_Q0_2, C_LAT_Q1_2, C_PARALLAX,
 C_LAT_GAIN, C_LAT_MAX, C_DEADBAND, C_IMAGE_YAW_VAR, C_LOST_SCORE, C_LOST_AFTER,
 C_END_MARGIN, C_END_M, C_KP, C_KI, C_OUTPUT_LIMIT, C_INTEGRAL_LIMIT) = range(31)
N_PRM = 31

# per-keyframe rows of ``seg``
G_ROUTE_M, G_V, G_W, G_DS, G_DTH, G_PER_UNIT, G_TURN = range(7)
N_SEG = 7

# the record's numbers
(O_MODE, O_EVENT, O_SEGMENT, O_ALONG, O_SIGMA, O_ODOM, O_SCALE, O_MATCH_K, O_MATCH_SCORE,
 O_MATCH_ALONG, O_UPDATE, O_OFFSET, O_HEADING_SCORE, O_YAW_ERR, O_LATERAL, O_HEADING_ERR,
 O_P_TERM, O_I_TERM, O_V_REPLAY, O_W_REPLAY, O_V, O_OMEGA, O_LOST_S, O_BEST) = range(24)
N_OUT = 24
#: O_MODE values (repeat.REPEAT_MODES order) and O_EVENT values ("", route_end, lost)
MODE_DRIVE, MODE_TURN, MODE_LOST, MODE_END = 0, 1, 2, 3
EVENT_NONE, EVENT_ROUTE_END, EVENT_LOST = 0, 1, 2


@njit(cache=True, nogil=True)
def segment_at(route_m, s):
    """RepeatController.segment_at."""
    n = route_m.shape[0]
    k = np.searchsorted(route_m, s, side="right")
    return min(max(k, 1), n - 1)


@njit(cache=True, nogil=True)
def parabolic_peak(values, j):
    """match.parabolic_peak."""
    if j <= 0 or j >= values.shape[0] - 1:
        return 0.0
    a, b, c = values[j - 1], values[j], values[j + 1]
    den = a - 2.0 * b + c
    if den >= 0.0:
        return 0.0
    return max(-0.5, min(0.5, 0.5 * (a - c) / den))


@njit(cache=True, nogil=True)
def odometry_increment(state, seg, k, have_odo, ox, oy, oth):
    """RepeatController._odometry_increment (``have_odo`` False: no odometry)."""
    state[S_DS_ODO] = 0.0
    state[S_DTH_ODO] = 0.0
    if not have_odo:
        return 0.0
    had = state[S_HAVE_PREV] != 0.0
    px, py, pth = state[S_PREV_X], state[S_PREV_Y], state[S_PREV_TH]
    state[S_HAVE_PREV] = 1.0
    state[S_PREV_X], state[S_PREV_Y], state[S_PREV_TH] = ox, oy, oth
    if not had:
        return 0.0
    dth = math.atan2(math.sin(oth - pth), math.cos(oth - pth))
    mid = pth + 0.5 * dth
    ds = (ox - px) * math.cos(mid) + (oy - py) * math.sin(mid)
    state[S_DS_ODO], state[S_DTH_ODO] = ds, dth
    if seg[G_TURN, k] != 0.0:
        return max(0.0, dth * math.copysign(1.0, seg[G_DTH, k]) * seg[G_PER_UNIT, k])
    return max(0.0, ds * math.copysign(1.0, seg[G_DS, k]) * seg[G_PER_UNIT, k])


@njit(cache=True, nogil=True)
def predict(state, prm, d):
    """RepeatController._predict."""
    s, c = state[S_X], state[S_X1]
    state[S_X] = s + c * d
    p00, p01, p11 = state[S_P], state[S_P01], state[S_P11]
    a = abs(d)
    q0 = prm[C_ALONG_NOISE2] * a
    q1 = prm[C_SCALE_NOISE2] * a if prm[C_ESTIMATE_SCALE] != 0.0 else 0.0
    n00 = p00 + 2.0 * d * p01 + d * d * p11 + q0
    n01 = p01 + d * p11
    state[S_P], state[S_P01], state[S_P10], state[S_P11] = n00, n01, n01, p11 + q1


@njit(cache=True, nogil=True)
def along_update(state, prm, seg, profile, lo, out):
    """RepeatController._along_update on the compiled search (_repeat_jit.along_search):
    writes O_MATCH_K, O_MATCH_SCORE, O_MATCH_ALONG, O_UPDATE."""
    route_m = seg[G_ROUTE_M]
    n = route_m.shape[0]
    sig2 = state[S_P] + prm[C_MEASURE_VAR]
    j, refine, usable_mean = R.along_search(profile, seg[G_TURN], route_m, lo, state[S_X],
                                            sig2, prm[C_PRIOR_WEIGHT])
    out[O_UPDATE] = 0.0
    if j < 0:
        out[O_MATCH_K], out[O_MATCH_SCORE], out[O_MATCH_ALONG] = -1.0, math.nan, math.nan
        return
    score = profile[j]
    kk = lo + j
    frac = parabolic_peak(profile, j) if refine else 0.0
    if frac >= 0:
        z = route_m[kk] + frac * (route_m[min(kk + 1, n - 1)] - route_m[kk])
    else:
        z = route_m[kk] + frac * (route_m[kk] - route_m[max(kk - 1, 0)])
    out[O_MATCH_K], out[O_MATCH_SCORE] = kk, score
    if prm[C_ALONG] == 0.0:
        out[O_MATCH_ALONG] = math.nan
        return
    out[O_MATCH_ALONG] = z
    contrast = score - usable_mean
    if score < prm[C_MIN_SCORE] or contrast < prm[C_MIN_CONTRAST]:
        return
    S = state[S_P] + prm[C_MEASURE_VAR]
    innov = z - state[S_X]
    if innov * innov > 9.0 * S:
        return
    p00, p01, p10, p11 = state[S_P], state[S_P01], state[S_P10], state[S_P11]
    k0, k1 = p00 / S, p10 / S  # K = P[:, 0] / S
    state[S_X] = state[S_X] + k0 * innov
    state[S_X1] = state[S_X1] + k1 * innov
    # P - outer(K, P[0, :])
    state[S_P], state[S_P01] = p00 - k0 * p00, p01 - k0 * p01
    state[S_P10], state[S_P11] = p10 - k1 * p00, p11 - k1 * p01
    out[O_UPDATE] = 1.0


@njit(cache=True, nogil=True)
def yaw_to(scores, k, lo, max_shift, lost_score, focal):
    """RepeatController._yaw_to (the ``ncc`` shift): (reliable, yaw rad, score, shift px).
    A keyframe outside the window (possible only when rounding puts s exactly on the
    window's last keyframe) is unreliable, with NaN score and shift."""
    j = k - lo
    if j < 0 or j >= scores.shape[0]:
        return False, math.nan, math.nan, math.nan
    row = scores[j]
    i = 0
    for c in range(1, row.shape[0]):  # np.argmax: the first maximum
        if row[c] > row[i]:
            i = c
    d = float(i - max_shift) + parabolic_peak(row, i)
    score = row[i]
    if abs(d) >= max_shift - 0.5 or score < lost_score:
        return False, math.nan, score, d
    return True, math.atan2(d, focal), score, d


@njit(cache=True, nogil=True)
def lateral_update(state, prm, seg, k, d_route, yaw_img):
    """RepeatController._lateral_update: returns the lateral offset, m."""
    if seg[G_TURN, k] != 0.0:
        return state[S_LAT1]
    route_m = seg[G_ROUTE_M]
    seg_len = max(route_m[k] - route_m[k - 1], 1e-9)
    scale = state[S_X1]
    dth_path = seg[G_DTH, k] / seg_len * d_route * scale
    ds = state[S_DS_ODO] * scale
    yaw, lat = state[S_LAT], state[S_LAT1]
    yaw, lat = yaw + state[S_DTH_ODO] - dth_path, lat + ds * math.sin(yaw)
    p00, p01, p11 = state[S_LP], state[S_LP01], state[S_LP11]
    a = abs(ds)
    p11 = p11 + 2.0 * ds * p01 + ds * ds * p00 + prm[C_LAT_Q1_2] * a
    p01 = p01 + ds * p00
    p00 = p00 + prm[C_LAT_Q0_2] * a + 1e-8
    if math.isfinite(yaw_img):
        h = prm[C_PARALLAX]
        hp0, hp1 = p00 + h * p01, p01 + h * p11
        S = hp0 + h * hp1 + prm[C_IMAGE_YAW_VAR]
        innov = yaw_img - (yaw + h * lat)
        if innov * innov <= 16.0 * S:
            k0, k1 = hp0 / S, hp1 / S
            yaw, lat = yaw + k0 * innov, lat + k1 * innov
            p00, p01, p11 = p00 - k0 * hp0, p01 - k0 * hp1, p11 - k1 * hp1
    state[S_LAT], state[S_LAT1] = yaw, lat
    state[S_LP], state[S_LP01], state[S_LP10], state[S_LP11] = p00, p01, p01, p11
    return lat


@njit(cache=True, nogil=True)
def pi_update(state, prm, error, dt):
    """PIController.update, its integral and last terms in ``state``."""
    if not math.isfinite(error):
        state[S_PI_P] = state[S_PI_I] = state[S_PI_OUT] = 0.0
        return 0.0
    kp, ki = prm[C_KP], prm[C_KI]
    out_lim = prm[C_OUTPUT_LIMIT]
    p = kp * error
    if ki > 0 and math.isfinite(dt) and dt > 0:
        candidate = state[S_PI_INTEGRAL] + error * dt
        i = ki * candidate
        lim = prm[C_INTEGRAL_LIMIT]
        if abs(i) > lim:
            candidate = math.copysign(lim / ki, candidate)
            i = ki * candidate
        unclamped = p + i
        if abs(unclamped) > out_lim and unclamped * error > 0:
            candidate = state[S_PI_INTEGRAL]
        state[S_PI_INTEGRAL] = candidate
    i = ki * state[S_PI_INTEGRAL]
    o = max(-out_lim, min(out_lim, p + i))
    state[S_PI_P], state[S_PI_I], state[S_PI_OUT] = p, i, o
    return o


@njit(cache=True, nogil=True)
def repeat_step(img, t, have_odo, ox, oy, oth, state, prm, seg, keys, key_col_energy,
                live, scores, profile, out):
    """RepeatController.step after the frame's encoding, while not finished: every
    number of the frame's record into ``out`` (the O_* indices). O_EVENT tells the
    caller when the route ended or was lost (it writes the message)."""
    route_m = seg[G_ROUTE_M]
    turn = seg[G_TURN]
    n = route_m.shape[0]
    max_shift = int(prm[C_MAX_SHIFT])
    if state[S_HAVE_PREV_T] == 0.0:
        dt = 0.0
    else:
        dt = max(0.0, t - state[S_PREV_T])
    state[S_HAVE_PREV_T], state[S_PREV_T] = 1.0, t
    # 1. odometry prediction
    k = segment_at(route_m, state[S_X])
    d_route = odometry_increment(state, seg, k, have_odo, ox, oy, oth)
    state[S_ODOM_M] += d_route
    predict(state, prm, d_route)
    s = state[S_X]
    sigma = math.sqrt(max(state[S_P], 0.0))
    # 2. matching
    half = min(max(3.0 * sigma, prm[C_WINDOW_MIN]), prm[C_WINDOW_MAX])
    lo = np.searchsorted(route_m, s - half, side="left")
    hi = np.searchsorted(route_m, s + half, side="right")
    k = segment_at(route_m, s)
    lo, hi = min(lo, k - 1), max(hi, k + 1)
    win_scores, win_profile = scores[:hi - lo], profile[:hi - lo]
    R.match_frame(img, int(prm[C_PATCH]), keys, key_col_energy, lo, hi, max_shift, live,
                  win_scores, win_profile)
    # 3. along-route correction
    along_update(state, prm, seg, win_profile, lo, out)
    # 4. heading
    s = state[S_X]
    k = segment_at(route_m, s)
    f = min(max((s - route_m[k - 1]) / max(route_m[k] - route_m[k - 1], 1e-9), 0.0), 1.0)
    ok_prev, yaw_prev, sc_prev, off_prev = yaw_to(win_scores, k - 1, lo, max_shift,
                                                 prm[C_LOST_SCORE], prm[C_FOCAL])
    ok_next, yaw_next, sc_next, _ = yaw_to(win_scores, k, lo, max_shift, prm[C_LOST_SCORE],
                                           prm[C_FOCAL])
    dth = seg[G_DTH, k]
    # the weighted mean of the estimates from either keyframe (Python's sum from 0)
    wsum = 0.0
    num = 0.0
    first = math.nan
    if ok_prev:
        w0, e0 = 1.0 - f, yaw_prev - f * dth
        wsum, num, first = wsum + w0, num + w0 * e0, e0
    if ok_next:
        w1, e1 = f, yaw_next + (1.0 - f) * dth
        wsum, num = wsum + w1, num + w1 * e1
        if not ok_prev:
            first = e1
    yaw_err = num / wsum if wsum > 1e-6 else first
    heading_score = 0.5 * (sc_prev + sc_next)
    lateral = lateral_update(state, prm, seg, k, d_route, yaw_err)
    heading_err = yaw_err
    is_turn = turn[k] != 0.0
    if prm[C_LATERAL] != 0.0 and math.isfinite(yaw_err) and not is_turn:
        aside = math.copysign(max(0.0, abs(lateral) - prm[C_DEADBAND]), lateral)
        extra = (prm[C_LAT_GAIN] - prm[C_PARALLAX]) * aside
        heading_err = yaw_err + max(-prm[C_LAT_MAX], min(prm[C_LAT_MAX], extra))
    if is_turn and prm[C_IN_TURNS] == 0.0:
        heading_err = math.nan
    if prm[C_HEADING] != 0.0 and math.isfinite(heading_err):
        correction = pi_update(state, prm, -heading_err, dt)
    else:
        correction = 0.0
        state[S_PI_P] = 0.0
    # 5. replay
    v_rep, w_rep = seg[G_V, k], seg[G_W, k]
    v, omega = v_rep, w_rep + correction
    mode = MODE_TURN if is_turn else MODE_DRIVE
    event = EVENT_NONE
    # 6. stops
    best = win_profile.max()
    if best >= prm[C_LOST_SCORE]:
        state[S_LOST_S] = 0.0
    elif not is_turn:
        state[S_LOST_S] += dt
    if state[S_X] >= prm[C_END_M] - prm[C_END_MARGIN]:
        mode, event = MODE_END, EVENT_ROUTE_END
    elif state[S_LOST_S] >= prm[C_LOST_AFTER]:
        mode, event = MODE_LOST, EVENT_LOST
    if event != EVENT_NONE:
        v = omega = 0.0
    out[O_MODE], out[O_EVENT], out[O_SEGMENT] = mode, event, k
    out[O_ALONG] = state[S_X]
    out[O_SIGMA] = math.sqrt(max(state[S_P], 0.0))
    out[O_ODOM], out[O_SCALE] = state[S_ODOM_M], state[S_X1]
    out[O_OFFSET], out[O_HEADING_SCORE] = off_prev, heading_score
    out[O_YAW_ERR], out[O_LATERAL], out[O_HEADING_ERR] = yaw_err, lateral, heading_err
    out[O_P_TERM], out[O_I_TERM] = state[S_PI_P], state[S_PI_I]
    out[O_V_REPLAY], out[O_W_REPLAY], out[O_V], out[O_OMEGA] = v_rep, w_rep, v, omega
    out[O_LOST_S], out[O_BEST] = state[S_LOST_S], best
    return n
