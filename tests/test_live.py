"""The live loop (lowres_nav.live): scheduling, every safety exit, and end-to-end runs.

In-process tests use a fake clock and a synchronous fake camera, so they are
deterministic; the cross-process tests drive ``lowres-nav run`` against a
pymavlink peer on 127.0.0.1 and against the firmware emulator serving
socketcand on 127.0.0.1, with an audit hook in both processes that records
every socket address they use.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pytest

from firmware_bridge import BaseError, RecordBase, open_base
from firmware_bridge import odrive as od
from firmware_bridge.emulator import Emulator
from lowres_nav.live import EXIT_FAULT, BasePose, CameraThread, CapturedFrame, LiveLoop

from .firmware_bridge.fb_helpers import (BusTap, EmulatorProcess, FakeClock, FlakyBus, MavPeer,
                                         NetAudit, wait_for)

REPO = Path(__file__).resolve().parents[1]


@dataclass
class Rec:
    v: float
    omega: float
    mode: str = "centering"


class FakeCamera:
    """Synchronous camera: trigger() captures a frame at once, until ``frames`` are used up.

    After that it either ends (``finite``) or goes quiet, and ``lost`` reports it
    after ``timeout`` s of the injected clock.
    """

    def __init__(self, clock, frames=10**9, timeout=0.3, finite=False):
        self.clock = clock
        self.left = frames
        self.timeout = timeout
        self.finite = finite
        self.ended = False
        self.seq = 0
        self.latest = None
        self.last_t = clock()

    def trigger(self):
        if self.left > 0:
            self.left -= 1
            self.seq += 1
            self.last_t = self.clock()
            self.latest = CapturedFrame(self.seq, self.last_t, np.zeros((24, 32), np.uint8))
        elif self.finite:
            self.ended = True

    def poll(self, after_seq=0):
        f = self.latest
        return f if f is not None and f.seq > after_seq else None

    def lost(self, now=None):
        now = self.clock() if now is None else now
        if not self.ended and now - self.last_t > self.timeout:
            return f"camera lost: no new frame for {now - self.last_t:.2f} s"
        return None


class ScriptNav:
    """Navigator stand-in: constant command; ``hook(i)`` runs inside step i."""

    def __init__(self, clock, v=0.3, omega=0.1, work=0.005, hook=None):
        self.clock, self.v, self.omega, self.work, self.hook = clock, v, omega, work, hook
        self.calls = []

    def step(self, img, t):
        i = len(self.calls)
        self.calls.append((self.clock(), t))
        self.clock.advance(self.work)
        if self.hook:
            out = self.hook(i)
            if out is not None:
                return out
        return Rec(self.v, self.omega)


def make_loop(clock, nav, camera, base, **kw):
    kw.setdefault("rate_hz", 30.0)
    kw.setdefault("stall_s", None)
    return LiveLoop(nav, camera, base, clock=clock, wait=clock.advance, **kw)


def assert_stopped_last(base: RecordBase):
    kinds = [h.kind for h in base.history]
    assert kinds[0] == "stop", "a stop goes out at start"
    assert kinds[-1] == "stop", "a stop goes out at the end"
    last_send = max((i for i, k in enumerate(kinds) if k == "send"), default=-1)
    assert all(h.v == 0.0 and h.omega == 0.0 for h in base.history[last_send + 1:])


# -- scheduling ---------------------------------------------------------------------

def test_absolute_deadlines_overruns_and_skipped_slots():
    clock = FakeClock(0.0)
    period = 1 / 30

    def hook(i):  # most steps take 5 ms; step 10 takes 50 ms (late), step 20 takes 120 ms
        clock.advance({10: 0.045, 20: 0.115}.get(i, 0.0))

    nav = ScriptNav(clock, hook=hook)
    base = RecordBase(clock=clock)
    res = make_loop(clock, nav, FakeCamera(clock), base, duration=2.0).run()
    assert res.exit_code == 0 and res.kind == "duration"
    # step 10 ends 16.7 ms after the next deadline: one overrun, the next iteration starts at
    # once; step 20 ends 86.7 ms late: two whole slots are skipped, then it starts at once
    assert res.overruns == 2 and res.missed_slots == 2
    assert res.iterations == 60 - 2 and res.frames == res.iterations - 1
    starts = np.array([c for c, _ in nav.calls])
    slots = starts / period
    late = {11, 21}  # the iterations right after an overrun
    on_grid = [i for i in range(len(slots)) if i not in late]
    assert np.allclose(slots[on_grid], np.round(slots[on_grid]), atol=1e-6)
    assert starts[11] == pytest.approx(starts[10] + 0.050)
    assert starts[21] == pytest.approx(starts[20] + 0.120)
    # lateness never accumulates: after each overrun the loop is back on the original grid
    assert round(slots[12]) == round(slots[10]) + 2
    assert round(slots[22]) == round(slots[20]) + 4
    assert round(slots[-1]) == 59
    assert_stopped_last(base)


def test_nan_and_huge_commands_never_leave_the_process():
    clock = FakeClock()
    cmds = {2: Rec(math.nan, 0.1), 3: Rec(0.2, math.inf), 4: Rec(50.0, -9.0)}
    nav = ScriptNav(clock, hook=lambda i: cmds.get(i))
    base = RecordBase(clock=clock)
    res = make_loop(clock, nav, FakeCamera(clock), base, duration=0.5).run()
    assert res.exit_code == 0
    for h in base.history:
        assert math.isfinite(h.v) and math.isfinite(h.omega)
        assert abs(h.v) <= base.drive.max_v and abs(h.omega) <= base.drive.max_omega
    assert base.safety.non_finite >= 2 and base.safety.clamped >= 1


# -- faults: each ends in a stop and exit 3 with a one-line reason -----------------------

def test_camera_returns_nothing_mid_run():
    clock = FakeClock()
    base = RecordBase(clock=clock)
    res = make_loop(clock, ScriptNav(clock), FakeCamera(clock, frames=10, timeout=0.3), base,
                    duration=10).run()
    assert res.exit_code == EXIT_FAULT and res.kind == "fault"
    assert res.reason.startswith("camera lost: no new frame for 0.3")
    assert res.frames == 10
    assert_stopped_last(base)


def test_base_send_raises():
    clock = FakeClock()

    class FailingBase(RecordBase):
        def _send_raw(self, v, omega):
            if self.safety.commands == 6:
                raise BaseError("CAN send failed on can0: Transmit buffer full")
            super()._send_raw(v, omega)

    base = FailingBase(clock=clock)
    res = make_loop(clock, ScriptNav(clock), FakeCamera(clock), base, duration=10).run()
    assert res.exit_code == EXIT_FAULT
    assert res.reason == "base send failed: CAN send failed on can0: Transmit buffer full"
    assert "\n" not in res.reason
    assert_stopped_last(base)


def test_base_link_lost():
    clock = FakeClock()

    class FlakyLink(RecordBase):
        fault = None

        def healthy(self):
            if self.safety.commands >= 8:
                self.fault = "no heartbeat from ODrive node 0 (left wheel) for 0.51 s"
            return self.fault is None

    base = FlakyLink(clock=clock)
    res = make_loop(clock, ScriptNav(clock), FakeCamera(clock), base, duration=10).run()
    assert res.exit_code == EXIT_FAULT
    assert res.reason == "base link lost: no heartbeat from ODrive node 0 (left wheel) for 0.51 s"
    assert_stopped_last(base)


def test_loop_stall_trips_the_watchdog_while_the_loop_is_stuck():
    clock = FakeClock()
    base = RecordBase(clock=clock)
    stuck_history = []

    def hook(i):
        if i == 5:
            clock.advance(2.0)  # the navigator hangs for 2 s (of the fake clock) ...
            assert loop.watchdog.expired.wait(10.0)  # ... and the watchdog stops the base meanwhile
            stuck_history.extend(base.history)

    loop = make_loop(clock, ScriptNav(clock, hook=hook), FakeCamera(clock), base, duration=10,
                     stall_s=0.5)
    loop.watchdog.poll = 0.002
    res = loop.run()
    assert res.exit_code == EXIT_FAULT
    assert res.reason.startswith("loop stalled: no iteration for 2.0")
    assert stuck_history[-1].kind == "stop"  # sent by the watchdog thread during the stall
    assert base.history[len(stuck_history) - 1:] and all(
        h.kind == "stop" for h in base.history[len(stuck_history) - 1:])  # nothing moved after
    assert_stopped_last(base)


def test_navigator_exception():
    clock = FakeClock()

    def hook(i):
        if i == 3:
            raise RuntimeError("boom")

    base = RecordBase(clock=clock)
    res = make_loop(clock, ScriptNav(clock, hook=hook), FakeCamera(clock), base, duration=10).run()
    assert res.exit_code == EXIT_FAULT
    assert res.reason == "navigator failed on frame 3: RuntimeError: boom"
    assert "RuntimeError: boom" in res.extra["traceback"]
    assert_stopped_last(base)


def test_signal_stops_the_loop():
    clock = FakeClock()
    stop = threading.Event()

    def hook(i):
        if i == 4:
            stop.signum = signal.SIGTERM
            stop.set()

    base = RecordBase(clock=clock)
    res = make_loop(clock, ScriptNav(clock, hook=hook), FakeCamera(clock), base, duration=10,
                    stop_event=stop).run()
    assert (res.exit_code, res.kind, res.reason) == (143, "signal", "stopped by SIGTERM")
    assert_stopped_last(base)


def test_finite_camera_end_is_a_normal_end():
    clock = FakeClock()
    base = RecordBase(clock=clock)
    res = make_loop(clock, ScriptNav(clock), FakeCamera(clock, frames=7, finite=True), base).run()
    assert (res.exit_code, res.kind, res.frames) == (0, "camera_end", 7)
    assert_stopped_last(base)


# -- faults on the wire: an ODrive base and the emulator on a virtual CAN bus -------------

def _odrive_frames(tap):
    out = []
    for m in tap.frames:
        node, cmd = od.split_id(m.arbitration_id)
        if cmd == od.Cmd.SET_INPUT_VEL:
            out.append(("vel", node, od.decode_set_input_vel(m.data)[0]))
        elif cmd == od.Cmd.SET_AXIS_STATE:
            out.append(("state", node, od.decode_set_axis_state(m.data)))
    return out


@pytest.mark.parametrize("fault", ["heartbeat_stops", "send_raises"])
def test_can_faults_end_with_zero_velocity_on_the_wire(fault, request):
    channel = f"live-{request.node.name}"
    fw_bus = can.Bus(interface="virtual", channel=channel)
    tap = BusTap(channel)
    emu = Emulator(fw_bus, "odrive").start()
    spec = f"can:virtual:{channel}?protocol=odrive&timeout=0.5"
    if fault == "send_raises":
        flaky = FlakyBus(channel, fail_at=40)  # one transient failure, mid-run
        base = open_base(spec, bus=flaky)
    else:
        flaky = None
        base = open_base(spec)
    clock = time.monotonic
    try:
        assert wait_for(lambda: base.ready), base.fault

        class Nav:
            n = 0

            def step(self, img, t):
                self.n += 1
                if fault == "heartbeat_stops" and self.n == 10:
                    emu.stop()  # the firmware goes silent
                return Rec(0.4, 0.2)

        class Cam:
            ended = False

            def poll(self, after):
                return CapturedFrame(after + 1, clock(), np.zeros((24, 32), np.uint8))

            def lost(self, now=None):
                return None

        res = LiveLoop(Nav(), Cam(), base, rate_hz=50, duration=20, stall_s=None).run()
    finally:
        base.close()
        emu.stop()
    wait_for(lambda: False, timeout=0.1)  # let the tap drain the last frames
    tap.close()
    fw_bus.shutdown()
    if flaky is not None:
        flaky.shutdown()
    assert res.exit_code == EXIT_FAULT
    if fault == "heartbeat_stops":
        assert res.reason.startswith("base link lost: no heartbeat from ODrive node 0")
    else:
        assert res.reason == ("base send failed: CAN send failed on "
                              f"{channel}: CanOperationError: Transmit buffer full")
    frames = _odrive_frames(tap)
    vels = [f for f in frames if f[0] == "vel"]
    assert any(v != 0.0 for _, _, v in vels), "the robot was driven before the fault"
    last_vel = {node: v for _, node, v in vels}
    assert last_vel == {0: 0.0, 1: 0.0}
    assert frames[-2:] == [("state", 0, 1), ("state", 1, 1)]  # then IDLE on close


# -- pieces ----------------------------------------------------------------------------

def test_camera_thread_never_blocks_and_reports_loss():
    release = threading.Event()
    clock = FakeClock()

    class SlowSource:
        triggered = False
        period = None
        n = 0

        def grab(self):
            self.n += 1
            if self.n > 3:
                release.wait(10.0)  # the device hangs
            return np.full((24, 32), self.n, np.uint8)

        def close(self):
            release.set()

    cam = CameraThread(SlowSource(), clock=clock, timeout=1.0).start()
    try:
        f = wait_for(lambda: (x := cam.poll(0)) is not None and x.seq == 3 and x)
        assert f and int(f.image[0, 0]) == 3  # latest frame wins
        assert cam.poll(3) is None  # nothing newer: returns at once
        assert cam.lost() is None
        clock.advance(1.5)
        assert cam.lost() == "camera lost: no new frame for 1.50 s"
    finally:
        release.set()
        cam.stop()


def test_base_pose_anchors_odometry_at_the_world_start():
    class OdoBase(RecordBase):
        pass

    base = OdoBase()
    pose = BasePose(base, (1.0, 2.0, math.pi / 2))
    from firmware_bridge import Odometry

    readings = iter([Odometry(0, 5.0, 5.0, 0.0), Odometry(0, 6.0, 5.0, 0.0),
                     Odometry(0, 6.0, 5.0, -math.pi / 2)])
    base.odometry = lambda: next(readings)
    assert pose() == pytest.approx((1.0, 2.0, math.pi / 2))
    assert pose() == pytest.approx((1.0, 3.0, math.pi / 2))  # 1 m forward = +y in the world
    assert pose() == pytest.approx((1.0, 3.0, 0.0))
    assert pose.source == "odometry"


# -- the command -----------------------------------------------------------------------

def _cli(args):
    from lowres_nav.cli import main

    return main(args)


def test_run_command_over_a_folder_writes_logs(tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    frames = tmp_path / "seq"
    frames.mkdir()
    rng = np.random.default_rng(0)
    for i in range(12):
        img = rng.integers(0, 200, (120, 160), dtype=np.uint8)
        img[:20, 70:90] = 255  # a "ceiling light"
        cv2.imwrite(str(frames / f"frame_{i:06d}.png"), img)
    (frames / "frame_000005.png").write_bytes(b"not a png")
    rc = _cli(["run", "--camera", str(frames), "--base", "record", "--log", str(tmp_path / "log"),
               "--rate", "100", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "run ended: camera ran out of frames after 11" in err
    summary = json.loads((tmp_path / "log" / "summary.json").read_text())
    assert summary["frames_processed"] == 11 and summary["exit_code"] == 0
    assert summary["camera"]["unreadable"] == [{"name": "frame_000005.png",
                                                "reason": "not a decodable image"}]
    assert summary["last_command"] == {"v": 0.0, "omega": 0.0}
    assert summary["safety"]["stops"] >= 2
    rows = (tmp_path / "log" / "frames.csv").read_text().splitlines()
    assert len(rows) == 12


@pytest.mark.parametrize("args,needle", [
    (["--camera", "sim:straight", "--base", "bogus:x"], "unknown base scheme 'bogus'"),
    (["--camera", "/no/such/dir", "--base", "record"], "no such device, file or folder"),
    (["--camera", "sim:straight", "--base", "record", "--rate", "0"], "--rate must be a positive"),
    (["--camera", "sim:straight?camera=zoom", "--base", "record"], "unknown camera profile 'zoom'"),
])
def test_run_usage_errors_are_one_line(args, needle, capsys, tmp_path):
    rc = _cli(["run", *args, "--log", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("lowres-nav: error:") and needle in err[0]


def _python_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_sigterm_of_a_run_subprocess_leaves_a_zero_command_last(tmp_path):
    pytest.importorskip("lowres_nav.sim.render")
    peer = MavPeer()
    log_dir = tmp_path / "log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "lowres_nav", "run", "--camera", "sim:straight",
         "--base", f"mavlink:udpout:127.0.0.1:{peer.port}", "--duration", "60",
         "--log", str(log_dir), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_python_env(), cwd=tmp_path)
    try:
        moving = wait_for(lambda: [m for m in peer.of_type("SET_POSITION_TARGET_LOCAL_NED")
                                   if m.vx > 0.1], timeout=60)
        assert moving, "the run never drove the vehicle"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    n = len(peer.messages)
    wait_for(lambda: False, timeout=0.2)
    assert len(peer.messages) == n  # nothing more arrives after the process exited
    peer.close()
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("lowres-nav: run ended: stopped by SIGTERM")
    sp = peer.of_type("SET_POSITION_TARGET_LOCAL_NED")
    assert (sp[-1].vx, sp[-1].yaw_rate) == (0.0, 0.0)
    assert sp[-1].type_mask == 1511 and sp[-1].coordinate_frame == 8
    beats = [m for m in peer.of_type("HEARTBEAT") if m.get_srcSystem() == 255]
    assert beats, "the base sends heartbeats as system 255"
    summary = json.loads((log_dir / "summary.json").read_text())
    assert summary["stop_reason"] == "stopped by SIGTERM" and summary["exit_code"] == 143
    assert summary["frames_processed"] > 0


def _run_against_emulator(tmp: Path, emu_args: list[str], protocol: str, run_args: list[str]):
    """The emulator serving socketcand on 127.0.0.1 in one process, ``lowres-nav run`` with
    python-can's socketcand client in another; both under the network audit hook."""
    audit = NetAudit(tmp / "netaudit")
    env = audit.env()
    emu = EmulatorProcess(tmp, emu_args, env)
    try:
        r = subprocess.run([sys.executable, "-m", "lowres_nav", "run", "--camera", "sim:straight",
                            "--base", emu.spec(protocol), "--log", str(tmp / "run"), "--quiet",
                            *run_args], capture_output=True, text=True, timeout=120, env=env,
                           cwd=tmp)
    finally:
        emu_out = emu.close()
    return r, emu, emu_out, audit


def assert_loopback_only(audit: NetAudit, port: int) -> None:
    """Both processes used sockets, and every address they used is loopback."""
    records = audit.records()
    assert len(records) >= 2, "the audit hook did not run in both processes"
    rows = [row for rs in records.values() for row in rs]
    assert {"event": "socket.bind", "family": "AF_INET", "address": ["127.0.0.1", 0]} in rows
    assert {"event": "socket.connect", "family": "AF_INET",
            "address": ["127.0.0.1", port]} in rows
    assert NetAudit.outside_loopback(rows) == []


def test_end_to_end_through_the_emulator_in_another_process(tmp_path):
    """lowres-nav run --camera sim:straight --base can:socketcand:can0?host=127.0.0.1&port=P."""
    pytest.importorskip("lowres_nav.sim.render")
    r, emu_proc, (_, emu_err), audit = _run_against_emulator(
        tmp_path, ["--protocol", "odrive"], "odrive", ["--duration", "3"])
    assert r.returncode == 0, r.stderr
    assert "emulator: odrive base on socketcand 127.0.0.1:" in emu_err
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    emu = emu_proc.result()
    assert summary["stop_reason"] == "duration 3 s reached"
    assert summary["camera_pose_source"] == "odometry"  # rendered from the emulator's encoders
    assert summary["frames_processed"] >= 30
    odo = summary["odometry_final"]
    assert odo["x"] > 0.3 and abs(odo["y"]) < 0.2  # drove down the corridor
    # the emulator (another process) really moved, and its last command was zero
    assert emu["path_length_m"] > 0.3 and emu["x"] == pytest.approx(odo["x"], abs=0.15)
    assert emu["by_command"]["SET_INPUT_VEL"] >= 2 * summary["loop"]["iterations"]
    assert emu["watchdog_trips"] == 0
    assert all(a["input_vel"] == 0.0 and a["state"] == 1 for a in emu["axes"].values())
    # the base's odometry was logged per frame and the map built at the end
    odo_rows = (tmp_path / "run" / "odometry.csv").read_text().splitlines()
    assert odo_rows[0] == "t,x,y,theta,v_left,v_right" and len(odo_rows) > 30
    assert float(odo_rows[-1].split(",")[1]) == pytest.approx(odo["x"], abs=0.05)
    assert summary["map"]["ok"] and (tmp_path / "run" / "map.json").is_file()
    assert_loopback_only(audit, emu_proc.port)


def test_emulator_dying_mid_run_is_a_base_fault(tmp_path):
    pytest.importorskip("lowres_nav.sim.render")
    # the emulator dies 3 s after the first wheel command (at most 60 s after its start),
    # however long the run's start-up takes on a loaded machine (the kernel's warm-up
    # comes before the base is opened)
    r, emu_proc, _, audit = _run_against_emulator(
        tmp_path, ["--protocol", "twist", "--duration", "60", "--after-first-command", "3"],
        "twist", ["--duration", "30"])
    assert r.returncode == 3, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    # the emulator's exit closes the TCP stream: the next send fails (broken pipe), or,
    # should the status frames stop first, the link times out
    assert (last.startswith("lowres-nav: fault: base send failed: CAN send failed on "
                            "socketcand:can0: ")
            or last.startswith("lowres-nav: fault: base link lost: no Twist_Status frame")), last
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["exit_code"] == 3 and summary["fault"].startswith("base ")
    if "send failed" in last:
        # the transport is gone, so the stop could not go out either: the summary says so
        # (the twist firmware's own lease is what stops such a base)
        assert summary["stop_sent"] is False
    else:
        assert summary["stop_sent"] is True
        assert summary["last_command"] == {"v": 0.0, "omega": 0.0}
    assert_loopback_only(audit, emu_proc.port)


def test_stall_deadline_allows_for_the_wait_of_a_slow_loop():
    clock = FakeClock()
    loop = make_loop(clock, ScriptNav(clock), FakeCamera(clock, timeout=2.0),
                     RecordBase(clock=clock), rate_hz=1.0, duration=3.0, stall_s=0.5)
    loop.watchdog.poll = 0.001
    assert loop.watchdog.deadline == pytest.approx(1.5)  # one period of waiting is no stall
    res = loop.run()
    assert res.exit_code == 0 and res.kind == "duration"


def test_run_command_over_a_video_file(tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    if not writer.isOpened():
        pytest.skip("this OpenCV build cannot write MJPG video")
    rng = np.random.default_rng(1)
    for _ in range(9):
        writer.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    writer.release()
    rc = _cli(["run", "--camera", str(path), "--base", "record", "--log", str(tmp_path / "log"),
               "--rate", "100", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    summary = json.loads((tmp_path / "log" / "summary.json").read_text())
    assert summary["frames_processed"] == 9 and summary["stop_kind"] == "camera_end"
