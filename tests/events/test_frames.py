"""Event frames against hand-built event lists: windows, cells, representations."""

import math

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.events.core import Events
from lowres_nav.events.frames import (EventFramer, FrameSpec, SlidingWindow, colour_frame,
                                      navigator_frame, polarity_counts, render, windows)

SENSOR = (64, 48)  # two sensor pixels per working cell each way


def ev(rows):
    """Events from (t_us, x, y, on) tuples."""
    t, x, y, on = zip(*rows) if rows else ((), (), (), ())
    return Events(np.array(t, np.int64), np.array(x, np.uint16), np.array(y, np.uint16),
                  np.array(on, bool))


def test_on_event_lands_in_its_window_and_cell():
    stream = ev([(10, 5, 7, True), (60_000, 40, 30, False), (120_000, 63, 47, True)])
    tiles = list(windows(stream, 50_000, t0_us=0))
    assert [t for t, _ in tiles] == [0, 50_000, 100_000]
    assert [len(w) for _, w in tiles] == [1, 1, 1]
    on, off = polarity_counts(tiles[0][1], SENSOR, (32, 24))
    assert on[7 // 2, 5 // 2] == 1 and on.sum() == 1 and off.sum() == 0
    on, off = polarity_counts(tiles[1][1], SENSOR, (32, 24))
    assert off[15, 20] == 1 and off.sum() == 1 and on.sum() == 0
    on, _ = polarity_counts(tiles[2][1], SENSOR, (32, 24))
    assert on[23, 31] == 1  # the last pixel maps to the last cell


def test_event_at_exactly_the_window_end_goes_to_the_next_window():
    dt = 50_000
    stream = ev([(0, 1, 1, True), (dt - 1, 2, 2, True), (dt, 3, 3, True), (2 * dt, 4, 4, False)])
    tiles = list(windows(stream, dt, t0_us=0))
    assert [len(w) for _, w in tiles] == [2, 1, 1]
    assert tiles[1][1].t.tolist() == [dt] and tiles[2][1].t.tolist() == [2 * dt]
    # the sliding window of the simulator cuts the same way: [t_end - dt, t_end)
    sw = SlidingWindow(dt)
    sw.add(stream)
    assert sw.window(dt).t.tolist() == [0, dt - 1]
    assert sw.window(2 * dt).t.tolist() == [dt]


def test_onoff_is_the_reference_frame_on_one_colour_off_another():
    spec = FrameSpec(representation="onoff")
    stream = ev([(1, 0, 0, True), (2, 10, 4, False), (3, 20, 8, True), (4, 20, 8, True),
                 (5, 20, 8, False)])
    img = render(stream, 50_000, spec, SENSOR)
    assert img.shape == (48, 64)
    assert img[0, 0] == 255 and img[4, 10] == 0 and img[8, 20] == 255  # majority ON
    assert (img == 128).sum() == img.size - 3
    rgb = colour_frame(stream, SENSOR)
    assert tuple(rgb[0, 0]) != tuple(rgb[4, 10]) and tuple(rgb[1, 1]) == (0, 0, 0)


def test_counts_and_signed_scale_with_the_98th_percentile():
    rows = [(k, 2 * c, 0, True) for c in range(32) for k in range(c % 4 + 1)]
    stream = ev(rows)
    counts = render(stream, 10, FrameSpec(representation="counts", min_scale=1.0), SENSOR,
                    (32, 24))
    c = np.array([c % 4 + 1 for c in range(32)], float)
    assert counts[0].tolist() == np.clip(np.round(255 * np.sqrt(c / 4.0)), 0, 255).tolist()
    assert counts[1:].max() == 0
    signed = render(ev([(1, 0, 0, True), (2, 2, 0, False)] * 4), 10,
                    FrameSpec(representation="signed", min_scale=1.0), SENSOR, (32, 24))
    assert signed[0, 0] == 255 and signed[0, 1] == 1 and signed[5, 5] == 128


def test_min_scale_keeps_a_few_noise_events_faint():
    img = render(ev([(1, 0, 0, True)]), 10, FrameSpec(representation="counts", min_scale=4.0),
                 SENSOR, (32, 24))
    assert img[0, 0] == round(255 * math.sqrt(1 / 4))


def test_time_surface_decays_with_age():
    spec = FrameSpec(representation="timesurface", window_s=0.03)
    img = render(ev([(0, 0, 0, True), (20_000, 4, 0, False), (29_999, 8, 0, True)]), 30_000,
                 spec, SENSOR, (32, 24))
    tau = 10_000.0
    assert img[0, 0] == round(255 * math.exp(-30_000 / tau))
    assert img[0, 2] == round(255 * math.exp(-10_000 / tau))
    assert img[0, 4] == round(255 * math.exp(-1 / tau)) and img[0, 1] == 0


def test_integrated_is_a_leaky_sum_of_polarities():
    spec = FrameSpec(representation="integrated", decay_s=0.1, contrast=0.25, min_scale_ln=0.25)
    framer = EventFramer(spec, SENSOR)
    # four ON events in the top-left cell (2 x 2 sensor pixels each): +0.25 ln on average
    framer.push(ev([(0, 0, 0, True), (0, 1, 0, True), (0, 0, 1, True), (0, 1, 1, True),
                    (0, 10, 10, False), (0, 11, 10, False), (0, 10, 11, False),
                    (0, 11, 11, False)]))
    img = framer.frame(0)
    assert img[0, 0] == 255 and img[5, 5] == 1 and img[12, 12] == 128  # 128 -+ 127
    # one decay time later the value is 1/e of it; the scale floor keeps it from stretching
    framer = EventFramer(FrameSpec(representation="integrated", decay_s=0.1,
                                   min_scale_ln=0.25), SENSOR)
    framer.push(ev([(0, x, y, True) for x in (0, 1) for y in (0, 1)]))
    assert framer.frame(100_000)[0, 0] == round(128 + 127 * math.exp(-1))


def test_area_binning_gives_the_sensor_size_frame():
    spec = FrameSpec(representation="counts", binning="area")
    img = navigator_frame(ev([(1, 63, 47, True)]), 10, spec, SENSOR)
    assert img.shape == (48, 64) and img[47, 63] > 0


def test_events_outside_the_sensor_are_refused():
    with pytest.raises(ValueError, match="outside"):
        polarity_counts(ev([(1, 64, 0, True)]), SENSOR)


@pytest.mark.parametrize("kw, match", [({"representation": "voxels"}, "representation"),
                                       ({"binning": "nearest"}, "binning"),
                                       ({"window_s": 0.0}, "window"),
                                       ({"decay_s": -1.0}, "decay_s")])
def test_bad_frame_specs_name_the_key(kw, match):
    with pytest.raises(InputError, match=match):
        FrameSpec(**kw).check()


def test_fixed_full_scale_and_window_framer_match_the_stateless_frame():
    framer = EventFramer(FrameSpec(representation="integrated", full_scale_ln=1.0), SENSOR)
    framer.push(ev([(0, x, y, True) for x in (0, 1) for y in (0, 1)]))  # +0.25 ln in cell 0
    assert framer.frame(0)[0, 0] == round(128 + 127 * 0.25)
    spec = FrameSpec(representation="counts")
    stream = ev([(k * 1000, k % 64, (3 * k) % 48, k % 3 == 0) for k in range(200)])
    framer = EventFramer(spec, SENSOR)
    framer.push(stream[:120])
    framer.push(stream[120:])
    assert (framer.frame(150_000) == render(stream.between(100_000, 150_000), 150_000, spec,
                                            SENSOR, (32, 24))).all()
    with pytest.raises(ValueError, match="EventFramer"):
        render(stream, 10, FrameSpec(representation="integrated"), SENSOR)


def test_an_event_file_plays_as_a_live_camera(tmp_path):
    from lowres_nav.events.io import write_events
    from lowres_nav.sources import EndOfStream, open_camera

    stream = ev([(k * 1000, k % 64, (3 * k) % 48, bool(k % 2)) for k in range(300)])
    write_events(tmp_path / "cam.npy", stream, 64, 48)
    cam = open_camera(str(tmp_path / "cam.npy"), 0.05)
    frames = []
    with pytest.raises(EndOfStream):
        while True:
            frames.append(cam.grab())
    cam.close()
    assert len(frames) == 299 // 50 + 1 and frames[0].shape == (24, 32)


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_released_scale_does_not_stretch_weak_edges_when_a_light_leaves(kernel):
    if kernel == "numba":
        pytest.importorskip("numba")
    light = [(0, x, y, True) for x in (0, 1) for y in (0, 1) for _ in range(10)]  # +2.5 ln
    edges = [(0, x, y, True) for x in range(20, 60, 2) for y in (30, 31) for _ in (0, 1, 2, 3)]
    # ^ 20 cells of +0.5 ln, under the light's 2.5 ln
    gone = [(10_000, x, y, False) for x in (0, 1) for y in (0, 1) for _ in range(10)]

    def frames(release_s):
        framer = EventFramer(FrameSpec(decay_s=100.0, scale_release_s=release_s), SENSOR,
                             kernel=kernel)
        framer.push(ev(light + edges))
        first = framer.frame(1)
        framer.push(ev(gone))  # the light has left the view: its cell is back to 0
        return first, framer.frame(20_000), framer.frame(20_000_000)

    first, after, later = frames(0.0)
    assert first[0, 0] == 255 and first[15, 10] < 170  # the light sets the scale
    assert after[15, 10] == 255  # at once, the weak edges are stretched to full white
    first, after, later = frames(5.0)
    assert first[0, 0] == 255
    assert after[15, 10] < 170 and after[0, 0] == 128  # the scale is still the light's
    assert later[15, 10] == 255  # ... and has come down to the edges' own after 20 s
