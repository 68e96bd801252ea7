"""open_base's table-driven parser, and the SafeDriver / Watchdog safety helpers."""

from __future__ import annotations

import threading

import pytest

from .fb_helpers import FakeClock
from firmware_bridge import BaseError, RecordBase, SpecError, open_base, parse_spec
from firmware_bridge.base import Base
from firmware_bridge.kinematics import DriveConfig
from firmware_bridge.safety import SafeDriver, Watchdog
from firmware_bridge.spec import SCHEMES


def test_can_spec_defaults_and_options():
    p = parse_spec("can:socketcan:can0")
    assert (p.scheme, p.backend) == ("can", "odrive")
    assert p.options["interface"] == "socketcan" and p.options["channel"] == "can0"
    assert (p.options["left"], p.options["right"], p.options["bitrate"]) == (0, 1, 500_000)
    p = parse_spec("can:udp_multicast:239.74.163.2?protocol=twist&bitrate=250000&lease=0.2")
    assert p.backend == "twist" and p.options["channel"] == "239.74.163.2"
    assert p.options["bitrate"] == 250_000 and p.options["lease"] == 0.2
    assert p.given == {"protocol", "bitrate", "lease"}
    # channels may contain colons (IPv6 multicast groups)
    assert parse_spec("can:udp_multicast:ff15:7079::1").options["channel"] == "ff15:7079::1"


def test_mavlink_connection_string_passes_untouched():
    for conn in ("udpout:127.0.0.1:14550", "tcp:127.0.0.1:5760", "/dev/ttyACM0,115200"):
        p = parse_spec(f"mavlink:{conn}?sysid=254&arm=1")
        assert p.target == conn
        assert p.options["sysid"] == 254 and p.options["arm"] is True
        assert p.options["set_mode"] is False and p.options["link_timeout"] == 3.0


@pytest.mark.parametrize("spec,needles", [
    ("serial:/dev/ttyUSB0", ["unknown base scheme 'serial'", "can:<python-can interface>:<channel>",
                             "mavlink:<pymavlink connection string>", "sim", "record"]),
    ("", ["empty base spec", "valid:"]),
    ("can:virtual:x?protcol=twist", ["unknown option 'protcol'", "valid: protocol, left, right"]),
    ("can:virtual:x?protocol=canopen", ["option 'protocol'", "expected one of odrive, twist"]),
    ("can:virtual:x?left=64", ["option 'left'", "[0, 63], got 64"]),
    ("can:virtual:x?lease=0.2", ["'lease' applies only to protocol=twist"]),
    ("can:virtual:x?protocol=twist&left=2", ["'left' applies only to protocol=odrive"]),
    ("can:virtual:x?left=1&left=2", ["given twice"]),
    ("can:virtual:x?left", ["malformed options"]),
    ("mavlink:", ["needs mavlink:<pymavlink connection string>"]),
    ("mavlink:udpout:127.0.0.1:1?arm=maybe", ["option 'arm'", "expected 0/1"]),
    ("mavlink:udpout:127.0.0.1:1?link_timeout=-1", ["option 'link_timeout'", "positive"]),
    ("record:now", ["takes no target"]),
    ("record?x=1", ["unknown option 'x' for a record base; valid: none"]),
])
def test_spec_errors_list_what_is_valid(spec, needles):
    with pytest.raises(SpecError) as info:
        open_base(spec)
    assert isinstance(info.value, ValueError) and isinstance(info.value, BaseError)
    for needle in needles:
        assert needle in str(info.value)


def test_every_backend_is_a_lazy_module_path():
    for scheme in SCHEMES.values():
        for path in scheme.backends.values():
            module, _, attr = path.partition(":")
            assert module and attr, path


def test_record_base_from_spec_keeps_history():
    drive = DriveConfig(max_v=0.5)
    with open_base("record", drive) as base:
        assert isinstance(base, RecordBase) and base.drive is drive
        base.send(2.0, 0.0)
    assert [h.kind for h in base.history] == ["send", "stop"]
    assert base.history[0].v == 0.5  # clamped to the drive limit


def test_sim_base_from_spec():
    pytest.importorskip("lowres_nav.sim.base")
    with open_base("sim?world=straight&seed=3") as base:
        assert base.scheme == "sim"
        start = base.robot.true_pose
        base.send(0.3, 0.0)
        base.advance(1.0)
        assert base.robot.true_pose.x > start.x + 0.2
    with pytest.raises(SpecError, match="sim base: unknown world"):
        open_base("sim?world=no-such-world")


# -- safety ------------------------------------------------------------------------

class BrokenStopBase(RecordBase):
    def _stop_raw(self):
        raise BaseError("bus is gone")


def test_safe_driver_refuses_commands_after_a_trip():
    base = RecordBase()
    driver = SafeDriver(base)
    assert driver.send(0.2, 0.1).v == 0.2
    assert driver.trip("camera lost") is True
    assert driver.trip("again") is False and driver.tripped_reason == "camera lost"
    assert driver.send(0.2, 0.1) is None
    assert [h.kind for h in base.history] == ["send", "stop", "stop"]


def test_safe_driver_stop_never_raises():
    driver = SafeDriver(BrokenStopBase())
    assert driver.stop() is False
    assert driver.trip("fault") is True
    assert driver.stop_errors == ["BaseError: bus is gone"] * 2


def test_watchdog_trips_once_when_not_fed():
    clock = FakeClock()
    reasons = []
    dog = Watchdog(0.5, reasons.append, clock)
    clock.advance(0.4)
    assert not dog.check()
    dog.feed()
    clock.advance(0.4)
    assert not dog.check()
    clock.advance(0.2)
    assert dog.check() and dog.check()
    assert reasons == ["loop stalled: no iteration for 0.60 s (deadline 0.50 s)"]
    assert dog.max_gap == pytest.approx(0.4)


def test_watchdog_thread_stops_the_base_of_a_stuck_loop():
    clock = FakeClock()
    base = RecordBase(clock=clock)
    driver = SafeDriver(base)
    dog = Watchdog(0.5, driver.trip, clock, poll=0.001).start()
    try:
        driver.send(0.3, 0.0)
        clock.advance(1.0)  # the loop is stuck: nobody feeds the dog
        assert dog.expired.wait(5.0)
    finally:
        dog.stop()
    assert base.history[-1].kind == "stop" and driver.tripped
    assert driver.send(0.3, 0.0) is None


def test_base_lock_orders_watchdog_stop_after_a_send_in_progress():
    """A stop from another thread waits for a send in progress; nothing moves after it."""
    entered, release = threading.Event(), threading.Event()

    class SlowBase(RecordBase):
        def _send_raw(self, v, omega):
            entered.set()
            release.wait(5.0)
            super()._send_raw(v, omega)

    base = SlowBase()
    driver = SafeDriver(base)
    t = threading.Thread(target=driver.send, args=(0.3, 0.0))
    t.start()
    assert entered.wait(5.0)
    tripper = threading.Thread(target=driver.trip, args=("stall",))
    tripper.start()
    release.set()
    t.join(5.0)
    tripper.join(5.0)
    assert [h.kind for h in base.history] == ["send", "stop"]
    assert isinstance(base, Base)
