"""Event file readers and writers: every format, files made by third-party packages, bad input."""

import json

import numpy as np
import pytest

from lowres_nav.errors import InputError
from lowres_nav.events.core import Events
from lowres_nav.events.io import EventWriter, read_events, write_events

T = np.array([0, 1500, 1500, 40_000, 99_999], np.int64)
X = np.array([0, 10, 345, 7, 100], np.uint16)
Y = np.array([0, 20, 259, 3, 200], np.uint16)
ON = np.array([True, False, True, True, False])
EVENTS = Events(T, X, Y, ON)


def same(a: Events, b: Events) -> bool:
    return all((getattr(a, k) == getattr(b, k)).all() for k in ("t", "x", "y", "on"))


@pytest.mark.parametrize("suffix", [".npy", ".txt", ".h5", ".aedat4"])
def test_round_trip_through_every_format(tmp_path, suffix):
    if suffix == ".h5":
        pytest.importorskip("h5py")
    if suffix == ".aedat4":
        pytest.importorskip("dv_processing")
    path = tmp_path / f"ev{suffix}"
    info = write_events(path, EVENTS, 346, 260, meta={"note": "test"})
    assert info["events"] == 5
    got = read_events(path)
    # (text has no sensor size: the largest coordinate + 1, here the same)
    assert same(got.events, EVENTS) and got.sensor_size == (346, 260)


def test_streaming_writer_appends_chunks(tmp_path):
    with EventWriter(tmp_path / "s.npy", 346, 260) as w:
        w.add(EVENTS[:2])
        w.add(Events.empty())
        w.add(EVENTS[2:])
    got = read_events(tmp_path / "s.npy")
    assert same(got.events, EVENTS)
    assert json.loads((tmp_path / "s.json").read_text())["width"] == 346
    arr = np.load(tmp_path / "s.npy")  # plain numpy reads it: Prophesee's EventCD layout
    assert arr.dtype.names == ("x", "y", "p", "t") and arr["t"].tolist() == T.tolist()


def test_aedat4_written_by_dv_processing_is_read_by_the_aedat_decoder(tmp_path):
    dv = pytest.importorskip("dv_processing")
    pytest.importorskip("aedat")
    path = tmp_path / "dv.aedat4"
    writer = dv.io.MonoCameraWriter(str(path), dv.io.MonoCameraWriter.EventOnlyConfig(
        "DVXplorer_test", (640, 480)))
    store = dv.EventStore()
    for t, x, y, p in [(1000, 5, 6, True), (1010, 639, 479, False), (2000, 0, 0, True)]:
        store.push_back(t, x, y, p)
    writer.writeEvents(store)
    del writer
    got = read_events(path)
    assert got.format == "aedat4" and got.sensor_size == (640, 480)
    assert got.events.t.tolist() == [1000, 1010, 2000] and got.events.on.tolist() == [
        True, False, True] and got.events.x.tolist() == [5, 639, 0]


def test_dsec_style_h5_with_offset_and_uint32_times(tmp_path):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "dsec.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("events")
        g["x"] = np.array([1, 2, 3], np.uint16)
        g["y"] = np.array([4, 5, 6], np.uint16)
        g["t"] = np.array([0, 10, 20], np.uint32)
        g["p"] = np.array([1, 0, 1], np.uint8)
        f["t_offset"] = np.int64(5_000_000)
        f["ms_to_idx"] = np.zeros(1, np.uint64)
    got = read_events(path, sensor_size=(640, 480))
    assert got.events.t.tolist() == [5_000_000, 5_000_010, 5_000_020]
    assert got.events.on.tolist() == [True, False, True] and got.sensor_size == (640, 480)


def test_npy_layouts_structured_prophesee_and_plain_columns(tmp_path):
    cd = np.zeros(3, dtype=[("x", "<u2"), ("y", "<u2"), ("p", "<i2"), ("t", "<i8")])
    cd["x"], cd["y"], cd["p"], cd["t"] = [1, 2, 3], [1, 1, 1], [1, 0, 1], [5, 6, 7]
    np.save(tmp_path / "cd.npy", cd)
    got = read_events(tmp_path / "cd.npy", sensor_size=(304, 240))
    assert got.events.t.tolist() == [5, 6, 7] and got.sensor_size == (304, 240)
    cols = np.array([[0.001, 3, 4, 1], [0.002, 5, 6, -1]])  # t in s, polarity -1/+1
    np.save(tmp_path / "cols.npy", cols)
    got = read_events(tmp_path / "cols.npy")
    assert got.events.t.tolist() == [1000, 2000] and got.events.on.tolist() == [True, False]
    np.save(tmp_path / "bad.npy", np.zeros((3, 3)))
    with pytest.raises(InputError, match="N x 4"):
        read_events(tmp_path / "bad.npy")


def write_text(path, lines):
    path.write_text("# t x y p\n" + "\n".join(lines) + "\n")
    return path


def test_truncated_text_names_the_line(tmp_path):
    path = write_text(tmp_path / "cut.txt", ["0.1 1 2 1", "0.2 3 4 0", "0.3 5"])
    with pytest.raises(InputError, match=r"cut.txt: line 4: expected 4 numbers.*truncated"):
        read_events(path)
    path = write_text(tmp_path / "junk.txt", ["0.1 1 2 1", "0.2 x 4 0"])
    with pytest.raises(InputError, match=r"junk.txt: line 3: not numbers"):
        read_events(path)


def test_truncated_binary_files_are_clear_errors(tmp_path):
    write_events(tmp_path / "ok.npy", EVENTS, 346, 260)
    data = (tmp_path / "ok.npy").read_bytes()
    (tmp_path / "cut.npy").write_bytes(data[:-7])
    (tmp_path / "cut.json").write_text((tmp_path / "ok.json").read_text())
    with pytest.raises(InputError, match=r"cut.npy: not a readable .npy file"):
        read_events(tmp_path / "cut.npy")
    h5py = pytest.importorskip("h5py")
    write_events(tmp_path / "ok.h5", EVENTS, 346, 260)
    raw = (tmp_path / "ok.h5").read_bytes()
    (tmp_path / "cut.h5").write_bytes(raw[: len(raw) // 2])
    assert h5py  # the h5 reader is there
    with pytest.raises(InputError, match=r"cut.h5: "):
        read_events(tmp_path / "cut.h5")


@pytest.mark.parametrize("lines, match", [
    (["0.1 1 2 1", "0.05 3 4 0", "0.2 1 1 1"], r"line 3: timestamp 50000 us is earlier"),
    (["-0.1 1 2 1", "0.05 3 4 0"], r"line 2: negative timestamp"),
    (["0.1 1 2 1", "0.2 -3 4 0"], r"line 3: negative coordinate"),
    (["0.1 1 2 1", "0.2 3 4 7"], r"line 3: polarity must be"),
    (["0.1 1 2 1", "0.2 1.5 4 1"], r"line 3: coordinates must be whole pixels"),
])
def test_bad_records_are_named(tmp_path, lines, match):
    with pytest.raises(InputError, match=match):
        read_events(write_text(tmp_path / "bad.txt", lines))


def test_outside_the_sensor_is_an_error_or_dropped_and_counted(tmp_path):
    ev = Events(np.array([1, 2, 3, 4], np.int64), np.array([1, 400, 2, 3], np.uint16),
                np.array([1, 1, 300, 3], np.uint16), np.array([True] * 4))
    np.save(tmp_path / "o.npy", np.rec.fromarrays([ev.x, ev.y, ev.on.astype(np.int16), ev.t],
                                                  names="x,y,p,t"))
    (tmp_path / "o.json").write_text(json.dumps({"width": 346, "height": 260}))
    with pytest.raises(InputError, match=r"o.npy: event 2: x=400 y=1 is outside the 346x260"):
        read_events(tmp_path / "o.npy")
    got = read_events(tmp_path / "o.npy", bad="drop")
    assert got.dropped == {"outside the sensor": 2} and got.events.t.tolist() == [1, 4]


def test_unsorted_and_negative_dropped_and_counted(tmp_path):
    path = write_text(tmp_path / "mixed.txt", ["0.1 1 2 1", "0.05 3 4 0", "-1 1 1 1",
                                               "0.2 5 5 0", "0.15 6 6 1", "0.3 7 7 1"])
    got = read_events(path, bad="drop")
    assert got.dropped == {"negative time": 1, "out of order": 2}
    assert got.events.t.tolist() == [100_000, 200_000, 300_000]
    with pytest.raises(InputError, match="bad-event policy"):
        read_events(path, bad="sort")


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(InputError, match="no such event file"):
        read_events(tmp_path / "none.npy")
    (tmp_path / "x.bin").write_bytes(b"1234")
    with pytest.raises(InputError, match="not an event file"):
        read_events(tmp_path / "x.bin")


def test_aedat4_falls_back_to_dv_processing_without_the_aedat_decoder(tmp_path, monkeypatch):
    pytest.importorskip("dv_processing")
    write_events(tmp_path / "w.aedat4", EVENTS, 346, 260)
    monkeypatch.setitem(__import__("sys").modules, "aedat", None)  # import aedat fails
    got = read_events(tmp_path / "w.aedat4")
    assert same(got.events, EVENTS) and got.sensor_size == (346, 260)


# --- the bad-input list in every binary format, each error naming the file -------
def _structured(path, t, x, y, p, size=(346, 260)):
    np.save(path, np.rec.fromarrays([np.asarray(x, np.uint16), np.asarray(y, np.uint16),
                                     np.asarray(p, np.int16), np.asarray(t, np.int64)],
                                    names="x,y,p,t"))
    path.with_suffix(".json").write_text(json.dumps({"width": size[0], "height": size[1]}))
    return path


@pytest.mark.parametrize("t, match", [
    ([10, 20, 15, 30], r"u.npy: event 3: timestamp 15 us is earlier"),
    ([10, -5, 20, 30], r"u.npy: event 2: negative timestamp"),
])
def test_npy_unsorted_or_negative_times_name_the_file_and_event(tmp_path, t, match):
    path = _structured(tmp_path / "u.npy", t, [1, 2, 3, 4], [1, 1, 1, 1], [1, 0, 1, 0])
    with pytest.raises(InputError, match=match):
        read_events(path)
    got = read_events(path, bad="drop")
    assert sum(got.dropped.values()) == 1 and len(got.events) == 3
    assert np.all(np.diff(got.events.t) >= 0) and got.events.t.min() >= 0


def test_h5_records_are_checked_like_the_others(tmp_path):
    h5py = pytest.importorskip("h5py")
    path = tmp_path / "d.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("events")
        g["x"] = np.array([1, 2, 500, 4], np.uint16)
        g["y"] = np.array([1, 1, 1, 1], np.uint16)
        g["t"] = np.array([10, 20, 30, 40], np.int64)
        g["p"] = np.array([1, 0, 1, 0], np.uint8)
        f.attrs["width"], f.attrs["height"] = 346, 260
    with pytest.raises(InputError, match=r"d.h5: event 3: x=500 y=1 is outside the 346x260"):
        read_events(path)
    assert read_events(path, bad="drop").dropped == {"outside the sensor": 1}


def test_text_outside_a_given_sensor_size_names_file_and_line(tmp_path):
    path = write_text(tmp_path / "big.txt", ["0.1 1 2 1", "0.2 130 4 0"])
    with pytest.raises(InputError, match=r"big.txt: line 3: x=130 y=4 is outside the 128x128"):
        read_events(path, sensor_size=(128, 128))
    assert read_events(path).sensor_size == (131, 5)  # no size given: the largest + 1


def test_truncated_aedat4_is_a_clear_error(tmp_path):
    dv = pytest.importorskip("dv_processing")
    path = tmp_path / "full.aedat4"
    writer = dv.io.MonoCameraWriter(str(path), dv.io.MonoCameraWriter.EventOnlyConfig(
        "DVXplorer_test", (640, 480)))
    for k in range(20):
        store = dv.EventStore()
        for i in range(500):
            store.push_back(1000 * k + i, (7 * i) % 640, (3 * i) % 480, bool(i % 2))
        writer.writeEvents(store)
    del writer
    raw = path.read_bytes()
    assert len(read_events(path).events) == 10_000
    for frac in (0.5, 0.99):  # cut mid-file and inside the last packet
        cut = tmp_path / "cut.aedat4"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.raises(InputError, match=r"cut.aedat4: not a readable AEDAT4 file"):
            read_events(cut)
