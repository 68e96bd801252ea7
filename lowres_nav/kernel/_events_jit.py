"""The compiled event framer: the ``integrated`` representation of
:class:`lowres_nav.events.frames.EventFramer` (the navigator's default event frame).

Mirrors (``tests/kernel/test_events_kernel.py`` checks them against the framer's numpy
path):

* :func:`push_integrated` -- ``EventFramer.push``: each event's signed weight (its
  decay from ``np.exp``, as the reference computes it) summed per cell in event order
  into a zeroed scratch (as ``np.bincount`` does), then added to the decayed state:
  equal.
* :func:`integrated_frame` -- ``EventFramer.frame``: the 98th percentile of the non-zero
  magnitudes with numpy's default (linear) interpolation, written out step by step, and
  the same float64 expression for the grey levels, so the frame is equal for equal
  states.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _jit  # noqa: F401  (sets numba's cache folder when the install is read-only)


@njit(cache=True, nogil=True)
def push_integrated(state, leak, scratch, decay, x, y, on, contrast, sw, sh, w, h):
    """``state`` (flat (w*h,) float64) times ``leak`` (its decay since the last push), plus
    the events (x/y uint16 px, on bool) on a
    ``w`` x ``h`` grid over a ``sw`` x ``sh`` sensor, each weighted by ``+-contrast *
    decay`` (``decay``: each event's exp(-(t_new - t) / tau), from numpy as the
    reference computes it). ``scratch``: (w*h,) float64. Returns -1, or the index of the
    first event outside the sensor (the state is then left as it was)."""
    scratch[:] = 0.0
    # each sensor column's and row's cell (the reference's (x * w) // sw), looked up: no
    # integer division per event
    col = np.empty(sw, np.int64)
    for c in range(sw):
        col[c] = (c * w) // sw
    row = np.empty(sh, np.int64)
    for r in range(sh):
        row[r] = ((r * h) // sh) * w
    for i in range(x.shape[0]):
        xi, yi = np.int64(x[i]), np.int64(y[i])
        if xi >= sw or yi >= sh:
            return i
        wgt = decay[i] * (contrast if on[i] else -contrast)
        scratch[row[yi] + col[xi]] += wgt
    for i in range(state.shape[0]):
        state[i] = state[i] * leak + scratch[i]
    return -1


@njit(cache=True, nogil=True)
def percentile98(values):
    """np.percentile(values, 98.0) (method 'linear') of a 1-d float64 array, n >= 1."""
    a = np.sort(values)
    n = a.shape[0]
    virtual = (n - 1) * 0.98
    if virtual >= n - 1:
        return a[n - 1]
    lo = int(math.floor(virtual))
    gamma = virtual - lo
    prev, nxt = a[lo], a[lo + 1]
    diff = nxt - prev
    if gamma >= 0.5:
        return nxt - diff * (1.0 - gamma)
    return prev + diff * gamma


@njit(cache=True, nogil=True)
def integrated_frame(state, per_cell, decay, full_scale, min_scale, out):
    """``out`` (flat uint8) = the grey frame of ``state`` / ``per_cell``, times ``decay``
    (the leak since the last event; 1.0: none), full scale ``full_scale`` ln units or,
    when 0, the 98th percentile of the non-zero magnitudes (at least ``min_scale``)."""
    n = state.shape[0]
    value = np.empty(n)
    for i in range(n):
        v = state[i] / per_cell
        if decay != 1.0:
            v = v * decay
        value[i] = v
    if full_scale > 0.0:
        scale = full_scale
    else:
        nz = np.empty(n)
        k = 0
        for i in range(n):
            if value[i] != 0.0:
                nz[k] = abs(value[i])
                k += 1
        p = percentile98(nz[:k]) if k else 0.0
        scale = p if p > min_scale else min_scale
    for i in range(n):
        g = 128.0 + 127.0 * value[i] / scale + 0.5
        g = 0.0 if g < 0.0 else (255.0 if g > 255.0 else g)
        out[i] = np.uint8(g)
