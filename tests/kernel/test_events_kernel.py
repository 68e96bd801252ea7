"""The compiled event framer (lowres_nav.kernel._events_jit, EventFramer(kernel="numba"))
against the framer's numpy path: the integrated state and every frame are equal (``==``)
on hand-built event lists (window edges, empty and single-event pushes, the sensor's
corners, a fixed full scale, sensor-size grids), on random streams and on a real
recording."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lowres_nav.events.core import Events
from lowres_nav.events.frames import EventFramer, FrameSpec

from ..conftest import shared_data_or_skip

pytest.importorskip("numba", reason="numba is not installed (the [fast] extra): "
                                    "the compiled framer cannot be tested")


def _events(t, x, y, on) -> Events:
    return Events(np.asarray(t, np.int64), np.asarray(x, np.uint16), np.asarray(y, np.uint16),
                  np.asarray(on, bool))


def _both(spec, sensor):
    return (EventFramer(spec, sensor, kernel="numpy"), EventFramer(spec, sensor, kernel="numba"))


def _run(spec, sensor, chunks, ends):
    """Push each chunk into both framers and take the frame at its end: assert equal."""
    ref, fast = _both(spec, sensor)
    assert (ref.kernel, fast.kernel) == ("numpy", "numba")
    for chunk, end in zip(chunks, ends):
        ref.push(chunk)
        fast.push(chunk)
        assert np.array_equal(ref._state, fast._state)
        assert ref._state_t == fast._state_t
        a, b = ref.frame(end), fast.frame(end)
        assert a.dtype == b.dtype == np.uint8 and a.shape == b.shape
        assert np.array_equal(a, b), end
    return ref, fast


def test_frame_before_any_event_is_mid_grey():
    ref, fast = _both(FrameSpec(), (128, 128))
    assert np.array_equal(ref.frame(1000), fast.frame(1000))
    assert (fast.frame(1000) == 128).all()


def test_hand_built_lists_and_window_edges():
    sensor = (128, 96)
    t_end = 33_333
    chunks = [
        _events([0], [0], [0], [True]),  # one ON event in the top-left corner
        _events([], [], [], []),  # an empty push
        _events([t_end, t_end], [127, 127], [95, 95], [False, False]),  # at the boundary,
        # in the bottom-right corner
        _events([40_000, 40_000, 40_001], [3, 4, 5], [3, 3, 3], [True, False, True]),
        _events(np.arange(50_000, 60_000, 10), np.arange(1000) % 128,
                np.arange(1000) % 96, np.arange(1000) % 3 == 0),
    ]
    ends = [t_end, t_end, t_end, 66_666, 66_666]  # frames at, and after, the last event
    _run(FrameSpec(), sensor, chunks, ends)
    _run(FrameSpec(full_scale_ln=0.5), sensor, chunks, ends)  # a fixed full scale
    _run(FrameSpec(binning="area"), sensor, chunks, ends)  # the sensor's own grid
    _run(FrameSpec(size=(7, 5), decay_s=0.01, contrast=0.6), sensor, chunks, ends)


def test_event_outside_the_sensor_is_an_error_and_changes_nothing():
    fast = EventFramer(FrameSpec(), (64, 48), kernel="numba")
    fast.push(_events([0, 1], [1, 2], [1, 2], [True, True]))
    before = fast._state.copy()
    with pytest.raises(ValueError, match="outside the 64x48 sensor"):
        fast.push(_events([5, 6], [3, 64], [3, 0], [True, False]))
    assert np.array_equal(fast._state, before)


def test_window_representations_stay_numpy():
    framer = EventFramer(FrameSpec(representation="onoff"), (64, 48), kernel="numba")
    assert framer.kernel == "numpy"


@st.composite
def streams(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    sw, sh = draw(st.sampled_from([(32, 24), (128, 128), (346, 260), (640, 480)]))
    n_chunks = draw(st.integers(1, 6))
    period = draw(st.sampled_from([1, 1000, 33_333]))
    chunks, ends, t = [], [], 0
    for _ in range(n_chunks):
        n = int(rng.integers(0, 400))
        ts = np.sort(rng.integers(t, t + period, n))
        chunks.append(_events(ts, rng.integers(0, sw, n), rng.integers(0, sh, n),
                              rng.random(n) < 0.5))
        t += period
        ends.append(t + int(rng.integers(0, 2)) * period)  # at or after the window's end
    return (sw, sh), chunks, ends


@settings(max_examples=40, deadline=None)
@given(stream=streams(), binning=st.sampled_from(["bin", "area"]))
def test_random_streams(stream, binning):
    sensor, chunks, ends = stream
    _run(FrameSpec(binning=binning), sensor, chunks, ends)


def test_real_recording():
    from lowres_nav.events.io import read_events

    folder = shared_data_or_skip("events_dvs128_building")
    rec = read_events(folder / "building_events.txt")
    ev = rec.events
    period = 33_333
    t0 = int(ev.t[0])
    n = (int(ev.t[-1]) - t0) // period
    cuts = np.searchsorted(ev.t, t0 + period * np.arange(n + 1))
    chunks = [ev[cuts[k]:cuts[k + 1]] for k in range(n)]
    _run(FrameSpec(), rec.sensor_size, chunks, [t0 + period * (k + 1) for k in range(n)])


def test_profile_times_both_event_paths_in_one_run():
    from lowres_nav.profile import run_events_profile

    folder = shared_data_or_skip("events_dvs128_building")
    r = run_events_profile(folder / "building_events.txt", frames=30)
    assert r["kernel"] == "numba"
    ref = r["numpy_path"]
    assert ref["event_path"]["median_us"] >= ref["event_framing"]["median_us"] > 0
    assert np.isfinite(ref["ratio_to_kernel"])
    assert "numpy_path" not in run_events_profile(folder / "building_events.txt", frames=12,
                                                  kernel="numpy")
