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


class _FakeSched:
    """Stands in for os.sched_* (the tests never ask for SCHED_FIFO): records the calls;
    ``deny`` makes SCHED_FIFO a PermissionError, as for a user without CAP_SYS_NICE."""

    def __init__(self, monkeypatch, deny: bool):
        import os

        self.calls, self.deny = [], deny
        self.affinity = {0, 1}
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(self.affinity))
        monkeypatch.setattr(os, "sched_setaffinity", self._set_affinity)
        monkeypatch.setattr(os, "sched_getscheduler", lambda pid: os.SCHED_OTHER)
        monkeypatch.setattr(os, "sched_getparam", lambda pid: os.sched_param(0))
        monkeypatch.setattr(os, "sched_setscheduler", self._set_scheduler)

    def _set_affinity(self, pid, cpus):
        self.calls.append(("affinity", set(cpus)))

    def _set_scheduler(self, pid, policy, param):
        import os

        if self.deny and policy == os.SCHED_FIFO:
            raise PermissionError(1, "Operation not permitted")
        self.calls.append(("scheduler", policy, param.sched_priority))


@pytest.mark.parametrize("deny", [False, True], ids=["fifo-granted", "fifo-denied"])
def test_realtime_conditions_are_set_and_restored(monkeypatch, deny):
    import gc
    import os

    from lowres_nav.profile import REALTIME_PRIORITY, timing_conditions

    fake = _FakeSched(monkeypatch, deny)
    notes = []
    gc.unfreeze()  # (an in-process `run` earlier in the session froze its objects)
    with timing_conditions(True, warn=notes.append) as (info, pause):
        assert not gc.isenabled() and gc.get_freeze_count() > 0  # frozen and off
        assert info["cpu"] == 1 and fake.calls[0] == ("affinity", {1})
        assert info["host_jitter"]["gaps_per_s"] >= 0.0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.freeze()  # a freeze made before (as `run` makes after its warm-up) stays
    frozen = gc.get_freeze_count()
    with timing_conditions(True, warn=notes.append):
        pass
    assert gc.isenabled() and gc.get_freeze_count() >= frozen > 0
    gc.unfreeze()
    notes = notes[:len(notes) // 2]
    assert fake.calls[-1] == ("affinity", {0, 1})  # restored
    if deny:
        assert info["policy"] == "SCHED_OTHER"
        assert notes == ["lowres-nav profile: SCHED_FIFO not permitted (needs root or "
                         "CAP_SYS_NICE): timing with normal scheduling"]
    else:
        assert info["policy"] == f"SCHED_FIFO priority {REALTIME_PRIORITY}" and not notes
        assert ("scheduler", os.SCHED_FIFO, REALTIME_PRIORITY) in fake.calls
        assert fake.calls[-2] == ("scheduler", os.SCHED_OTHER, 0)  # back to normal
    assert info["load_average_after"]


def test_without_realtime_nothing_changes(monkeypatch):
    import gc

    from lowres_nav.profile import timing_conditions

    fake = _FakeSched(monkeypatch, deny=False)
    with timing_conditions(False) as (info, pause):
        assert gc.isenabled()
        pause()
    assert fake.calls == [] and info["policy"] == "SCHED_OTHER" and not info["realtime"]


def test_profile_realtime_cli_reports_tails(monkeypatch, capsys, tmp_path):
    _FakeSched(monkeypatch, deny=True)
    out = tmp_path / "rt.json"
    assert main(["profile", "--frames", "12", "--realtime", "--json", str(out)]) == 0
    cap = capsys.readouterr()
    assert "lowres-nav profile: SCHED_FIFO not permitted" in cap.err
    for words in ("tails (target p99 <= 2 x median)", "p99.9 us", "step + command encoding",
                  "timing: --realtime: CPU 1, SCHED_OTHER", "host jitter", "load average"):
        assert words in cap.out
    data = json.loads(out.read_text())
    for key in ("total", "floor_gray_resize"):
        d = data[key]
        assert d["median_us"] <= d["p99_us"] <= d["p999_us"] <= d["max_us"]
    assert data["timing"]["realtime"] and data["timing"]["cpu"] == 1
