"""`lowres-nav profile` runs and prints a complete table (no timing assertions)."""

import json

import pytest

from lowres_nav import kernel
from lowres_nav.cli import main
from lowres_nav.navigator import KERNEL_STAGES, STEP_STAGES
from lowres_nav.profile import COMMAND_STAGE

from .conftest import SHARED_DATA

PATHS = [("numpy", STEP_STAGES)] + ([("numba", KERNEL_STAGES)] if kernel.numba_available()
                                    else [])


@pytest.mark.parametrize("path,stages", PATHS, ids=[p for p, _ in PATHS])
def test_profile_table_is_complete(tmp_path, capsys, path, stages):
    out = tmp_path / "p.json"
    assert main(["profile", "--frames", "60", "--source", "sim:straight", "--kernel", path,
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for stage in stages + (COMMAND_STAGE,):
        assert stage in text
    for words in ("total (no stage timers)", "total (stage timers on)", "frames per second",
                  "CPU share at 30 Hz", "step / floor", "stage timers change",
                  f"percepts on the {path} path"):
        assert words in text
    data = json.loads(out.read_text())
    assert data["kernel"] == path
    assert [s["stage"] for s in data["stages"]] == list(stages + (COMMAND_STAGE,))
    assert all(s["median_us"] > 0 for s in data["stages"])
    assert data["total"]["median_us"] > 0 and data["fps_one_core"] > 0
    # on the kernel path the numpy path is timed in the same blocks
    assert ("numpy_path" in data) == (path == "numba")
    assert ("numpy / kernel" in text) == (path == "numba")


def test_profile_default_source_and_bad_size(capsys):
    assert main(["profile", "--frames", "12", "--size", "160x120"]) == 0
    assert "160x120" in capsys.readouterr().out
    assert main(["profile", "--size", "big"]) == 2
    assert "--size" in capsys.readouterr().err


def test_profile_kernel_numba_without_numba(monkeypatch, capsys):
    monkeypatch.setattr(kernel, "numba_available", lambda: False)
    assert main(["profile", "--frames", "12", "--kernel", "numba"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("lowres-nav: error: kernel 'numba' needs numba")


def test_profile_event_path(tmp_path, capsys):
    path = SHARED_DATA / "events_dvs128_building" / "building_events.txt"
    if not path.is_file():
        pytest.skip(f"shared event recording {path} is absent (only CI and developers have it)")
    out = tmp_path / "e.json"
    assert main(["profile", "--events", str(path), "--frames", "30", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    for words in ("events -> frame (EventFramer)", "navigator step", "event path (both)",
                  "event path / floor", "frames per second"):
        assert words in text
    data = json.loads(out.read_text())
    assert data["sensor"] == "128x128" and data["events_per_frame"] > 100
    assert data["event_path"]["median_us"] >= data["event_framing"]["median_us"] > 0
    assert main(["profile", "--events", str(tmp_path / "none.txt")]) == 2
